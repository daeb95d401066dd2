"""DelaylessRegionController: its documented leaky-NLMS equations against a NumPy loop, the
delayless signal path (u(k) reads a(k), no bank delay), convergence in a loop to the Wiener
optimum, the block contract and its argument checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs
from freqsep.blocks import BlockError

N = 400
M = N // 2
ON = np.ones(N)
OFF_AT_M = ON.copy()
OFF_AT_M[M] = 0.0


def _x(n, seed):
    return np.random.default_rng(seed).standard_normal(n)


def test_block_contract(check_contract):
    inputs = {"a": _x(N, 1), "x": _x(N, 2), "e": _x(N, 3), "enable": ON, "excited": 0 * ON}
    lag = {**dict.fromkeys(inputs, 1), "excited": None}
    check_contract(
        lambda: blocks.DelaylessRegionController(4, mu=0.3, leak=0.1),
        inputs,
        perturb={"enable": OFF_AT_M},
        later_effect=lag,
    )


def _reference(a, x, e, enable, n_taps, mu, leak, delta, theta0):
    """The docstring's equations, sample by sample."""
    theta = np.array(theta0, dtype=float)
    u, taps = np.zeros(a.size), np.zeros((a.size, n_taps))
    for k in range(a.size):
        past = np.array([a[k - j] if k - j >= 0 else 0.0 for j in range(n_taps)])
        u[k] = theta @ past
        taps[k] = theta
        if enable[k] > 0.5:
            phi = np.array([x[k - j] if k - j >= 0 else 0.0 for j in range(n_taps)])
            theta = (1 - mu * leak) * theta - mu * phi * e[k] / (delta + phi @ phi)
    return u, taps


@pytest.mark.parametrize("leak", [0.0, 0.2])
def test_output_and_update_are_the_documented_equations(run_block, leak):
    n, L, mu, delta = 300, 5, 0.3, 1e-3
    a, x, e = _x(n, 4), _x(n, 5), _x(n, 6)
    enable = (np.arange(n) % 7 != 3).astype(float)
    theta0 = [0.1, -0.2, 0.3, 0.0, 0.5]
    block = blocks.DelaylessRegionController(
        L, mu=mu, leak=leak, delta=delta, theta0=theta0, supervisor_window=0
    )
    out = run_block(block, {"a": a, "x": x, "e": e, "enable": enable, "excited": 0 * a}, n)
    u, taps = _reference(a, x, e, enable, L, mu, leak, delta, theta0)
    np.testing.assert_allclose(out["u"], u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["theta"], taps, rtol=0, atol=1e-12)


def test_the_signal_path_has_no_delay(run_block):
    """With the taps held, u is W a on the full-band input at the same sample: a one-tap
    W = [1, 0, ...] passes a(k) to u(k), W = [0, 0, 1, 0] gives a(k - 2)."""
    a = _x(50, 7)
    hold = {"a": a, "x": 0 * a, "e": 0 * a, "enable": 0 * a, "excited": 0 * a}
    now = run_block(blocks.DelaylessRegionController(4, theta0=[1.0, 0, 0, 0]), hold, 50)
    np.testing.assert_array_equal(now["u"], a)
    late = run_block(blocks.DelaylessRegionController(4, theta0=[0, 0, 1.0, 0]), hold, 50)
    np.testing.assert_array_equal(late["u"][2:], a[:-2])
    assert np.all(late["u"][:2] == 0)


def _loop(ctrl, n, seed=0):
    """u = W a through R = 0.5 z^-1 into e = d + R u, d = -(0.3 + 0.2 z^-1 + 0.1 z^-2) a
    (white a): the optimum is W = [0.6, 0.4, 0.2, 0] (x = R a, the exact reference). An RLS
    part also gets y = R u (the exact model of its contribution) and w = its own taps (the
    actuator's only part)."""
    a = _x(n, seed)
    d = -signal.lfilter([0.0, 0.5], [1.0], signal.lfilter([0.6, 0.4, 0.2], [1.0], a))
    g = graphs.Graph(fs=1.0)
    g.add("a", blocks.ArraySource(a))
    g.add("d", blocks.ArraySource(d))
    g.add("R", blocks.FIR([0.0, 0.5]))
    g.add("Rx", blocks.FIR([0.0, 0.5]))
    g.add("on", blocks.Constant(1.0))
    g.add("quiet", blocks.Constant(0.0))
    g.add("ctrl", ctrl)
    g.add("e", blocks.Sum("++"))
    g.connect("a", "ctrl.a")
    g.connect("a", "Rx")
    g.connect("Rx", "ctrl.x")
    g.connect("ctrl.u", "R")
    g.connect("d", "e.in0")
    g.connect("R", "e.in1")
    g.connect("e", "ctrl.e")
    g.connect("on", "ctrl.enable")
    g.connect("quiet", "ctrl.excited")
    if ctrl.input("y") is not None:
        g.add("Ry", blocks.FIR([0.0, 0.5]))
        g.connect("ctrl.u", "Ry")
        g.connect("Ry", "ctrl.y")
        g.connect("ctrl.theta", "ctrl.w")
    g.add("theta", blocks.Probe())
    g.connect("ctrl.theta", "theta")
    g.add("pes", blocks.Probe())
    g.connect("e", "pes")
    return g.compile().run(n)


def test_converges_to_the_optimum_and_the_leak_shrinks_the_taps():
    optimum = np.array([0.6, 0.4, 0.2, 0.0])
    out = _loop(blocks.DelaylessRegionController(4, mu=0.5), 20_000)
    np.testing.assert_allclose(out["theta"][-1], optimum, atol=1e-6)
    assert np.mean(out["pes"][-1000:] ** 2) < 1e-12
    leaky = _loop(blocks.DelaylessRegionController(4, mu=0.5, leak=0.05), 20_000)["theta"]
    final = leaky[-5000:].mean(axis=0)
    # white x: E[phi phi' / ||phi||^2] = I / L by symmetry, so the leaky fixed point is
    # (I / L + leak I) W = W_opt / L: the optimum scaled by (1 / L) / (1 / L + leak)
    np.testing.assert_allclose(final, optimum * 0.25 / (0.25 + 0.05), atol=0.01)


def test_arguments_are_checked_by_name():
    with pytest.raises(BlockError, match="'mu' must be in \\(0, 2\\)"):
        blocks.DelaylessRegionController(4, mu=2.0)
    with pytest.raises(BlockError, match="'leak'"):
        blocks.DelaylessRegionController(4, leak=-0.1)
    with pytest.raises(BlockError, match="'theta0'"):
        blocks.DelaylessRegionController(4, theta0=[1.0, 2.0])
    with pytest.raises(BlockError, match="'n_taps'"):
        blocks.DelaylessRegionController(0)


# -- DelaylessRegionFxRLS ---------------------------------------------------------------------


def _orthonormal(n, m, seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, m)))
    return q


def test_rls_block_contract(check_contract):
    V = _orthonormal(4, 3, 0)
    inputs = {
        "a": _x(N, 1),
        "x": _x(N, 2),
        "e": _x(N, 3),
        "y": _x(N, 4),
        "w": np.random.default_rng(5).standard_normal((N, 4)),
        "enable": ON,
        "excited": 0 * ON,
    }
    lag = {**dict.fromkeys(inputs, 1), "excited": None}
    check_contract(
        lambda: blocks.DelaylessRegionFxRLS(V, lam=0.99, p0=10.0, every=1),
        inputs,
        perturb={"enable": OFF_AT_M},
        later_effect=lag,
    )


def _rls_reference(
    V, a, x, e, y, w, enable, excited, lam, p0, every, trace_max, restart=-1, keep_p=False
):
    """The docstring's equations, sample by sample (rls_step written out in NumPy); at the end
    of sample ``restart`` the coefficients go to zero and the covariance starts again (or,
    with ``keep_p``, stays as it is)."""
    L, m = V.shape
    c, P, cap = np.zeros(m), None, None
    u, taps, count = np.zeros(a.size), np.zeros((a.size, L)), 0
    for k in range(a.size):
        if k == restart + 1:
            c, P = np.zeros(m), (P if keep_p else None)
        W = V @ c
        past = np.array([a[k - j] if k - j >= 0 else 0.0 for j in range(L)])
        u[k] = W @ past
        taps[k] = W
        if enable[k] > 0.5 and excited[k] < 0.5:
            count += 1
            if count >= every:
                count = 0
                phi = np.array([x[k - j] if k - j >= 0 else 0.0 for j in range(L)])
                if P is None:
                    power = phi @ phi / L
                    P, cap = p0 / power * np.eye(m), trace_max / power
                z = V.T @ phi
                e_m = e[k] - y[k] + w[k] @ phi
                g = P @ z / (lam + z @ P @ z)
                c = c - g * e_m
                P = (P - np.outer(g, z @ P)) / lam
                if np.trace(P) > cap:
                    P *= cap / np.trace(P)
    return u, taps


@pytest.mark.parametrize("every", [1, 3])
def test_rls_output_and_update_are_the_documented_equations(run_block, every):
    n, L, m = 240, 5, 3
    V = _orthonormal(L, m, 6)
    a, x, e, y = _x(n, 7), _x(n, 8), _x(n, 9), _x(n, 10)
    w = np.random.default_rng(11).standard_normal((n, L))
    enable = (np.arange(n) % 11 != 4).astype(float)
    excited = (np.arange(n) % 17 == 2).astype(float)
    kw = {"lam": 0.97, "p0": 10.0, "every": every, "trace_max": 50.0}
    block = blocks.DelaylessRegionFxRLS(V, supervisor_window=0, **kw)
    ins = {"a": a, "x": x, "e": e, "y": y, "w": w, "enable": enable, "excited": excited}
    out = run_block(block, ins, n)
    u, taps = _rls_reference(V, a, x, e, y, w, enable, excited, kw["lam"], kw["p0"], every, 50.0)
    np.testing.assert_allclose(out["theta"], taps, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out["u"], u, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    ("n", "m"), [(64, 16), (64, 23), (40, 36), (9, 7), (5, 1), (1, 1), (12, 4), (17, 16)]
)
def test_band_regressor_and_taps_are_the_scalar_sums_bit_for_bit(n, m):
    """The part's two long sums (the regressor sixteen or four columns at a time in vector
    lanes, the rest one by one) give the scalar loops' results to the last bit:
    ``z_col = V[0, col] x + V[1, col] x(k-1) + ...`` and
    ``theta_j = ((0 + Vt[0, j] c_0) + Vt[1, j] c_1) + ...``, in those orders."""
    from freqsep.blocks.delayless import _band_regressor, _taps_from_coefficients
    from freqsep.blocks.lines import line_push, line_state

    rng = np.random.default_rng(n * 100 + m)
    V = rng.standard_normal((n, m))
    line, head = line_state(n - 1)
    for v in rng.standard_normal(3 * n):
        line_push(line, head, v)
    x = float(rng.standard_normal())
    past = [float(line[head[0] + j - 1]) for j in range(1, n)]
    z = np.full(m, np.nan)
    _band_regressor(V, x, line, head, z)
    for col in range(m):
        acc = float(V[0, col]) * x
        for j in range(1, n):
            acc += float(V[j, col]) * past[j - 1]
        assert z[col] == acc
    c = rng.standard_normal(m)
    Vt = np.ascontiguousarray(V.T)
    theta = np.full(n, np.nan)
    _taps_from_coefficients(theta, Vt, c)
    for j in range(n):
        acc = 0.0
        for col in range(m):
            acc += float(Vt[col, j]) * float(c[col])
        assert theta[j] == acc


def test_rls_part_solves_the_regression_at_once_and_keeps_to_its_basis():
    """With the exact model the modified error is an exact regression: RLS reaches the
    optimum in a few hundred samples (NLMS needs thousands). In a basis that holds only part
    of the optimum, the taps stay in the basis and reach the projection's least-squares fit:
    for white x the optimum's orthogonal projection onto the basis."""
    optimum = np.array([0.6, 0.4, 0.2, 0.0])
    out = _loop(blocks.DelaylessRegionFxRLS(np.eye(4), lam=0.999, every=1), 3_000)
    np.testing.assert_allclose(out["theta"][500], optimum, atol=1e-3)
    np.testing.assert_allclose(out["theta"][-1], optimum, atol=1e-5)
    assert np.mean(out["pes"][-500:] ** 2) < 1e-9
    V = _orthonormal(4, 2, 12)
    part = _loop(blocks.DelaylessRegionFxRLS(V, lam=0.9995, every=2), 40_000)["theta"]
    final = part[-10_000:].mean(axis=0)
    np.testing.assert_allclose(final, V @ (V.T @ optimum), atol=0.02)
    np.testing.assert_allclose(final, V @ (V.T @ final), atol=1e-12)  # in the basis


def test_rls_arguments_are_checked_by_name():
    with pytest.raises(BlockError, match="'basis'"):
        blocks.DelaylessRegionFxRLS(np.ones((4, 2)))  # not orthonormal
    with pytest.raises(BlockError, match="'basis'"):
        blocks.DelaylessRegionFxRLS(np.eye(3)[:, :0])
    with pytest.raises(BlockError, match="'lam'"):
        blocks.DelaylessRegionFxRLS(np.eye(3), lam=1.5)
    with pytest.raises(BlockError, match="'every'"):
        blocks.DelaylessRegionFxRLS(np.eye(3), every=0)
    with pytest.raises(BlockError, match="'min_band_share'"):
        blocks.DelaylessRegionFxRLS(np.eye(3), min_band_share=1.0)


def test_rls_watched_part_follows_the_plant_watch(run_block):
    """A watched part (supervisor_bands = 2): a PlantWatch mute (command 1 over [1000, 1500))
    outputs zero and holds the coefficients from the sample after the command (no
    feedthrough), a reset (command 2 at 1500, the sample after the probe) zeroes taps and
    coefficients and keeps the covariance. Against the documented equations with the muted
    samples not adapting and a restart of the coefficients at 1500 (no window ends within the
    run)."""
    n, L, m = 2600, 5, 3
    V = _orthonormal(L, m, 6)
    a, x, e, y = _x(n, 7), _x(n, 8), _x(n, 9), _x(n, 10)
    w = np.random.default_rng(11).standard_normal((n, L))
    bands = np.random.default_rng(12).standard_normal((n, 2))
    enable, excited = np.ones(n), np.zeros(n)
    command = np.zeros(n)
    command[1000:1500] = blocks.plantwatch.MUTE
    command[1500] = blocks.plantwatch.RESET
    kw = {"lam": 0.97, "p0": 10.0, "every": 1, "trace_max": 50.0}
    block = blocks.DelaylessRegionFxRLS(
        V, supervisor_window=5_000, supervisor_bands=2, supervisor_slot=0, **kw
    )
    ins = {"a": a, "x": x, "e": e, "y": y, "w": w, "enable": enable, "excited": excited}
    done = np.full(n, 2.0)  # the scheduler's region: its schedule is done
    out = run_block(block, {**ins, "bands": bands, "command": command, "region": done}, n)
    held = enable.copy()
    held[1001:1501] = 0.0
    u, taps = _rls_reference(
        V, a, x, e, y, w, held, excited, 0.97, 10.0, 1, 50.0, restart=1500, keep_p=True
    )
    muted = np.zeros(n, dtype=bool)
    muted[1001:1501] = True
    assert np.all(out["u"][muted] == 0.0) and np.all(out["theta"][muted] == 0.0)
    np.testing.assert_allclose(out["theta"][~muted], taps[~muted], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out["u"][~muted], u[~muted], rtol=1e-9, atol=1e-9)
    assert np.all(out["theta"][1501] == 0.0) and np.any(out["theta"][1600] != 0.0)


@pytest.mark.parametrize("share", [1e-2, 1e-5])
def test_rls_watched_part_adapts_only_where_its_band_holds_vibration(run_block, share):
    """A watched part measures every band's PES in its first window (enable off, taps zero);
    its own band (slot 1) holding ``share`` of the total: above MIN_BAND_SHARE it adapts from
    the next window on (its taps move at once), below it its taps stay zero for the rest of
    the run (each window with them zero measures the bands again: the share stays below)."""
    n, w, L = 6_000, 1_200, 4
    rng = np.random.default_rng(21)
    bands = rng.standard_normal((n, 2)) * np.array([1.0, np.sqrt(share)])
    enable = (np.arange(n) >= w).astype(float)
    block = blocks.DelaylessRegionFxRLS(
        _orthonormal(L, 3, 0),
        lam=0.99,
        every=1,
        supervisor_window=w,
        supervisor_bands=2,
        supervisor_slot=1,
    )
    ins = {
        "a": rng.standard_normal(n),
        "x": rng.standard_normal(n),
        "e": bands[:, 1],
        "y": np.zeros(n),
        "w": np.zeros((n, L)),
        "enable": enable,
        "excited": np.zeros(n),
        "bands": bands,
        "command": np.zeros(n),
        "region": np.full(n, 2.0),
    }
    theta = run_block(block, ins, n)["theta"]
    assert np.all(theta[: w + 1] == 0.0)
    if share < blocks.delayless.MIN_BAND_SHARE:
        assert np.all(theta == 0.0)
    else:
        assert np.all(np.any(theta[w + 2 : w + 1_000] != 0.0, axis=1))


def _watched_run(n: int, w: int) -> dict[str, np.ndarray]:
    """A watched part's inputs (slot 1 of 2 bands, windows of ``w``): its band's PES tripled
    from ``2 w`` on (a harmful window), a PlantWatch mute over ``[3 w, 4 w)`` and a reset at
    ``4 w``; the region's schedule done from ``2 w``."""
    rng = np.random.default_rng(3)
    bands = rng.standard_normal((n, 2)) * np.r_[np.ones(2 * w), 3.0 * np.ones(n - 2 * w)][:, None]
    command = np.zeros(n)
    command[3 * w : 4 * w] = blocks.plantwatch.MUTE
    command[4 * w] = blocks.plantwatch.RESET
    return {
        "a": rng.standard_normal(n),
        "x": rng.standard_normal(n),
        "e": bands[:, 1],
        "y": rng.standard_normal(n),
        "w": rng.standard_normal((n, 4)),
        "enable": np.ones(n),
        "excited": np.zeros(n),
        "bands": bands,
        "command": command,
        "region": np.where(np.arange(n) < 2 * w, 0.0, 2.0),
    }


def _watched_part(w: int, **kw) -> blocks.DelaylessRegionFxRLS:
    return blocks.DelaylessRegionFxRLS(
        _orthonormal(4, 3, 0),
        lam=0.99,
        supervisor_window=w,
        supervisor_bands=2,
        supervisor_slot=1,
        **kw,
    )


def test_rls_watched_part_contract(check_contract):
    """The block contract of a watched part, with windows short enough that the band watch
    judges, probes and follows a mute and a reset within the run."""
    n, w = 7_000, 1_200
    check_contract(
        lambda: _watched_part(w, every=1),
        _watched_run(n, w),
        n=n,
        later_effect={
            "bands": None,
            "command": None,
            "excited": None,
            "enable": None,
            "region": None,
        },
    )


def test_rls_part_theta_output_is_the_taps_of_the_previous_sample(make_rig):
    """``theta_out`` is copied from the taps only after an update changed them (a step, a
    probe's or a mute's start or end, a strike): at every sample of a watched run with probes,
    a mute and a reset, the ``theta`` output equals the taps the previous sample left (the
    state), and ``revision`` grows at every sample where the output changed. (Rechecks after
    every good window: an innocent probe at 2,400, a mute at 3,600, a reset at 4,800 and a
    guilty probe at 7,200.)"""
    n, w = 12_000, 1_200
    block = _watched_part(w, every=2, supervisor_recheck=1)
    ins = _watched_run(n, w)
    rig = make_rig(block)
    theta, revision, taps = np.zeros((n, 4)), np.zeros(n), np.zeros((n + 1, 4))
    taps[0] = rig.state()["theta"]
    for k in range(n):
        out = rig.run(1, {p: v[k : k + 1] for p, v in ins.items()})
        theta[k], revision[k] = out["theta"][0], out["revision"][0]
        taps[k + 1] = rig.state()["theta"]
    np.testing.assert_array_equal(theta, taps[:-1])
    state = rig.state()
    assert state["sup_probes"][0] >= 2 and state["sup_events"][0] >= 2
    changed = np.any(np.diff(theta, axis=0) != 0.0, axis=1)
    assert changed.sum() > 100 and np.all(np.diff(revision)[changed] >= 1.0)
    assert np.all(np.diff(revision) >= 0.0)


def test_rls_part_taps_written_by_set_state_reach_the_outputs(make_rig):
    """Taps written with ``Simulation.set_state`` are the ``theta`` output, and the taps of
    ``u``, from the next sample on, as when the update changes them (no stale cache)."""
    n, L = 40, 4
    ins = {
        "a": _x(2 * n, 1),
        "x": _x(2 * n, 2),
        "e": _x(2 * n, 3),
        "y": np.zeros(2 * n),
        "w": np.zeros((2 * n, L)),
        "enable": np.zeros(2 * n),  # not adapting: only set_state changes the taps
        "excited": np.zeros(2 * n),
    }
    rig = make_rig(blocks.DelaylessRegionFxRLS(_orthonormal(L, 3, 0), supervisor_window=0))
    first = rig.run(n, {p: v[:n] for p, v in ins.items()})
    assert np.all(first["theta"] == 0.0)
    taps = np.array([0.5, -0.25, 0.125, 2.0])
    rig.sim.set_state("dut", "theta", taps)
    out = rig.run(n, {p: v[n:] for p, v in ins.items()})
    np.testing.assert_array_equal(out["theta"], np.tile(taps, (n, 1)))
    a = ins["a"]
    want = [taps @ a[k - np.arange(L)] for k in range(n, 2 * n)]
    np.testing.assert_allclose(out["u"], want, rtol=1e-12)
    assert out["revision"][0] == first["revision"][-1] + 1
