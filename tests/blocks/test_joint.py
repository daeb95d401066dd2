"""Joint-phase blocks (blocks/joint.py) and the scheduler's joint phase, against scipy / numpy
least-squares references."""

import numpy as np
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


def test_fir_reference_equals_lfilter():
    rng = np.random.default_rng(2)
    n, T = 3000, 12
    a = rng.standard_normal(n)
    taps = rng.standard_normal(T)
    g = graphs.Graph(fs=FS)
    g.add("a", blocks.ArraySource(a))
    g.add("G", blocks.Constant(taps))
    g.add("x", blocks.FIRReference(T))
    g.add("on", blocks.ArraySource((np.arange(n) >= 1000).astype(float)))
    g.connect("a", "x.a")
    g.connect("G", "x.g")
    g.connect("on", "x.enable")
    g.add("p", blocks.Probe())
    g.connect("x", "p")
    x = g.compile().run(n)["p"]
    assert np.all(x[:1000] == 0.0)  # disabled: no output, but the delay line keeps running
    np.testing.assert_allclose(x[1000:], signal.lfilter(taps, [1.0], a)[1000:], rtol=0, atol=1e-12)


def joint_graph(a_list, d, plants, n_q, enable, theta_init, p0=1e3):
    """e = d + sum_i R_i u_i, u_i from the joint controller; x_i = R_i a_i (exact models)."""
    N = len(a_list)
    g = graphs.Graph(fs=FS)
    g.add("d", blocks.ArraySource(d))
    g.add("en", blocks.ArraySource(enable))
    g.add("J", blocks.JointFxRLSController(N, n_q, lam=1.0, p0=p0, trace_max=1e9))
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


def test_joint_controller_converges_to_the_joint_least_squares_optimum():
    n, n_q = 40_000, 3
    a_list, d, plants = two_region_problem(n)
    g = joint_graph(a_list, d, plants, n_q, np.ones(n), np.zeros(2 * n_q))
    rec = g.compile().run(n)
    # independent reference: min || d + sum_i sum_j w_ij (R_i a_i)(k - j) ||
    cols = []
    for a, b in zip(a_list, plants, strict=True):
        x = signal.lfilter(b, [1.0], a)
        cols += [np.r_[np.zeros(j), x[: n - j]] for j in range(n_q)]
    X = np.column_stack(cols)
    w_ls = np.linalg.lstsq(X, -d, rcond=None)[0]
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
