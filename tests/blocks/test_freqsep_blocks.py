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
