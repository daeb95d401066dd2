"""RLS: exact ARX recovery, tracking, symmetry and definiteness of P, gating, trace bound, error."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs

FS = 41_760.0


def _x(shape, seed=0):
    return np.random.default_rng(seed).standard_normal(shape)


def _rls_graph(n_params: int, rls: blocks.RLS, phi_source, target) -> graphs.Graph:
    """``phi_source(g)`` adds blocks to ``g`` and returns the port that carries phi(k)."""
    g = graphs.Graph(fs=FS)
    g.add("rls", rls)
    g.connect(phi_source(g), "rls.phi")
    g.add("d", blocks.ArraySource(target))
    g.connect("d", "rls.target")
    for name, port in (("theta", "rls.theta"), ("e", "rls.error")):
        g.add(name, blocks.Probe())
        g.connect(port, name)
    return g


def _taps_of(u: np.ndarray, n: int, include_current: bool = True):
    def build(g: graphs.Graph) -> str:
        g.add("u", blocks.ArraySource(u))
        g.add("taps", blocks.TappedDelay(n, include_current=include_current))
        g.connect("u", "taps")
        g.add("phi", blocks.Probe())
        g.connect("taps", "phi")
        return "taps"

    return build


def textbook_rls(phi: np.ndarray, d: np.ndarray, lam: float, p0: float) -> np.ndarray:
    """theta(k) of the textbook recursion (NumPy, no symmetrisation), k = 0..n-1."""
    n = phi.shape[1]
    theta, P = np.zeros(n), np.eye(n) * p0
    out = np.empty_like(phi)
    for k in range(phi.shape[0]):
        f = phi[k]
        g = P @ f / (lam + f @ P @ f)
        theta = theta + g * (d[k] - theta @ f)
        P = (P - np.outer(g, f @ P)) / lam
        out[k] = theta
    return out


# -- identification --------------------------------------------------------------------------


def test_recovers_an_arx_system_exactly_from_noise_free_data():
    # y(k) = 1.5 y(k-1) - 0.7 y(k-2) + 0.5 u(k-1) + 0.3 u(k-2)
    true = np.array([1.5, -0.7, 0.5, 0.3])
    n = 4000
    u = _x(n, 1)
    y = signal.lfilter([0.0, 0.5, 0.3], [1.0, -1.5, 0.7], u)

    def regressor(g: graphs.Graph) -> str:
        g.add("u", blocks.ArraySource(u))
        g.add("y", blocks.ArraySource(y))
        g.add("ty", blocks.TappedDelay(2, include_current=False))
        g.add("tu", blocks.TappedDelay(2, include_current=False))
        g.add("mux", blocks.Mux((2, 2)))
        g.chain("y", "ty")
        g.chain("u", "tu")
        g.connect("ty", "mux.in0")
        g.connect("tu", "mux.in1")
        return "mux"

    rls = blocks.RLS(4, lam=1.0, p0=1e6)
    rec = _rls_graph(4, rls, regressor, y).compile().run(n)
    np.testing.assert_allclose(rec["theta"][-1], true, rtol=0, atol=1e-8)
    assert np.max(np.abs(rec["e"][-1000:])) < 1e-8
    assert np.max(np.abs(rec["e"][:5])) > 1e-2  # it did have something to learn


def test_tracks_a_parameter_jump_with_forgetting():
    n, jump, settle = 4000, 2000, 300
    th1, th2 = np.array([1.0, -0.5, 0.25]), np.array([0.2, 0.8, -0.4])
    u = _x(n, 2)
    phi = np.column_stack([u, np.r_[0.0, u[:-1]], np.r_[0.0, 0.0, u[:-2]]])
    d = np.r_[phi[:jump] @ th1, phi[jump:] @ th2]
    rls = blocks.RLS(3, lam=0.95, p0=100.0)
    rec = _rls_graph(3, rls, _taps_of(u, 3), d).compile().run(n)
    np.testing.assert_array_equal(rec["phi"], phi)
    theta, e = rec["theta"], rec["e"]
    assert np.max(np.abs(theta[jump] - th1)) < 1e-8  # converged before the jump
    assert np.max(np.abs(e[jump : jump + 5])) > 0.1  # the jump is seen
    assert np.max(np.abs(e[jump + settle :])) < 1e-6
    assert np.max(np.abs(theta[jump + settle :] - th2)) < 1e-6


def test_theta_equals_the_textbook_recursion_and_error_is_a_priori():
    n, lam, p0 = 2000, 0.99, 10.0
    u = _x(n, 3)
    d = signal.lfilter([0.3, -0.2, 0.1], [1.0], u) + 0.05 * _x(n, 4)
    rls = blocks.RLS(3, lam=lam, p0=p0)
    rec = _rls_graph(3, rls, _taps_of(u, 3), d).compile().run(n)
    phi, theta, e = rec["phi"], rec["theta"], rec["e"]
    # outputs at k: theta(k-1) and e(k) = d(k) - theta(k-1)^T phi(k)
    ref = textbook_rls(phi, d, lam, p0)
    np.testing.assert_allclose(theta[1:], ref[:-1], rtol=0, atol=1e-9)
    assert np.array_equal(theta[0], np.zeros(3))
    np.testing.assert_allclose(e, d - np.sum(theta * phi, axis=1), rtol=0, atol=1e-13)


def test_single_parameter_rls_equals_the_textbook_recursion(run_block):
    n = 1000
    phi, d = _x(n, 5), 2.0 * _x(n, 5) + 0.1 * _x(n, 6)
    out = run_block(blocks.RLS(1, lam=0.98, p0=5.0), {"phi": phi, "target": d}, n)
    ref = textbook_rls(phi[:, None], d, 0.98, 5.0)[:, 0]
    np.testing.assert_allclose(out["theta"][1:], ref[:-1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(out["error"], d - out["theta"] * phi, rtol=0, atol=1e-13)


# -- numerics of P ---------------------------------------------------------------------------


def _rls_step_scalar(theta, P, phi, e, lam, trace_max):
    """``rls_step``'s recursion in pure Python, each sum in the kernel's documented order."""
    n = theta.size
    Pphi = [0.0] * n
    for i in range(n):
        for j in range(n):  # column i, in the order of j (P symmetric: row i's sum)
            Pphi[i] += float(P[j, i]) * float(phi[j])
    den = lam
    for i in range(n):
        den += float(phi[i]) * Pphi[i]
    g = e / den
    for i in range(n):
        theta[i] += Pphi[i] * g
    inv, il = 1.0 / den, 1.0 / lam
    for i in range(n):
        for j in range(n):
            P[i, j] = (float(P[i, j]) - Pphi[i] * Pphi[j] * inv) * il
    tr = sum(float(P[i, i]) for i in range(n))
    if tr > trace_max:
        P *= trace_max / tr
        tr = trace_max
    return tr, np.array(Pphi)


@pytest.mark.parametrize("n", [1, 3, 4, 5, 7, 16, 17, 20, 36])
def test_rls_step_is_its_recursion_to_the_bit(n):
    # P phi in vector lanes (16 and 4 columns at a time), the rest in memory: every sum in order
    from freqsep.blocks.rls import rls_step

    rng = np.random.default_rng(n)
    A = rng.standard_normal((n, 2 * n))
    P = A @ A.T / n
    P = 0.5 * (P + P.T)
    theta, Pphi = rng.standard_normal(n), np.zeros(n)
    want_theta, want_P = theta.copy(), P.copy()
    for step in range(5):
        phi = rng.standard_normal(n) * 10.0 ** rng.integers(-3, 3, n)
        e = float(rng.standard_normal())
        cap = 1e9 if step != 3 else 0.5 * np.trace(want_P)  # one step scaled by the bound
        want_tr, want_Pphi = _rls_step_scalar(want_theta, want_P, phi, e, 0.999, cap)
        tr = rls_step(theta, P, phi, e, 0.999, cap, Pphi)
        assert tr == want_tr
        assert np.array_equal(Pphi, want_Pphi)
        assert np.array_equal(theta, want_theta)
        assert np.array_equal(P, want_P)
        assert np.array_equal(P, P.T)


def test_p_stays_exactly_symmetric_and_positive_definite_over_a_million_samples():
    n = 1_000_000
    b, a = signal.butter(2, 0.1)  # coloured regressor: R is ill-conditioned

    def regressor(g: graphs.Graph) -> str:
        g.add("w", blocks.WhiteNoise(1.0, seed=11))
        g.add("lp", blocks.IIR.from_tf(b, a))
        g.add("taps", blocks.TappedDelay(4))
        g.chain("w", "lp", "taps")
        return "taps"

    g = graphs.Graph(fs=FS)
    g.add("rls", blocks.RLS(4, lam=0.999, p0=1e3))
    g.connect(regressor(g), "rls.phi")
    g.add("d", blocks.WhiteNoise(1.0, seed=12))
    g.connect("d", "rls.target")
    g.add("e", blocks.Probe(decimation=1000))
    g.connect("rls.error", "e")
    sim = g.compile()
    sim.run(n)
    P = sim.state("rls")["P"]
    assert np.array_equal(P, P.T)
    eig = np.linalg.eigvalsh(P)
    assert np.all(eig > 0)
    # and it is the right P: about (1 - lambda) R^-1, R = E[phi phi^T] of the filtered noise
    imp = signal.lfilter(b, a, np.r_[1.0, np.zeros(4000)])
    r = np.array([imp[: imp.size - j] @ imp[j:] for j in range(4)])
    R = r[np.abs(np.subtract.outer(np.arange(4), np.arange(4)))]
    M = P @ R / (1 - 0.999)
    np.testing.assert_allclose(np.linalg.eigvals(M).real, 1.0, atol=0.2)


def test_trace_bound_is_respected(make_rig):
    # phi = 0: P grows by 1/lambda per sample until the bound holds it at trace_max
    n = 200
    phi = np.zeros((n, 3))
    phi[150:] = _x((50, 3), 7)
    d = _x(n, 8)
    rig = make_rig(blocks.RLS(3, lam=0.9, p0=1.0, trace_max=50.0))
    traces = []
    for k in range(0, n, 10):
        rig.run(10, {"phi": phi[k : k + 10], "target": d[k : k + 10]})
        traces.append(np.trace(rig.state()["P"]))
    traces = np.array(traces)
    assert np.all(traces <= 50.0 * (1 + 1e-12))
    # unbounded, trace(P) would be 3 / 0.9^k: 3 / 0.9^30 = 71 > 50
    assert traces[1] == pytest.approx(3.0 / 0.9**20, rel=1e-12)
    assert np.all(np.abs(traces[3:15] - 50.0) < 1e-9)
    P = rig.state()["P"]
    assert traces[-1] < 50.0 and np.array_equal(P, P.T)


def test_enable_input_freezes_adaptation(make_rig):
    n, off, on = 1500, 500, 1000
    u = _x(n, 9)
    phi = np.column_stack([u, np.r_[0.0, u[:-1]]])
    d = phi @ np.array([0.7, -0.3])
    d[off:] *= -1.0  # the plant changes while adaptation is frozen
    enable = np.ones(n)
    enable[off:on] = 0.0

    gated = make_rig(blocks.RLS(2, lam=0.95, gated=True))
    rec = gated.run(on, {"phi": phi[:on], "target": d[:on], "enable": enable[:on]})
    P_frozen = gated.state()["P"]
    rec2 = gated.run(n - on, {"phi": phi[on:], "target": d[on:], "enable": enable[on:]})
    theta = np.concatenate([rec["theta"], rec2["theta"]])
    e = np.concatenate([rec["error"], rec2["error"]])

    plain = make_rig(blocks.RLS(2, lam=0.95))
    ref = plain.run(off, {"phi": phi[:off], "target": d[:off]})
    # identical while enabled, frozen (theta and P) while disabled
    assert np.array_equal(theta[:off], ref["theta"])
    assert np.all(theta[off + 1 : on + 1] == theta[off])
    assert np.array_equal(P_frozen, plain.state()["P"])
    # the error is still computed against the frozen theta, and adaptation resumes
    np.testing.assert_allclose(e[off:on], d[off:on] - phi[off:on] @ theta[off], rtol=0, atol=1e-13)
    assert np.max(np.abs(theta[on] - np.array([0.7, -0.3]))) < 1e-8
    assert np.max(np.abs(theta[-1] - np.array([-0.7, 0.3]))) < 1e-6


# -- contract --------------------------------------------------------------------------------

_ENABLE = np.ones(400)
_ENABLE_OFF = _ENABLE.copy()
_ENABLE_OFF[200] = 0.0

RLS_CASES = {
    "rls1": (lambda: blocks.RLS(1, lam=0.99), 1, False),
    "rls3": (lambda: blocks.RLS(3, lam=0.99, trace_max=1e4), 3, False),
    "rls2_gated": (lambda: blocks.RLS(2, lam=0.99, gated=True), 2, True),
}


@pytest.mark.parametrize("case", sorted(RLS_CASES))
def test_rls_contract(case, check_contract):
    make, n, gated = RLS_CASES[case]
    inputs = {"phi": _x(400 if n == 1 else (400, n), 20), "target": _x(400, 21)}
    perturb = {}
    if gated:
        inputs["enable"] = _ENABLE
        perturb["enable"] = _ENABLE_OFF
    check_contract(make, inputs, perturb=perturb)


# -- parameter validation --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "param"),
    [
        (lambda: blocks.RLS(2, lam=1.5), "lam"),
        (lambda: blocks.RLS(2, lam=0.0), "lam"),
        (lambda: blocks.RLS(2, lam=np.nan), "lam"),
        (lambda: blocks.RLS(0), "n_params"),
        (lambda: blocks.RLS(2.5), "n_params"),
        (lambda: blocks.RLS(2, p0=-1.0), "p0"),
        (lambda: blocks.RLS(2, p0=np.ones((3, 3))), "p0"),
        (lambda: blocks.RLS(2, p0=np.array([[1.0, 0.5], [0.0, 1.0]])), "p0"),
        (lambda: blocks.RLS(2, p0=np.array([[1.0, 2.0], [2.0, 1.0]])), "p0"),
        (lambda: blocks.RLS(2, trace_max=-1.0), "trace_max"),
        (lambda: blocks.RLS(2, theta0=[1.0, 2.0, 3.0]), "theta0"),
    ],
)
def test_rls_parameter_errors_name_block_and_parameter(make, param):
    with pytest.raises(blocks.BlockError) as info:
        make()
    assert isinstance(info.value, ValueError)
    assert "RLS" in str(info.value) and f"'{param}'" in str(info.value)


def test_rls_theta0_and_matrix_p0(run_block):
    n, lam = 300, 0.97
    phi, d = _x((n, 3), 30), _x(n, 31)
    P0 = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.1], [0.0, 0.1, 3.0]])
    theta0 = np.array([0.1, -0.2, 0.3])
    out = run_block(blocks.RLS(3, lam=lam, p0=P0, theta0=theta0), {"phi": phi, "target": d}, n)
    assert np.array_equal(out["theta"][0], theta0)
    theta, P = theta0.copy(), P0.copy()
    for k in range(n - 1):
        f = phi[k]
        g = P @ f / (lam + f @ P @ f)
        theta = theta + g * (d[k] - theta @ f)
        P = (P - np.outer(g, f @ P)) / lam
    np.testing.assert_allclose(out["theta"][-1], theta, rtol=0, atol=1e-10)
