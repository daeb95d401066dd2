"""FREQ_SEPA blocks against closed-form and least-squares references."""

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs

FS = 41_760.0


def run(graph, n):
    return graph.compile().run(n)


def test_subband_identifier_recovers_arx_with_disturbance_term_exactly():
    rng = np.random.default_rng(0)
    n = 4000
    u, a = rng.standard_normal(n), rng.standard_normal(n)
    A = [1.0, -0.6, 0.2]  # e(k) = 0.6 e(k-1) - 0.2 e(k-2) + B u + M a
    B = [0.0, 0.5, -0.3]
    M = [0.4, 0.1]
    e = signal.lfilter(B, A, u) + signal.lfilter(M, A, a)
    g = graphs.Graph(fs=FS)
    for name, x in (("e", e), ("u", u), ("a", a)):
        g.add(name, blocks.ArraySource(x))
    g.add("on", blocks.Constant(1.0))
    ident = g.add("id", blocks.SubbandIdentifier(2, 2, 2, lam=1.0, p0=1e6, trace_max=1e12))
    for p in ("e", "u", "a"):
        g.connect(p, f"id.{p}")
    g.connect("on", "id.enable")
    g.add("th", blocks.Probe())
    g.connect("id.theta", "th")
    g.add("err", blocks.Probe())
    g.connect("id.error", "err")
    rec = run(g, n)
    # the identifier's model e = thA.[e(k-1),e(k-2)] + thB.[u(k-1),u(k-2)] + thM.[a(k),a(k-1)]
    # multiplied by A: M enters as M(z)/A(z) * A(z) ... here e = (B u + M a)/A, so
    # e = 0.6 e1 - 0.2 e2 + 0.5 u1 - 0.3 u2 + 0.4 a0 + 0.1 a1
    np.testing.assert_allclose(rec["th"][-1], [0.6, -0.2, 0.5, -0.3, 0.4, 0.1], atol=1e-8)
    assert np.max(np.abs(rec["err"][-100:])) < 1e-8
    b_hat, a_hat = ident.model_ba(rec["th"][-1])
    np.testing.assert_allclose(b_hat, [0.0, 0.5, -0.3], atol=1e-8)
    np.testing.assert_allclose(a_hat, [1.0, -0.6, 0.2], atol=1e-8)


def test_identifier_holds_when_disabled():
    rng = np.random.default_rng(1)
    n = 500
    g = graphs.Graph(fs=FS)
    for name in ("e", "u", "a"):
        g.add(name, blocks.ArraySource(rng.standard_normal(n)))
    g.add("off", blocks.Constant(0.0))
    g.add("id", blocks.SubbandIdentifier(2, 2, 2))
    for p in ("e", "u", "a"):
        g.connect(p, f"id.{p}")
    g.connect("off", "id.enable")
    g.add("th", blocks.Probe())
    g.connect("id.theta", "th")
    assert np.all(run(g, n)["th"] == 0.0)


def test_identifier_without_error_port_gives_the_same_theta_bit_for_bit():
    # error_output=False moves the regressor and the a-priori error into the update, computed
    # only while enable is on: the same arithmetic, so theta must not differ in any bit
    rng = np.random.default_rng(3)
    n = 3000
    e, u, a = (rng.standard_normal(n) for _ in range(3))
    enable = (np.arange(n) % 700 < 400).astype(float)  # on, off, on, ... (holds in between)
    thetas = []
    for error_output in (True, False):
        g = graphs.Graph(fs=FS)
        for name, x in (("e", e), ("u", u), ("a", a), ("on", enable)):
            g.add(name, blocks.ArraySource(x))
        ident = g.add("id", blocks.SubbandIdentifier(3, 2, 2, lam=0.995, error_output=error_output))
        for p in ("e", "u", "a"):
            g.connect(p, f"id.{p}")
        g.connect("on", "id.enable")
        g.add("th", blocks.Probe())
        g.connect("id.theta", "th")
        thetas.append(run(g, n)["th"])
    assert [p.name for p in ident.outputs] == ["theta"]
    assert not ident.input("e").feedthrough and not ident.input("a").feedthrough
    assert np.any(thetas[0][-1] != 0.0)
    assert np.array_equal(thetas[0], thetas[1])
    held = np.flatnonzero(enable[:-1] == 0.0) + 1  # theta(k) = theta(k-1) after a sample off
    assert np.array_equal(thetas[1][held], thetas[1][held - 1])


@pytest.mark.parametrize("error_output", [True, False])
def test_identifier_output_shows_a_theta_set_from_outside(error_output):
    # theta written with set_state while the region does not identify is the next output
    n = 50
    g = graphs.Graph(fs=FS)
    for name in ("e", "u", "a"):
        g.add(name, blocks.ArraySource(np.ones(n)))
    g.add("off", blocks.Constant(0.0))
    g.add("id", blocks.SubbandIdentifier(2, 2, 2, error_output=error_output))
    for p in ("e", "u", "a"):
        g.connect(p, f"id.{p}")
    g.connect("off", "id.enable")
    g.add("th", blocks.Probe())
    g.connect("id.theta", "th")
    sim = g.compile()
    sim.run(10)
    theta = np.arange(1.0, 7.0)
    sim.set_state("id", "theta", theta)
    rec = sim.run(5)["th"]
    assert np.array_equal(rec, np.tile(theta, (5, 1)))


def test_filtered_reference_equals_lfilter_of_the_identified_model():
    rng = np.random.default_rng(2)
    n = 2000
    a = rng.standard_normal(n)
    theta = np.array([0.5, -0.1, 0.3, 0.2, 9.0])  # thA (2), thB (2), thM (1: unused)
    g = graphs.Graph(fs=FS)
    g.add("a", blocks.ArraySource(a))
    g.add("th", blocks.Constant(theta))
    g.add("x", blocks.FilteredReference(2, 2, 1))
    g.connect("a", "x.a")
    g.connect("th", "x.theta")
    g.add("p", blocks.Probe())
    g.connect("x", "p")
    ref = signal.lfilter([0.0, 0.3, 0.2], [1.0, -0.5, 0.1], a)
    np.testing.assert_allclose(run(g, n)["p"], ref, rtol=0, atol=1e-12)


def controller_graph(a, d, plant_b, n_q, delay=0, enable=1.0):
    """e = d + R u with u = W a; x = R a (exact model); W adapted by FxRLS."""
    g = graphs.Graph(fs=FS)
    g.add("a", blocks.ArraySource(a))
    g.add("d", blocks.ArraySource(d))
    g.add("en", blocks.Constant(enable))
    g.add("W", blocks.FxRLSController(n_q, lam=1.0, p0=1e3, trace_max=1e9, delay=delay))
    g.add("R", blocks.FIR(plant_b))
    g.add("Rx", blocks.FIR(plant_b))
    g.add("e", blocks.Sum("++"))
    g.connect("a", "W.a")
    g.connect("a", "Rx")
    g.connect("Rx", "W.x")
    g.chain("W.u", "R", "e.in1")
    g.connect("d", "e.in0")
    g.connect("e", "W.e")
    g.connect("en", "W.enable")
    g.add("quiet", blocks.Constant(0.0))
    g.connect("quiet", "W.excited")
    g.add("pe", blocks.Probe())
    g.connect("e", "pe")
    g.add("th", blocks.Probe())
    g.connect("W.theta", "th")
    return g


def test_fxrls_converges_to_the_least_squares_optimum_with_its_sign_convention():
    rng = np.random.default_rng(3)
    n = 30_000
    a = signal.lfilter([1.0], [1.0, -0.5], rng.standard_normal(n))
    plant = [0.0, 1.0, 0.5]  # b0 = 0: one sample of delay
    w_true = np.array([-0.8, 0.3, 0.1])
    d = -signal.lfilter(plant, [1.0], signal.lfilter(w_true, [1.0], a))
    d = d + 1e-3 * rng.standard_normal(n)
    rec = run(controller_graph(a, d, plant, 3), n)
    # LS optimum of the same structure: min || d + sum_j w_j (R a)(k-j) ||
    x = signal.lfilter(plant, [1.0], a)
    X = np.column_stack([np.concatenate([np.zeros(j), x[: n - j]]) for j in range(3)])
    w_ls = np.linalg.lstsq(X, -d, rcond=None)[0]
    np.testing.assert_allclose(rec["th"][-1], w_ls, atol=2e-3)
    np.testing.assert_allclose(rec["th"][-1], w_true, atol=5e-3)
    assert np.mean(rec["pe"][-5000:] ** 2) < 1e-3 * np.mean(d[-5000:] ** 2) + 1e-5


def test_fxrls_output_is_the_fir_of_a_with_the_held_taps():
    rng = np.random.default_rng(4)
    n = 300
    a = rng.standard_normal(n)
    g = controller_graph(a, np.zeros(n), [0.0, 1.0], 3, enable=0.0)
    g.add("pu", blocks.Probe())
    g.connect("W.u", "pu")
    sim = g.compile()
    sim.set_state("W", "theta", [0.2, -0.4, 0.1])
    rec = sim.run(n)
    np.testing.assert_allclose(rec["pu"], signal.lfilter([0.2, -0.4, 0.1], [1.0], a), atol=1e-14)


def scheduler_graph(thetas, **kw):
    g = graphs.Graph(fs=FS)
    n = len(thetas)
    g.add(
        "sch", blocks.RegionScheduler([0] * (n // 2) + [1] * (n - n // 2), [2.0] * n, n_q=2, **kw)
    )
    for i, th in enumerate(thetas):
        g.add(f"t{i}", blocks.Constant(th))
        g.connect(f"t{i}", f"sch.theta{i}")
    for p in ("region", "identify0", "adapt0", "level0", "level1", "adapt1"):
        g.add(p, blocks.Probe())
        g.connect(f"sch.{p}", p)
    return g


def test_scheduler_runs_regions_one_after_another():
    g = scheduler_graph(
        [[1.0, 0.0], [0.0, 1.0]], warmup=10, min_dwell=20, max_dwell=100, check_every=5
    )
    sim = g.compile()
    rec = sim.run(200)
    ev = sim.state("sch")["events"]
    # constant (converged) thetas: phase 1 at 10, frozen at the first check >= min_dwell
    assert ev.tolist() == [[10, 30], [40, 60]]
    assert np.all(rec["region"][:30] == 0) and np.all(rec["region"][30:60] == 1)
    assert np.all(rec["region"][60:] == 2)
    assert np.all(rec["identify0"][:10] == 1) and np.all(rec["identify0"][10:] == 0)
    assert np.all(rec["adapt0"][10:30] == 1) and rec["adapt0"][30] == 0
    assert np.all(rec["level0"][:10] == 2.0) and np.all(rec["level0"][10:] == 0.0)
    assert np.all(rec["level1"][30:40] == 2.0) and np.all(rec["level1"][40:] == 0.0)


def test_scheduler_stops_a_region_at_max_dwell_when_it_does_not_converge():
    g = graphs.Graph(fs=FS)
    g.add(
        "sch",
        blocks.RegionScheduler(
            [0], [1.0], n_q=2, warmup=5, min_dwell=0, max_dwell=50, check_every=5
        ),
    )
    g.add("ramp", blocks.Sine(1.0, 100.0))  # a moving theta: never converges
    g.add("mux", blocks.Mux([1, 1]))
    g.add("one", blocks.Constant(1.0))
    g.connect("ramp", "mux.in0")
    g.connect("one", "mux.in1")
    g.connect("mux", "sch.theta0")
    g.add("r", blocks.Probe())
    g.connect("sch.region", "r")
    sim = g.compile()
    sim.run(100)
    assert sim.state("sch")["events"].tolist() == [[5, 55]]


def test_excitation_white_and_band_limited():
    rng = np.random.default_rng(5)
    n = 1000
    w = rng.standard_normal(n)
    H = np.array([[0.5, 0.25, 0.1], [0.2, -0.3, 0.4]])
    g = graphs.Graph(fs=FS)
    g.add("lvl", blocks.Constant(3.0))
    g.add("band", blocks.Constant(1.0))
    g.add("white", blocks.Excitation(sequence=w))
    g.add("bl", blocks.Excitation(sequence=w, taps=H))
    for b in ("white", "bl"):
        g.connect("lvl", f"{b}.level")
        g.connect("band", f"{b}.band")
        g.add(f"p{b}", blocks.Probe())
        g.connect(b, f"p{b}")
    rec = run(g, n)
    np.testing.assert_allclose(rec["pwhite"], 3.0 * w, rtol=0, atol=0)
    np.testing.assert_allclose(rec["pbl"], 3.0 * signal.lfilter(H[1], [1.0], w), atol=1e-13)


def test_block_parameter_errors_name_block_and_parameter():
    with pytest.raises(ValueError, match="SubbandIdentifier: parameter 'n_a'"):
        blocks.SubbandIdentifier(0, 5, 5)
    with pytest.raises(ValueError, match="FxRLSController: parameter 'lam' must be in"):
        blocks.FxRLSController(4, lam=1.5)
    with pytest.raises(ValueError, match="RegionScheduler: parameter 'excitation'"):
        blocks.RegionScheduler([0, 1], [1.0])
    with pytest.raises(ValueError, match="NLMSIdentifier: parameter 'mu'"):
        blocks.NLMSIdentifier(mu=3.0)


# -- FxRLSController with delay > 0 -------------------------------------------------------------


def test_fxrls_with_delay_takes_phi_from_x_delayed_by_d_closed_form_first_step(run_block):
    # open loop, one enabled sample k0: theta(k0 + 1) = -p0 phi e(k0) / (lam + p0 phi'phi) with
    # phi = [x(k0 - D), ..., x(k0 - D - nQ + 1)] (the docstring's phi_Q), from theta = 0
    n, D, n_q, p0, lam, k0 = 200, 4, 3, 50.0, 0.99, 120
    rng = np.random.default_rng(10)
    a, x, e = rng.standard_normal((3, n))
    enable = (np.arange(n) == k0).astype(float)
    out = run_block(
        blocks.FxRLSController(n_q, lam=lam, p0=p0, delay=D),
        {"a": a, "x": x, "e": e, "enable": enable, "excited": np.zeros(n)},
        n,
    )
    phi = x[k0 - D - np.arange(n_q)]
    step = -p0 * phi * e[k0] / (lam + p0 * phi @ phi)
    assert np.all(out["theta"][: k0 + 1] == 0.0)
    np.testing.assert_allclose(out["theta"][k0 + 1], step, rtol=1e-12, atol=1e-15)
    assert np.all(out["theta"][k0 + 1 :] == out["theta"][k0 + 1])  # holds when disabled
    np.testing.assert_allclose(out["u"][k0 + 1 :], signal.lfilter(step, [1.0], a)[k0 + 1 :])


@pytest.mark.parametrize("D", [1, 3])
def test_fxrls_with_delay_converges_to_the_least_squares_optimum(D):
    """The error reaches the controller D samples late (as the subband PES does through the
    bank), ``delay = D`` lines phi_Q up with it; secondary path R = z^-2 (pure delay), a known
    FIR target: RLS converges to the LS solution of min || d + sum_j w_j (R a)(k - j) ||."""
    rng = np.random.default_rng(11)
    n, n_q = 30_000, 3
    a = signal.lfilter([1.0], [1.0, -0.6], rng.standard_normal(n))
    plant = [0.0, 0.0, 1.0]
    w_true = np.array([-0.8, 0.3, 0.1])
    d = -signal.lfilter(plant, [1.0], signal.lfilter(w_true, [1.0], a))
    d = d + 1e-3 * rng.standard_normal(n)
    g = graphs.Graph(fs=FS)
    g.add("a", blocks.ArraySource(a))
    g.add("d", blocks.ArraySource(d))
    g.add("en", blocks.Constant(1.0))
    g.add("W", blocks.FxRLSController(n_q, lam=1.0, p0=1e3, trace_max=1e9, delay=D))
    g.add("R", blocks.FIR(plant))
    g.add("Rx", blocks.FIR(plant))
    g.add("e", blocks.Sum("++"))
    g.add("late", blocks.Delay(D))
    g.connect("a", "W.a")
    g.chain("a", "Rx", "W.x")
    g.chain("W.u", "R", "e.in1")
    g.connect("d", "e.in0")
    g.chain("e", "late", "W.e")
    g.connect("en", "W.enable")
    g.add("quiet", blocks.Constant(0.0))
    g.connect("quiet", "W.excited")
    for src, name in (("e", "pe"), ("W.theta", "th")):
        g.add(name, blocks.Probe())
        g.connect(src, name)
    rec = g.compile().run(n)
    x = signal.lfilter(plant, [1.0], a)
    X = np.column_stack([np.r_[np.zeros(j), x[: n - j]] for j in range(n_q)])
    w_ls = np.linalg.lstsq(X, -d, rcond=None)[0]
    np.testing.assert_allclose(rec["th"][-1], w_ls, atol=2e-3)
    np.testing.assert_allclose(rec["th"][-1], w_true, atol=5e-3)
    assert np.mean(rec["pe"][-5000:] ** 2) < 1e-3 * np.mean(d[-5000:] ** 2) + 1e-5


# -- the identifier's disturbance term M in a subband ------------------------------------------


def test_subband_identifier_recovers_the_disturbance_term_that_carries_half_the_band():
    """Subband scenario with an exact ARX relation in every band: e = (B u + C a) / A, so
    A e_i = B u_i + C a_i for the band signals of any LTI bank. In band 1 the disturbance term
    C a carries about half of the in-band PES power (computed below); theta_M must be C, and an
    identifier without the past-a terms (n_m = 1) leaves a large error."""
    from freqsep.library.filterbank import cosine_modulated_bank

    rng = np.random.default_rng(12)
    n = 20_000
    A = [1.0, -0.6, 0.2]
    B = [0.0, 0.5, -0.3]
    C = [0.4, -0.35]  # the true M coefficients (n_m = 2)
    u = rng.standard_normal(n)
    a = 1.5 * signal.lfilter([1.0], [1.0, 0.3], rng.standard_normal(n))
    e_u, e_a = signal.lfilter(B, A, u), signal.lfilter(C, A, a)
    e = e_u + e_a
    H = cosine_modulated_bank(4, 33)[1]
    share = np.var(signal.lfilter(H, [1.0], e_a)) / np.var(signal.lfilter(H, [1.0], e))
    assert 0.3 < share < 0.7  # the M part is a known, large share of the in-band PES

    g = graphs.Graph(fs=FS)
    for name, x in (("e", e), ("u", u), ("a", a)):
        g.add(name, blocks.ArraySource(x))
        g.add(f"H{name}", blocks.FIR(H))
        g.connect(name, f"H{name}")
    g.add("on", blocks.Constant(1.0))
    kw = {"lam": 1.0, "p0": 1e6, "trace_max": 1e12}
    g.add("id", blocks.SubbandIdentifier(2, 2, 2, **kw))
    g.add("id1", blocks.SubbandIdentifier(2, 2, 1, **kw))  # without the a(k-1) term
    for ident in ("id", "id1"):
        for p in ("e", "u", "a"):
            g.connect(f"H{p}", f"{ident}.{p}")
        g.connect("on", f"{ident}.enable")
        for port in ("theta", "error"):
            g.add(f"{ident}_{port}", blocks.Probe())
            g.connect(f"{ident}.{port}", f"{ident}_{port}")
    rec = g.compile().run(n)
    e_i = signal.lfilter(H, [1.0], e)
    tail = slice(n - 5000, n)
    power = np.mean(e_i[tail] ** 2)
    theta = rec["id_theta"][-1]
    np.testing.assert_allclose(theta[4:], C, atol=1e-6)  # theta_M
    np.testing.assert_allclose(theta[:4], [0.6, -0.2, 0.5, -0.3], atol=1e-6)
    assert np.mean(rec["id_error"][tail] ** 2) < 1e-10 * power
    # the same model with theta_M zeroed predicts only the A and B parts: the error is the
    # in-band C a_i, a large share of the band's power
    th0 = theta.copy()
    th0[4:] = 0.0
    e_l = [np.r_[np.zeros(j), e_i[:-j]] for j in (1, 2)]
    u_i = signal.lfilter(H, [1.0], u)
    u_l = [np.r_[np.zeros(j), u_i[:-j]] for j in (1, 2)]
    pred = th0[0] * e_l[0] + th0[1] * e_l[1] + th0[2] * u_l[0] + th0[3] * u_l[1]
    assert np.mean((e_i - pred)[tail] ** 2) > 0.1 * power
    # n_m = 1 (only a(k)): a clear residual error (measured 1.6 % of the band power)
    assert np.mean(rec["id1_error"][tail] ** 2) > 5e-3 * power


@pytest.mark.parametrize("lam", [0.97, 1.0])
def test_subband_identifier_is_the_exponentially_weighted_least_squares_solution(run_block, lam):
    """RLS from theta = 0, P = p0 I: theta(k) = argmin sum_{j<k} lam^(k-1-j) (e(j) -
    phi(j)' theta)^2 + lam^k ||theta||^2 / p0 (closed form below), with the docstring's
    regressor phi(k) = [e(k-1), e(k-2), u(k-1), u(k-2), a(k), a(k-1)]. The data's ARX
    parameters change halfway, so the forgetting factor changes the answer."""
    rng = np.random.default_rng(13)
    n, p0 = 600, 10.0
    u, a = rng.standard_normal((2, n))
    half = n // 2
    e = np.zeros(n)
    up, ap = np.r_[0.0, 0.0, u], np.r_[0.0, a]  # zero before sample 0
    for k in range(n):
        th = [0.5, -0.2, 0.8, 0.1, 0.3, -0.4] if k < half else [-0.3, 0.1, -0.5, 0.6, 0.9, 0.2]
        e1, e2 = (e[k - 1] if k >= 1 else 0.0), (e[k - 2] if k >= 2 else 0.0)
        phi = [e1, e2, up[k + 1], up[k], ap[k + 1], ap[k]]
        e[k] = np.dot(th, phi) + 0.3 * rng.standard_normal()
    out = run_block(
        blocks.SubbandIdentifier(2, 2, 2, lam=lam, p0=p0, trace_max=None),
        {"e": e, "u": u, "a": a, "enable": np.ones(n)},
        n,
    )
    lag = lambda x, j: np.r_[np.zeros(j), x[: n - j]]  # noqa: E731
    Phi = np.column_stack([lag(e, 1), lag(e, 2), lag(u, 1), lag(u, 2), a, lag(a, 1)])
    k = n - 1  # the theta output at sample k is theta after the updates of samples 0 .. k-1
    wts = lam ** (k - 1 - np.arange(k))
    G = (Phi[:k].T * wts) @ Phi[:k] + lam**k * np.eye(6) / p0
    theta = np.linalg.solve(G, (Phi[:k].T * wts) @ e[:k])
    np.testing.assert_allclose(out["theta"][k], theta, rtol=1e-8, atol=1e-10)
    if lam < 1.0:  # forgetting: near the second half's parameters
        np.testing.assert_allclose(theta, [-0.3, 0.1, -0.5, 0.6, 0.9, 0.2], atol=0.15)
