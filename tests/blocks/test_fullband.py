"""Full-band filtered-x blocks (blocks/fullband.py) and online secondary-path modelling
(blocks/secondary_path.py), against numpy / scipy references.

The closed-loop tests wire the block under test with known FIR actuator paths R_c
(``blocks.FIR``) and the PES ``e = d + sum_c R_c u_c``; the references are
``numpy.linalg.lstsq`` on lagged filtered-reference regressors and ``scipy.signal.lfilter``.
"""

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs
from freqsep.testing import check_block

FS = 41_760.0
N_CHECK = 400

# two FIR actuator paths with b0 = 0 (one sample of delay, as the paper's R_V and R_M)
R_TRUE = [
    np.array([0.0, 0.8, -0.3, 0.1, 0.05, -0.02]),
    np.array([0.0, 0.1, 0.4, 0.35, 0.2, 0.1]),
]


def _check_inputs(names, seed=0):
    rng = np.random.default_rng(seed)
    inputs = {k: rng.standard_normal(N_CHECK) for k in names}
    inputs["enable"] = np.r_[np.zeros(50), np.ones(N_CHECK - 50)]
    return inputs


# enable is a switch: a random change at sample m may leave it above 0.5, so turn it off there
_OFF = np.r_[np.zeros(50), np.ones(N_CHECK - 50)]
_OFF[N_CHECK // 2] = 0.0


@pytest.mark.parametrize(
    "make",
    [
        lambda: blocks.FullbandFxRLS(4, 2, lam=0.999, p0=1.0),
        lambda: blocks.FullbandFxRLS(1, 1),
        lambda: blocks.FullbandFxRLS(3, 2, modified=True),
        lambda: blocks.FullbandFxNLMS(4, 2, mu=0.1),
        lambda: blocks.FullbandFxNLMS(3, 1, mu=0.1, modified=True),
    ],
    ids=["rls", "rls-1tap", "rls-modified", "nlms", "nlms-modified"],
)
def test_fullband_blocks_pass_the_contract_check(make):
    names = [p.name for p in make().inputs if p.name != "enable"]
    check_block(make, _check_inputs(names), perturb={"enable": _OFF})


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_online_secondary_path_passes_the_contract_check(delay):
    # with delay D, v(k) first enters the update at sample k + D, the output one sample later
    check_block(
        lambda: blocks.OnlineSecondaryPath(8, 0.1, delay=delay),
        _check_inputs(["v", "e"]),
        perturb={"enable": _OFF},
        later_effect={"v": delay + 1},
    )


def _loop(ctrl, a, d, paths, models=None, n=None):
    """``ctrl`` in closed loop with FIR paths; filtered references through ``models``
    (default the true paths). Returns the PES record and the simulation."""
    models = paths if models is None else models
    m = len(paths)
    g = graphs.Graph(fs=FS)
    g.add("a", blocks.ArraySource(a))
    g.add("d", blocks.ArraySource(d))
    g.add("on", blocks.Constant(1.0))
    g.add("ctrl", ctrl)
    g.add("e", blocks.Sum("+" * (1 + m)))
    g.connect("d", "e.in0")
    g.connect("a", "ctrl.a")
    g.connect("on", "ctrl.enable")
    g.connect("e", "ctrl.e")
    for c in range(m):
        g.add(f"R{c}", blocks.FIR(paths[c]))
        g.add(f"x{c}", blocks.FIR(models[c]))
        g.connect(f"ctrl.u{c}", f"R{c}")
        g.connect(f"R{c}", f"e.in{c + 1}")
        g.connect("a", f"x{c}")
        g.connect(f"x{c}", f"ctrl.x{c}")
        if ctrl.input(f"y{c}") is not None:
            g.connect(f"R{c}", f"ctrl.y{c}")
    g.add("pes", blocks.Probe())
    g.connect("e", "pes")
    sim = g.compile()
    return sim.run(a.size if n is None else n)["pes"], sim


def _lagged(x, T):
    return np.column_stack([np.r_[np.zeros(j), x[: x.size - j]] for j in range(T)])


def _lstsq_optimum(a, d, paths, T):
    """argmin_w ||d + X w||, X = [lagged R_c a] (numpy only)."""
    X = np.hstack([_lagged(signal.lfilter(r, [1.0], a), T) for r in paths])
    w, *_ = np.linalg.lstsq(X, -d, rcond=None)
    return w, X


def _signals(n, seed):
    rng = np.random.default_rng(seed)
    a = signal.lfilter([1.0], [1.0, -0.6], rng.standard_normal(n))
    # d: partly what the controller can cancel, partly not (white noise and a non-causal part)
    d = signal.lfilter([0.3, -0.5, 0.8, 0.2, -0.1, 0.05], [1.0, -0.3], a)
    d = d + 0.2 * np.roll(a, -2) + 0.05 * rng.standard_normal(n)
    return a, d


@pytest.mark.parametrize("modified", [False, True])
def test_fullband_fxrls_converges_to_the_batch_least_squares_optimum(modified):
    """Two actuators, 4 taps each, FIR paths, no noise on the paths: with lambda = 1 the
    joint FxRLS ends at numpy's lstsq optimum over the whole run (to 2e-3 of the largest
    weight; 1e-2 for the plain update) and within 0.01 dB of its residual power. The plain
    update needs a small p0 (large first steps through the plant's delay blow the loop up),
    so a longer run for the prior's ridge bias (about 1 / (p0 lambda_min(X^T X))) to fade."""
    n, T = (100_000, 4) if not modified else (20_000, 4)
    a, d = _signals(n, 0)
    p0 = 1e3 if modified else 10.0
    ctrl = blocks.FullbandFxRLS(T, 2, lam=1.0, p0=p0, trace_max=None, modified=modified)
    e, sim = _loop(ctrl, a, d, R_TRUE)
    w_hat = sim.state("ctrl")["theta"]
    w_opt, X = _lstsq_optimum(a, d, R_TRUE, T)
    tol = 2e-3 if modified else 1e-2  # plain: plus the bias of the early closed-loop steps
    np.testing.assert_allclose(w_hat, w_opt, rtol=0, atol=tol * np.max(np.abs(w_opt)))
    # the PES of the last half against the optimum's residual
    half = n // 2
    opt = d + X @ w_opt
    got_db = 10 * np.log10(np.sum(d[half:] ** 2) / np.sum(e[half:] ** 2))
    opt_db = 10 * np.log10(np.sum(d[half:] ** 2) / np.sum(opt[half:] ** 2))
    assert opt_db > 3.0  # the test is not trivial
    assert abs(got_db - opt_db) < 0.01
    # the block's weights split per actuator
    w0, w1 = ctrl.weights(w_hat)
    np.testing.assert_array_equal(np.r_[w0, w1], w_hat)


@pytest.mark.parametrize("modified", [False, True])
def test_fullband_fxrls_realisable_disturbance_is_cancelled_exactly(modified):
    """d = -sum_c R_c W_c a exactly: the optimum is W (lstsq finds it) and the loop's PES
    goes to 0 (below 1e-9 of d at the end; lambda < 1 forgets the initial F = p0 I)."""
    n, T = 6_000, 4
    rng = np.random.default_rng(3)
    a = signal.lfilter([1.0], [1.0, -0.5], rng.standard_normal(n))
    W = [np.array([0.5, -0.2, 0.1, 0.05]), np.array([-0.3, 0.4, 0.0, 0.2])]
    d = -sum(signal.lfilter(R_TRUE[c], [1.0], signal.lfilter(W[c], [1.0], a)) for c in range(2))
    w_opt, _ = _lstsq_optimum(a, d, R_TRUE, T)
    np.testing.assert_allclose(w_opt, np.r_[W[0], W[1]], atol=1e-10)
    ctrl = blocks.FullbandFxRLS(T, 2, lam=0.995, p0=1e3, modified=modified)
    e, sim = _loop(ctrl, a, d, R_TRUE)
    np.testing.assert_allclose(sim.state("ctrl")["theta"], w_opt, atol=1e-7)
    assert np.max(np.abs(e[-500:])) < 1e-9 * np.max(np.abs(d))


def test_fullband_fxrls_first_step_has_the_documented_sign():
    """One update from theta = 0, F = p0 I: theta = -p0 phi e / (lambda + p0 phi^T phi), phi
    the filtered references at sample 0 (the minus sign: e = d + R u). Flipping the sign
    convention fails this test and makes the loop tests diverge."""
    rng = np.random.default_rng(7)
    n, T, lam, p0 = 3, 3, 0.99, 2.0
    inputs = {k: rng.standard_normal(n) for k in ("a", "x0", "x1", "e")}
    inputs["enable"] = np.array([1.0, 0.0, 0.0])
    from freqsep.testing import Rig

    rig = Rig(blocks.FullbandFxRLS(T, 2, lam=lam, p0=p0))
    out = rig.run(n, inputs)
    phi = np.zeros(2 * T)
    phi[0], phi[T] = inputs["x0"][0], inputs["x1"][0]
    e0 = inputs["e"][0]
    want = -p0 * phi * e0 / (lam + p0 * phi @ phi)
    np.testing.assert_allclose(rig.state()["theta"], want, rtol=1e-13)
    # outputs: u_c(1) = w_c^T [a(1), a(0), 0]
    a = inputs["a"]
    np.testing.assert_allclose(out["u0"][1], want[0] * a[1] + want[1] * a[0], rtol=1e-13)
    np.testing.assert_allclose(out["u1"][1], want[T] * a[1] + want[T + 1] * a[0], rtol=1e-13)
    assert out["u0"][0] == 0.0 and out["u1"][0] == 0.0


def test_fullband_fxnlms_step_and_convergence():
    """The NLMS step is theta -= mu e phi / (delta + phi^T phi) (one step checked in numpy);
    in closed loop it approaches the lstsq optimum's residual power (within 0.2 dB)."""
    rng = np.random.default_rng(8)
    T, mu, delta = 3, 0.3, 1e-3
    inputs = {k: rng.standard_normal(3) for k in ("a", "x0", "e")}
    inputs["enable"] = np.array([1.0, 0.0, 0.0])
    from freqsep.testing import Rig

    rig = Rig(blocks.FullbandFxNLMS(T, 1, mu=mu, delta=delta))
    rig.run(3, inputs)
    phi = np.array([inputs["x0"][0], 0.0, 0.0])
    want = -mu * inputs["e"][0] * phi / (delta + phi @ phi)
    np.testing.assert_allclose(rig.state()["theta"], want, rtol=1e-13)

    n = 60_000
    a, d = _signals(n, 1)
    e, _ = _loop(blocks.FullbandFxNLMS(4, 2, mu=0.02), a, d, R_TRUE)
    w_opt, X = _lstsq_optimum(a, d, R_TRUE, 4)
    opt = d + X @ w_opt
    tail = slice(n - 10_000, n)
    got_db = 10 * np.log10(np.sum(d[tail] ** 2) / np.sum(e[tail] ** 2))
    opt_db = 10 * np.log10(np.sum(d[tail] ** 2) / np.sum(opt[tail] ** 2))
    assert opt_db - 0.2 < got_db <= opt_db + 0.01


def _ospm_run(r, v, e, mu, delay, taps):
    g = graphs.Graph(fs=FS)
    g.add("v", blocks.ArraySource(v))
    g.add("e", blocks.ArraySource(e))
    g.add("on", blocks.Constant(1.0))
    g.add("m", blocks.OnlineSecondaryPath(taps, mu, delay=delay))
    g.connect("v", "m.v")
    g.connect("e", "m.e")
    g.connect("on", "m.enable")
    g.add("g", blocks.Probe(decimation=100))
    g.connect("m.g", "g")
    return g.compile().run(v.size)["g"]


@pytest.mark.parametrize("delay", [0, 1])
def test_online_secondary_path_recovers_a_fir_path(delay):
    """White excitation v, e = lfilter(r, 1, v): the model is r to 1e-10 after 6000 samples
    (NLMS on a noise-free, exactly representable path converges geometrically)."""
    rng = np.random.default_rng(4)
    n, taps = 6_000, 8
    r = np.r_[R_TRUE[1], np.zeros(taps - R_TRUE[1].size)]
    v = 0.3 * rng.standard_normal(n)
    e = signal.lfilter(r, [1.0], v)
    G = _ospm_run(r, v, e, 0.5, delay, taps)
    np.testing.assert_allclose(G[-1], r, rtol=0, atol=1e-10)
    assert np.all(G[0] == 0.0)
    assert G[-1][0] == 0.0 if delay == 1 else True  # the known delay tap is never adapted


def test_online_secondary_path_is_unbiased_under_a_disturbance():
    """e = R v + a large disturbance uncorrelated with v (as the vibration in the PES): the
    averaged model of the last half is within 4 standard errors of r on every tap."""
    rng = np.random.default_rng(5)
    n, taps, mu = 200_000, 8, 0.01
    r = np.r_[R_TRUE[0], np.zeros(taps - R_TRUE[0].size)]
    v = rng.standard_normal(n)
    dist = signal.lfilter([1.0], [1.0, -0.9], rng.standard_normal(n))  # coloured, std ~2.3
    e = signal.lfilter(r, [1.0], v) + dist
    G = _ospm_run(r, v, e, mu, 1, taps)
    tail = G[G.shape[0] // 2 :]
    err = tail.mean(axis=0) - r
    # NLMS tap noise ~ sqrt(mu / 2 var(dist) / (taps var(v))) per sample, averaged over
    # tail.shape[0] records spaced 100 samples (about mu * 100 / taps apart in correlation)
    tap_std = np.sqrt(mu / 2 * np.var(dist) / (taps - 1))
    assert np.max(np.abs(err[1:])) < 4 * tap_std
    assert np.max(np.abs(err[1:])) < 0.05 * np.max(np.abs(r))
    assert err[0] == -r[0] == 0.0
