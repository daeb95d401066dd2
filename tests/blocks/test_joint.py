"""Joint-phase blocks (blocks/joint.py) and the scheduler's joint phase, against scipy / numpy
least-squares references."""

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs

FS = 41_760.0


def test_cross_correlation_identifier_recovers_a_fir_plant_within_its_statistical_error():
    rng = np.random.default_rng(0)
    n, T, level = 60_000, 16, 3.0
    r = signal.lfilter([0.0, 0.5, -0.2], [1.0, -0.6], np.r_[1.0, np.zeros(T - 1)])  # R's taps
    w = rng.standard_normal(n)
    noise = 2.0 * rng.standard_normal(n)
    e = signal.lfilter(r, [1.0], level * w) + noise
    g = graphs.Graph(fs=FS)
    g.add("e", blocks.ArraySource(e))
    g.add("w", blocks.ArraySource(w))
    g.add("on", blocks.Constant(1.0))
    g.add("id", blocks.CrossCorrelationIdentifier(T, level))
    for p in ("e", "w"):
        g.connect(p, f"id.{p}")
    g.connect("on", "id.enable")
    g.add("g", blocks.Probe())
    g.connect("id.g", "g")
    g.add("noise", blocks.Probe())
    g.connect("id.noise", "noise")
    rec = g.compile().run(n)
    G = rec["g"][-1]
    assert np.all(rec["g"][0] == 0.0)  # output at k is the estimate before sample k
    # independent reference: the same correlation sums in numpy over samples 0..n-2 (the
    # record at n-1 is the estimate before sample n-1)
    m = n - 1
    c = np.array([np.dot(e[j:m], w[: m - j]) for j in range(T)])
    np.testing.assert_allclose(G, c / (level * np.sum(w[:m] ** 2)), rtol=1e-9, atol=1e-12)
    # statistical error per tap ~ std(e) / (level sqrt(n)); 5 sigma
    sigma = np.std(e) / (level * np.sqrt(n))
    assert np.max(np.abs(G - r)) < 5 * sigma
    assert np.max(np.abs(G - r)) < 0.05 * np.max(np.abs(r))
    # the noise output: sqrt(sum e^2) / (level sum w^2), that standard deviation per tap
    np.testing.assert_allclose(
        rec["noise"][-1], np.sqrt(np.sum(e[:m] ** 2)) / (level * np.sum(w[:m] ** 2)), rtol=1e-9
    )
    assert rec["noise"][-1] == pytest.approx(sigma, rel=0.01)
    # and it predicts the taps' error: their spread over the taps beyond R's memory
    assert np.std(G[8:] - r[8:]) == pytest.approx(rec["noise"][-1], rel=0.6)


def test_cross_correlation_identifier_holds_when_disabled():
    rng = np.random.default_rng(1)
    n = 400
    en = np.r_[np.ones(150), np.zeros(n - 150)]
    g = graphs.Graph(fs=FS)
    for name, x in (("e", rng.standard_normal(n)), ("w", rng.standard_normal(n)), ("en", en)):
        g.add(name, blocks.ArraySource(x))
    g.add("id", blocks.CrossCorrelationIdentifier(8, 2.0))
    g.connect("e", "id.e")
    g.connect("w", "id.w")
    g.connect("en", "id.enable")
    g.add("g", blocks.Probe())
    g.connect("id.g", "g")
    rec = g.compile().run(n)
    assert np.any(rec["g"][150] != 0.0)
    assert np.all(rec["g"][151:] == rec["g"][151])


def test_cross_correlation_identifier_sums_written_by_set_state_reach_the_output():
    """``g = c / (level s)`` is cached between updates; sums written with
    ``Simulation.set_state`` while disabled are the output from the next sample on."""
    n, T = 50, 4
    g = graphs.Graph(fs=FS)
    g.add("z", blocks.Constant(0.0))
    g.add("id", blocks.CrossCorrelationIdentifier(T, 2.0))
    for p in ("e", "w", "enable"):
        g.connect("z", f"id.{p}")
    g.add("g", blocks.Probe())
    g.connect("id.g", "g")
    sim = g.compile()
    assert np.all(sim.run(n)["g"] == 0.0)
    sim.set_state("id", "c", [1.0, -2.0, 0.5, 4.0])
    sim.set_state("id", "sww", [0.25])
    np.testing.assert_array_equal(sim.run(n)["g"], np.tile([2.0, -4.0, 1.0, 8.0], (n, 1)))


def _fir_reference_run(block, a, taps, enable, use=None):
    """x of a FIRReference over the signal a, with the constant model taps and the given enable
    (and, gated, use) signals."""
    g = graphs.Graph(fs=FS)
    g.add("a", blocks.ArraySource(a))
    g.add("G", blocks.Constant(taps))
    g.add("x", block)
    g.connect("a", "x.a")
    g.connect("G", "x.g")
    for port, signal_ in (("enable", enable), ("use", use)):
        if signal_ is not None:
            g.add(port, blocks.ArraySource(signal_))
            g.connect(port, f"x.{port}")
    g.add("p", blocks.Probe())
    g.connect("x", "p")
    return g.compile().run(a.size)["p"]


@pytest.mark.parametrize("every, span", [(1, 1), (4, 2), (16, 4), (5, 5), (3, 7)])
def test_fir_reference_equals_lfilter_where_it_is_read(every, span):
    """Enabled, x = lfilter(g, 1, a) at the samples a step every ``every`` samples reads
    (x(k) .. x(k - span + 1) at k = 0 mod every), 0 at the others; disabled, 0."""
    rng = np.random.default_rng(2)
    n, T = 3000, 12
    a = rng.standard_normal(n)
    taps = rng.standard_normal(T)
    on = (np.arange(n) >= 1000).astype(float)
    x = _fir_reference_run(blocks.FIRReference(T, every=every, span=span), a, taps, on)
    assert np.all(x[:1000] == 0.0)  # disabled: no output, but the delay line keeps running
    k = np.arange(n)
    read = np.zeros(n, dtype=bool)
    for j in range(min(span, every)):
        read[(k + j) % every == 0] = True
    read[:1000] = False
    ref = signal.lfilter(taps, [1.0], a)
    np.testing.assert_allclose(x[read], ref[read], rtol=0, atol=1e-12)
    assert np.all(x[~read] == 0.0)
    assert read.sum() == pytest.approx(2000 * min(span, every) / every, abs=span)


def test_gated_fir_reference_is_zero_unless_its_model_is_significant():
    """``gated``: x = lfilter(g, 1, a) only while both ``enable`` and ``use`` are on; the delay
    line runs throughout, so x is exact from the first sample ``use`` comes back."""
    rng = np.random.default_rng(5)
    n, T = 600, 9
    a = rng.standard_normal(n)
    taps = rng.standard_normal(T)
    use = ((np.arange(n) // 100) % 2 == 0).astype(float)
    x = _fir_reference_run(blocks.FIRReference(T, gated=True), a, taps, np.ones(n), use)
    ref = signal.lfilter(taps, [1.0], a)
    on = use > 0.5
    np.testing.assert_allclose(x[on], ref[on], rtol=0, atol=1e-12)
    assert np.all(x[~on] == 0.0) and np.any(ref[~on] != 0.0)


def joint_graph(a_list, d, plants, n_q, enable, theta_init, p0=1e3, lam=1.0, **kw):
    """e = d + sum_i R_i u_i, u_i from the joint controller; x_i = R_i a_i (exact models)."""
    N = len(a_list)
    g = graphs.Graph(fs=FS)
    g.add("d", blocks.ArraySource(d))
    g.add("en", blocks.ArraySource(enable))
    g.add("J", blocks.JointFxRLSController(N, n_q, lam=lam, p0=p0, trace_max=1e9, **kw))
    g.add("ma", blocks.Mux([1] * N))
    g.add("mx", blocks.Mux([1] * N))
    g.add("th0", blocks.Constant(theta_init))
    g.add("e", blocks.Sum("+" * (N + 1)))
    g.connect("d", "e.in0")
    for i, (a, b) in enumerate(zip(a_list, plants, strict=True)):
        g.add(f"a{i}", blocks.ArraySource(a))
        g.add(f"R{i}", blocks.FIR(b))
        g.add(f"Rx{i}", blocks.FIR(b))
        g.connect(f"a{i}", f"ma.in{i}")
        g.connect(f"a{i}", f"Rx{i}")
        g.connect(f"Rx{i}", f"mx.in{i}")
        g.chain(f"J.u{i}", f"R{i}", f"e.in{i + 1}")
        g.add(f"pu{i}", blocks.Probe())
        g.connect(f"J.u{i}", f"pu{i}")
    g.connect("ma", "J.a")
    g.connect("mx", "J.x")
    g.connect("th0", "J.theta_init")
    g.connect("e", "J.e")
    g.connect("en", "J.enable")
    for src, probe in (("e", "p_e"), ("J.theta", "p_theta")):
        g.add(probe, blocks.Probe())
        g.connect(src, probe)
    return g


def two_region_problem(n, seed=3):
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(n)
    a0 = signal.lfilter([1.0], [1.0, -0.7], v)  # coupled references (same source)
    a1 = signal.lfilter([1.0, 0.5], [1.0, 0.3], v) + 0.5 * rng.standard_normal(n)
    plants = [[0.0, 1.0, 0.4], [0.0, 0.6, -0.3]]
    d = signal.lfilter([0.3, -0.8, 0.2, 0.1], [1.0, -0.2], v) + 1e-2 * rng.standard_normal(n)
    return [a0, a1], d, plants


def joint_least_squares(a_list, d, plants, n_q):
    """The independent reference: min || d + sum_i sum_j w_ij (R_i a_i)(k - j) ||; (X, w)."""
    n = d.size
    cols = []
    for a, b in zip(a_list, plants, strict=True):
        x = signal.lfilter(b, [1.0], a)
        cols += [np.r_[np.zeros(j), x[: n - j]] for j in range(n_q)]
    X = np.column_stack(cols)
    return X, np.linalg.lstsq(X, -d, rcond=None)[0]


def test_joint_controller_converges_to_the_joint_least_squares_optimum():
    n, n_q = 40_000, 3
    a_list, d, plants = two_region_problem(n)
    g = joint_graph(a_list, d, plants, n_q, np.ones(n), np.zeros(2 * n_q))
    rec = g.compile().run(n)
    # independent reference: min || d + sum_i sum_j w_ij (R_i a_i)(k - j) ||
    X, w_ls = joint_least_squares(a_list, d, plants, n_q)
    np.testing.assert_allclose(rec["p_theta"][-1], w_ls, atol=5e-3)
    e_ls = d + X @ w_ls
    tail = slice(n - 5000, n)
    assert np.mean(rec["p_e"][tail] ** 2) < 1.05 * np.mean(e_ls[tail] ** 2)


def test_joint_controller_applies_theta_init_before_and_holds_after():
    n, n_q = 6000, 2
    a_list, d, plants = two_region_problem(n, seed=4)
    enable = np.zeros(n)
    enable[2000:4000] = 1.0
    th0 = np.array([0.3, -0.1, 0.2, 0.05])
    g = joint_graph(a_list, d, plants, n_q, enable, th0)
    rec = g.compile().run(n)
    th = rec["p_theta"]
    # before the joint phase: the given taps, u_i = FIR of a_i with them
    assert np.all(th[:2001] == th0)
    for i in range(2):
        ref = signal.lfilter(th0[i * n_q : (i + 1) * n_q], [1.0], a_list[i])
        np.testing.assert_allclose(rec[f"pu{i}"][:2001], ref[:2001], rtol=0, atol=1e-13)
    # warm start: the first step is the closed-form RLS step from th0 with F = p0 I
    k = 2000
    xs = [signal.lfilter(b, [1.0], a) for a, b in zip(a_list, plants, strict=True)]
    phi = np.concatenate([[x[k - j] for j in range(n_q)] for x in xs])
    p0 = 1e3
    step = th0 - p0 * phi * rec["p_e"][k] / (1.0 + p0 * phi @ phi)
    np.testing.assert_allclose(th[k + 1], step, rtol=1e-9, atol=1e-12)
    # frozen after enable drops: theta of k-1 is shown, the last update is at 3999
    assert np.all(th[4000:] == th[4000])
    assert np.any(th[4000] != th[3000])


def test_follower_takes_the_given_taps_only_while_not_adapting():
    n = 300
    rng = np.random.default_rng(5)
    g = graphs.Graph(fs=FS)
    for name in ("a", "x", "e"):
        g.add(name, blocks.ArraySource(rng.standard_normal(n)))
    g.add("en", blocks.ArraySource(np.r_[np.ones(100), np.zeros(n - 100)]))
    g.add("tj", blocks.Constant([0.4, -0.2]))
    g.add("W", blocks.FxRLSFollower(2))
    for p in ("a", "x", "e"):
        g.connect(p, f"W.{p}")
    g.connect("en", "W.enable")
    g.add("quiet", blocks.Constant(0.0))
    g.connect("quiet", "W.excited")
    g.connect("tj", "W.theta_joint")
    g.add("th", blocks.Probe())
    g.connect("W.theta", "th")
    th = g.compile().run(n)["th"]
    assert np.all(th[1:101, 0] != th[0, 0])  # adapting (FxRLS), not following
    assert not np.allclose(th[100], [0.4, -0.2])
    assert np.all(th[101:] == [0.4, -0.2])


def test_scheduler_joint_phase_timing_and_unchanged_outputs():
    def build(joint_dwell):
        g = graphs.Graph(fs=FS)
        g.add(
            "sch",
            blocks.RegionScheduler(
                [0, 1],
                [2.0, 3.0],
                n_q=2,
                warmup=10,
                min_dwell=20,
                max_dwell=100,
                check_every=5,
                joint_dwell=joint_dwell,
            ),
        )
        for i, th in enumerate([[1.0, 0.0], [0.0, 1.0]]):
            g.add(f"t{i}", blocks.Constant(th))
            g.connect(f"t{i}", f"sch.theta{i}")
        ports = ["identify0", "identify1", "adapt0", "adapt1", "level0", "level1", "region"]
        for p in ports + ["joint"]:
            g.add(p, blocks.Probe())
            g.connect(f"sch.{p}", p)
        sim = g.compile()
        return sim, sim.run(200), ports

    sim0, rec0, ports = build(0)
    sim1, rec1, _ = build(50)
    for p in ports:
        assert np.array_equal(rec0[p], rec1[p]), p
    assert sim0.state("sch")["events"].tolist() == [[10, 30], [40, 60]]
    assert np.all(rec0["joint"] == 0.0)
    # last region froze at 60: joint phase on samples 60..109, recorded as a third row
    assert sim1.state("sch")["events"].tolist() == [[10, 30], [40, 60], [60, 110]]
    assert np.flatnonzero(rec1["joint"]).tolist() == list(range(60, 110))
    assert np.all(rec1["region"][60:] == 2)


def test_cross_correlation_identifier_with_a_varying_level_divides_by_sum_x_w():
    """level=None: the excitation x = level(k) w(k) is an input, G_j = sum e w(k-j) / sum x w.
    With a level that steps 1 -> 4 -> 2 the estimate is the closed form, and unbiased (within
    its statistical error); a fixed-level estimate with the level it ended at is biased."""
    rng = np.random.default_rng(6)
    n, T = 60_000, 12
    r = signal.lfilter([0.0, 0.8, -0.3], [1.0, -0.5], np.r_[1.0, np.zeros(T - 1)])
    w = rng.standard_normal(n)
    level = np.repeat([1.0, 4.0, 2.0], n // 3)
    x = level * w
    e = signal.lfilter(r, [1.0], x) + 0.5 * rng.standard_normal(n)
    g = graphs.Graph(fs=FS)
    for name, sig in (("e", e), ("w", w), ("x", x)):
        g.add(name, blocks.ArraySource(sig))
    g.add("on", blocks.Constant(1.0))
    g.add("id", blocks.CrossCorrelationIdentifier(T, None))
    for p in ("e", "w", "x"):
        g.connect(p, f"id.{p}")
    g.connect("on", "id.enable")
    g.add("g", blocks.Probe())
    g.connect("id.g", "g")
    G = g.compile().run(n)["g"][-1]
    m = n - 1
    c = np.array([np.dot(e[j:m], w[: m - j]) for j in range(T)])
    np.testing.assert_allclose(G, c / np.dot(x[:m], w[:m]), rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(G - r)) < 0.03 * np.max(np.abs(r))
    fixed = c / (level[-1] * np.dot(w[:m], w[:m]))
    assert np.max(np.abs(fixed - r)) > 0.1 * np.max(np.abs(r))  # why the input is needed


def test_watched_joint_controller_follows_mute_reset_and_off():
    """command 1 (a PlantWatch probe): outputs u_i zero, no adaptation (the theta outputs show
    the taps it holds); back to 0: the held taps applied again; 2 once adapting: theta = 0 and
    F = p0 I (re-adapts from zero); 3: zero for good, whatever comes after. Before its phase a
    reset is not its own (the taps it applies are the regions'): it keeps applying theta_init."""
    n, n_q = 12_000, 2
    a_list, d, plants = two_region_problem(n, seed=4)
    enable = np.r_[np.zeros(2000), np.ones(n - 2000)]
    cmd = np.zeros(n)
    cmd[500] = 2.0  # before the phase: not its own reset
    cmd[3000:3500] = 1.0  # a probe
    cmd[6000] = 2.0  # a reset
    cmd[9000] = 3.0  # off
    cmd[10_000:10_100] = 1.0  # a later probe changes nothing
    th0 = np.array([0.3, -0.1, 0.2, 0.05])
    g = joint_graph(a_list, d, plants, n_q, enable, th0, watched=True)
    g.add("cmd", blocks.ArraySource(cmd))
    g.connect("cmd", "J.command")
    g.add("bands", blocks.Constant([1.0, 1.0]))  # read only with a fitted prior
    g.connect("bands", "J.bands")
    sim = g.compile()
    rec = sim.run(n)
    th, u0 = rec["p_theta"], rec["pu0"]
    assert np.all(th[:2001] == th0)  # the reset at 500 did not touch theta_init's taps
    # muted: command read at k takes effect at k + 1 (no feedthrough)
    assert np.all(u0[3001:3501] == 0.0) and np.any(u0[2990:3001] != 0.0)
    assert np.all(th[3001:3501] == th[3001]) and np.any(th[3000] != 0.0)
    # the held taps back (one RLS step at 3500 from them), not re-adapted from zero
    np.testing.assert_allclose(th[3501], th[3000], atol=0.02)
    # reset at 6000: theta = 0, F = p0 I, and the same update takes the closed-form first RLS
    # step from zero
    k = 6000
    xs = [signal.lfilter(b, [1.0], a) for a, b in zip(a_list, plants, strict=True)]
    phi = np.concatenate([[x[k - j] for j in range(n_q)] for x in xs])
    step = -1e3 * phi * rec["p_e"][k] / (1.0 + 1e3 * phi @ phi)
    np.testing.assert_allclose(th[k + 1], step, rtol=1e-9, atol=1e-12)
    assert np.all(th[9001:] == 0.0) and np.all(u0[9001:] == 0.0)
    assert sim.state("J")["watch"][0] == 3


def test_watching_follower_copies_the_joint_taps_and_stops_judging_in_the_joint_phase():
    """With the band watch the follower supervises until joint > 0.5; then it copies
    theta_joint and its supervisor's window counters stand still."""
    n, W = 30_000, 2_000
    rng = np.random.default_rng(9)
    g = graphs.Graph(fs=FS)
    for name in ("a", "x", "e"):
        g.add(name, blocks.ArraySource(rng.standard_normal(n)))
    g.add("en", blocks.ArraySource(np.r_[np.zeros(W), np.ones(5 * W), np.zeros(n - 6 * W)]))
    g.add("jt", blocks.ArraySource((np.arange(n) >= 10 * W + 7).astype(float)))
    g.add("tj", blocks.Constant([0.4, -0.2]))
    g.add("bands", blocks.Constant([1.0, 1.0]))
    g.add("zero", blocks.Constant(0.0))
    W_ = blocks.FxRLSFollower(2, supervisor_window=W, supervisor_bands=2, supervisor_slot=0)
    g.add("W", W_)
    assert W_.input("joint") is not None
    for p in ("a", "x", "e"):
        g.connect(p, f"W.{p}")
    g.connect("en", "W.enable")
    g.connect("zero", "W.excited")
    g.connect("zero", "W.command")
    g.add("done", blocks.Constant(2.0))  # the scheduler's region: done
    g.connect("done", "W.region")
    g.connect("bands", "W.bands")
    g.connect("tj", "W.theta_joint")
    g.connect("jt", "W.joint")
    g.add("th", blocks.Probe())
    g.connect("W.theta", "th")
    sim = g.compile()
    th = sim.run(10 * W + 8)["th"]
    n_before = int(sim.state("W")["sup_n"][0])
    assert n_before > 0
    th = np.vstack([th, sim.run(n - 10 * W - 8)["th"]])
    st = sim.state("W")
    assert int(st["sup_n"][0]) == n_before  # nothing accumulated in the joint phase
    assert np.all(th[10 * W + 9 :] == [0.4, -0.2])


def test_joint_controller_fits_its_covariance_to_the_data_with_p0_none():
    """p0=None, prior=M: for the first M enabled samples the taps are held (theta_init) and
    C = sum phi phi^T measured; then F = (C + r (trace C / n) I)^-1 and the FxRLS runs; its
    PES reaches the joint least-squares optimum's."""
    n, n_q, M = 40_000, 3, 500
    a_list, d, plants = two_region_problem(n)
    enable = np.r_[np.zeros(1000), np.ones(n - 1000)]
    th0 = np.full(2 * n_q, 0.1)
    g = joint_graph(a_list, d, plants, n_q, enable, th0, p0=None, prior=M)
    sim = g.compile()
    first = sim.run(1000 + M)
    xs = [signal.lfilter(b, [1.0], a) for a, b in zip(a_list, plants, strict=True)]
    ks = np.arange(1000, 1000 + M)
    Phi = np.column_stack([x[ks - j] for x in xs for j in range(n_q)])
    C = Phi.T @ Phi
    C_reg = C + blocks.joint.PRIOR_RIDGE * np.trace(C) / C.shape[0] * np.eye(C.shape[0])
    np.testing.assert_allclose(sim.state("J")["P"], np.linalg.inv(C_reg), rtol=1e-8)
    rest = sim.run(n - 1000 - M)
    th = np.vstack([first["p_theta"], rest["p_theta"]])
    e = np.r_[first["p_e"], rest["p_e"]]
    assert np.all(th[: 1000 + M + 1] == th0)  # held while measuring
    assert np.any(th[1000 + M + 1] != th0)
    cols = []
    for x in xs:
        cols += [np.r_[np.zeros(j), x[: n - j]] for j in range(n_q)]
    X = np.column_stack(cols)
    w_ls = np.linalg.lstsq(X, -d, rcond=None)[0]
    tail = slice(n - 5000, n)
    e_ls = d + X @ w_ls
    # within 10 %: the prior still weighs in the directions the coupled references hardly
    # excite (it is worth M samples there, against about 39,000 of data in the others)
    assert np.mean(e[tail] ** 2) < 1.10 * np.mean(e_ls[tail] ** 2)
    assert np.mean(e[tail] ** 2) < 0.2 * np.mean(d[tail] ** 2)


@pytest.mark.parametrize("watched", [False, True])
def test_a_tap_never_excited_during_the_prior_gets_no_prior_and_never_moves(watched):
    """Region 1's reference is zero throughout (a region left out: its FIRReference held): the
    fitted F has zero rows and columns for its taps, which keep their start (non-zero here)
    through every later step; region 0's block is the inverse of its own (C_00 + ridge); and
    region 0 still reaches its own least-squares optimum."""
    n, n_q, M = 30_000, 3, 500
    a_list, d, plants = two_region_problem(n)
    a_list = [a_list[0], np.zeros(n)]
    enable = np.r_[np.zeros(1000), np.ones(n - 1000)]
    th0 = np.r_[np.zeros(n_q), [0.3, -0.2, 0.1]]
    g = joint_graph(a_list, d, plants, n_q, enable, th0, p0=None, prior=M, watched=watched)
    if watched:
        g.add("cmd", blocks.Constant(0.0))
        g.connect("cmd", "J.command")
        g.add("bands", blocks.Constant([1.0, 0.0]))
        g.connect("bands", "J.bands")
    sim = g.compile()
    first = sim.run(1000 + M)
    P = sim.state("J")["P"]
    assert np.all(P[n_q:, :] == 0.0) and np.all(P[:, n_q:] == 0.0)
    x0 = signal.lfilter(plants[0], [1.0], a_list[0])
    ks = np.arange(1000, 1000 + M)
    Phi = np.column_stack([x0[ks - j] for j in range(n_q)])
    C = Phi.T @ Phi
    if watched:  # share 1 for band 0: r C_qq / N, and the 1e-12 trace term
        ridge = blocks.joint.PRIOR_RIDGE * np.diag(C) / 2 + 1e-12 * np.trace(C)
    else:  # the mean ridge over all 2 n_q taps, of the trace of the excited ones
        ridge = np.full(n_q, blocks.joint.PRIOR_RIDGE * np.trace(C) / (2 * n_q))
    np.testing.assert_allclose(P[:n_q, :n_q], np.linalg.inv(C + np.diag(ridge)), rtol=1e-8)
    rest = sim.run(n - 1000 - M)
    th = np.vstack([first["p_theta"], rest["p_theta"]])
    assert np.all(th[:, n_q : 2 * n_q] == th0[n_q:])
    assert np.any(th[-1, :n_q] != 0.0)
    X, w_ls = joint_least_squares(a_list[:1], d, plants[:1], n_q)
    e = rest["p_e"]
    tail = slice(e.size - 5000, e.size)
    e_ls = (d + X @ w_ls)[-e.size :]
    assert np.mean(e[tail] ** 2) < 1.10 * np.mean(e_ls[tail] ** 2)


def test_watched_fitted_prior_weighs_each_band_by_its_share_and_bounds_the_diagonal():
    """Watched, p0=None: the ridge of tap q (region b) is r C_qq / (N share_b), share_b the
    band's share of the PES power measured over the prior's samples (input ``bands``): a band
    holding little of the PES keeps its taps near the start; and no diagonal entry of F grows
    past DIAG_GROWTH times its start (no wind-up of a weakly excited direction)."""
    n, n_q, M = 30_000, 3, 500
    a_list, d, plants = two_region_problem(n)
    enable = np.r_[np.zeros(1000), np.ones(n - 1000)]
    rng = np.random.default_rng(12)
    bands = np.column_stack([rng.standard_normal(n), 0.01 * rng.standard_normal(n)])
    g = joint_graph(
        a_list, d, plants, n_q, enable, np.zeros(2 * n_q), p0=None, prior=M, watched=True
    )
    g.add("cmd", blocks.Constant(0.0))
    g.connect("cmd", "J.command")
    g.add("bands", blocks.ArraySource(bands))
    g.connect("bands", "J.bands")
    sim = g.compile()
    sim.run(1000 + M)
    xs = [signal.lfilter(b, [1.0], a) for a, b in zip(a_list, plants, strict=True)]
    ks = np.arange(1000, 1000 + M)
    Phi = np.column_stack([x[ks - j] for x in xs for j in range(n_q)])
    C = Phi.T @ Phi
    e2 = np.sum(bands[ks] ** 2, axis=0)
    share = np.repeat(e2 / e2.sum(), n_q)
    ridge = blocks.joint.PRIOR_RIDGE * np.diag(C) / (2 * share) + 1e-12 * np.trace(C)
    F0 = np.linalg.inv(C + np.diag(ridge))
    np.testing.assert_allclose(sim.state("J")["P"], F0, rtol=1e-8)
    assert ridge[n_q] > 1e3 * ridge[0]  # the quiet band's taps held far more
    sim.run(n - 1000 - M)
    P = sim.state("J")["P"]
    assert np.all(np.diag(P) <= blocks.joint.DIAG_GROWTH * np.diag(F0) * (1 + 1e-9))


# -- the joint FxRLS stepped every D samples, its references computed where a step reads them


def _closed_loop(a_list, d, plants, n_q, every, lam, p0, prior=2_000):
    n, N = d.size, len(a_list)
    kw = {"prior": prior} if p0 is None else {}
    return joint_graph(
        a_list, d, plants, n_q, np.ones(n), np.zeros(N * n_q), p0=p0, lam=lam, every=every, **kw
    )


def _problem(n, seed=11):
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(n)
    a0 = signal.lfilter([1.0], [1.0, -0.7], v)
    a1 = signal.lfilter([1.0, 0.5], [1.0, 0.3], v) + 0.5 * rng.standard_normal(n)
    plants = [np.array([0.0, 1.0, 0.4]), np.array([0.0, 0.6, -0.3])]
    d = signal.lfilter([0.3, -0.8, 0.2, 0.1], [1.0, -0.2], v) + 1e-2 * rng.standard_normal(n)
    return [a0, a1], d, plants


def _reference(a_list, d, plants, n_q, every, lam, p0):
    """The closed loop of the docstring, sample by sample: u_i(k) = theta_i^T a_i(k..), e(k) =
    d(k) + sum_i (R_i u_i)(k); at k = 0 mod D: theta -= F phi e / (lam^D + phi^T F phi),
    F <- (F - F phi phi^T F / (lam^D + phi^T F phi)) / lam^D."""
    n, N = d.size, len(a_list)
    xs = [signal.lfilter(b, [1.0], a) for a, b in zip(a_list, plants, strict=True)]
    theta = np.zeros(N * n_q)
    F = p0 * np.eye(N * n_q)
    lamD = lam**every
    u = np.zeros((N, n))
    thetas = np.zeros((n, N * n_q))
    e = np.zeros(n)

    def past(x, k, j):
        return x[k - j] if k - j >= 0 else 0.0

    for k in range(n):
        for i in range(N):
            u[i, k] = sum(theta[i * n_q + j] * past(a_list[i], k, j) for j in range(n_q))
        e[k] = d[k] + sum(
            sum(plants[i][j] * past(u[i], k, j) for j in range(plants[i].size)) for i in range(N)
        )
        thetas[k] = theta
        if k % every == 0:
            phi = np.array([past(xs[i], k, j) for i in range(N) for j in range(n_q)])
            Fphi = F @ phi
            den = lamD + phi @ Fphi
            theta = theta - Fphi * e[k] / den
            F = (F - np.outer(Fphi, Fphi) / den) / lamD
    return thetas, e


@pytest.mark.parametrize("every", [1, 4, 7])
def test_joint_controller_steps_every_d_samples_as_the_closed_form_loop(every):
    n, n_q, lam, p0 = 3000, 2, 0.9995, 1e2
    a_list, d, plants = _problem(n)
    rec = _closed_loop(a_list, d, plants, n_q, every, lam, p0).compile().run(n)
    thetas, e = _reference(a_list, d, plants, n_q, every, lam, p0)
    np.testing.assert_allclose(rec["p_e"], e, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(rec["p_theta"], thetas, rtol=1e-7, atol=1e-10)
    # the taps change only after a step sample (the theta output shows the taps in use)
    changed = np.flatnonzero(np.any(np.diff(rec["p_theta"], axis=0) != 0.0, axis=1))
    assert changed.size > 0 and np.all(changed % every == 0)


def test_a_decimated_joint_controller_reaches_the_least_squares_optimum():
    n, n_q, every = 40_000, 3, 16
    a_list, d, plants = _problem(n, seed=3)
    rec = _closed_loop(a_list, d, plants, n_q, every, 1.0, 1e3).compile().run(n)
    X, w_ls = joint_least_squares(a_list, d, plants, n_q)
    # 1/16 of the equations: the taps the coupled references hardly excite are less certain
    # than with every sample, but the PES is the optimum's
    np.testing.assert_allclose(rec["p_theta"][-1], w_ls, atol=5e-2)
    tail = slice(n - 5000, n)
    assert np.mean(rec["p_e"][tail] ** 2) < 1.05 * np.mean((d + X @ w_ls)[tail] ** 2)


def test_a_decimated_fitted_prior_is_measured_at_the_step_samples():
    n_q, every, M = 2, 4, 203  # ceil(203 / 4) = 51 step samples
    n = 2000
    a_list, d, plants = _problem(n)
    sim = _closed_loop(a_list, d, plants, n_q, every, 1.0, None, prior=M).compile()
    sim.run(51 * every - every + 1)  # through the 51st step sample, k = 200
    xs = [signal.lfilter(b, [1.0], a) for a, b in zip(a_list, plants, strict=True)]
    ks = np.arange(0, 51 * every, every)
    Phi = np.column_stack(
        [np.where(ks - j >= 0, x[np.maximum(ks - j, 0)], 0.0) for x in xs for j in range(n_q)]
    )
    C = Phi.T @ Phi
    C_reg = C + blocks.joint.PRIOR_RIDGE * np.trace(C) / C.shape[0] * np.eye(C.shape[0])
    np.testing.assert_allclose(sim.state("J")["P"], np.linalg.inv(C_reg), rtol=1e-8)
    assert sim.state("J")["n_prior"][0] == 51
    assert np.all(sim.state("J")["theta"] == 0.0)


def test_every_is_checked():
    with pytest.raises(ValueError, match="every"):
        blocks.JointFxRLSController(2, 2, every=0)
    with pytest.raises(ValueError, match="every"):
        blocks.FIRReference(8, every=1.5)
