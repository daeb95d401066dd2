"""RegionScheduler: every mode and option, with the expected samples derived from the rules of
its docstring (not copied from a run).

The rules, for region r whose phase 0 begins at sample s_r (s_0 = 0):

* phase 0 (identify) covers samples s_r .. s_r + warmup - 1; phase 1 begins at
  p_r = s_r + warmup (``events[r, 0]``);
* the t-th sample of phase 1 (t = 1, 2, ...) is sample p_r + t - 1; a check happens at every t
  that is a multiple of check_every and compares theta there with theta at the previous check
  (the first check with theta at sample p_r - 1, the last of phase 0);
* the region converges at the first check with t >= min_dwell and
  ||theta(k) - theta(k - check_every)|| <= tol ||theta(k)|| (theta not zero; or theta zero
  at both checks: a controller that does not adapt), or stops at
  t = max_dwell; a decision at sample k takes effect at k + 1, so the region freezes at
  ``events[r, 1]`` = p_r + t, and s_{r+1} = events[r, 1].

For constant thetas the first converged check is t_c = check_every * ceil(max(min_dwell, 1) /
check_every), so events[r] = [p_r, p_r + min(t_c, max_dwell)].
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from freqsep import blocks, graphs

FS = 41_760.0


def run_scheduler(thetas, region_actuator, levels, n, **kw):
    """Run a RegionScheduler on the given theta signals (each (n, n_q)); returns (events, rec)."""
    n_reg = len(thetas)
    n_q = thetas[0].shape[1]
    sch = blocks.RegionScheduler(region_actuator, levels, n_q=n_q, **kw)
    g = graphs.Graph(fs=FS)
    g.add("sch", sch)
    for i, th in enumerate(thetas):
        g.add(f"t{i}", blocks.ArraySource(th))
        g.connect(f"t{i}", f"sch.theta{i}")
    for port in sch.outputs:
        g.add(port.name, blocks.Probe())
        g.connect(f"sch.{port.name}", port.name)
    sim = g.compile()
    rec = sim.run(n)
    assert len(rec["region"]) == n and n_reg == len(region_actuator)
    return sim.state("sch")["events"].tolist(), rec


def constant(value, n):
    return np.tile(np.asarray(value, dtype=float), (n, 1))


def moving(n, seed, n_q=2):
    """A theta that changes by O(1) every sample: it never converges."""
    return 1.0 + np.random.default_rng(seed).standard_normal((n, n_q))


def constant_events(warmup, min_dwell, max_dwell, check_every, n_regions):
    """The docstring's rule for constant thetas (sequential mode)."""
    t_c = check_every * math.ceil(max(min_dwell, 1) / check_every)
    out, s = [], 0
    for _ in range(n_regions):
        p = s + warmup
        out.append([p, p + min(t_c, max_dwell)])
        s = out[-1][1]
    return out


def on(n, *spans):
    """1.0 on the half-open spans [a, b), 0.0 elsewhere."""
    x = np.zeros(n)
    for a, b in spans:
        x[a:b] = 1.0
    return x


@pytest.mark.parametrize(
    ("warmup", "min_dwell", "max_dwell", "check_every", "expected"),
    [
        # min_dwell 23 with checks every 10: the first check at t >= 23 is t = 30
        (10, 23, 1000, 10, [[10, 40], [50, 80]]),
        # min_dwell 0: the first check (t = check_every) already counts
        (10, 0, 1000, 7, [[10, 17], [27, 34]]),
        # min_dwell a multiple: t = min_dwell itself
        (5, 20, 1000, 5, [[5, 25], [30, 50]]),
        # max_dwell (25) before the first eligible check (t = 30): stopped at t = 25, not on a check
        (10, 23, 25, 10, [[10, 35], [45, 70]]),
    ],
)
def test_min_dwell_and_check_every(warmup, min_dwell, max_dwell, check_every, expected):
    assert expected == constant_events(warmup, min_dwell, max_dwell, check_every, 2)
    n = 120
    events, rec = run_scheduler(
        [constant([1.0, 0.5], n), constant([0.0, 2.0], n)],
        [0, 1],
        [2.0, 3.0],
        n,
        warmup=warmup,
        min_dwell=min_dwell,
        max_dwell=max_dwell,
        check_every=check_every,
    )
    assert events == expected
    (p0, f0), (p1, f1) = expected
    np.testing.assert_array_equal(
        rec["region"], np.r_[np.zeros(f0), np.ones(f1 - f0), 2 * np.ones(n - f1)]
    )
    np.testing.assert_array_equal(rec["adapt0"], on(n, (p0, f0)))
    np.testing.assert_array_equal(rec["adapt1"], on(n, (p1, f1)))


def test_a_never_converging_region_stops_at_max_dwell_and_the_next_one_starts():
    n, warmup, min_dwell, max_dwell, every = 200, 10, 20, 50, 10
    thetas = [constant([1.0, 0.5], n), moving(n, 1), constant([0.3, -0.2], n)]
    events, rec = run_scheduler(
        thetas,
        [0, 1, 1],
        [1.0, 2.0, 3.0],
        n,
        warmup=warmup,
        min_dwell=min_dwell,
        max_dwell=max_dwell,
        check_every=every,
    )
    # region 0: p = 10, converged at t = 20 -> 30; region 1: p = 40, never converges -> 40 + 50;
    # region 2: p = 100, converged at t = 20 -> 120
    assert events == [[10, 30], [40, 90], [100, 120]]
    np.testing.assert_array_equal(rec["level1"], 2.0 * on(n, (30, 40)) + 3.0 * on(n, (90, 100)))
    assert np.all(rec["region"][120:] == 3)


def test_a_theta_that_stays_zero_counts_as_converged_one_that_falls_to_zero_does_not():
    """||theta|| = 0 at a check: the relative change is undefined. A theta that was zero at the
    previous check too (a controller that does not adapt: switched off, or withheld by its
    identification check) has nothing to wait for and freezes at the first check after
    min_dwell, as a constant one; a theta that fell to zero since (a revert) has changed."""
    n = 100
    kw = {"warmup": 10, "min_dwell": 0, "max_dwell": 40, "check_every": 5}
    events, _ = run_scheduler([constant([0.0, 0.0], n)], [0], [1.0], n, **kw)
    assert events == constant_events(10, 0, 40, 5, 1) == [[10, 15]]
    falls = constant([0.5, 0.0], n)
    falls[12:] = 0.0  # zero from the first check on (t = 5, sample 14), which compares with 9
    events, _ = run_scheduler([falls], [0], [1.0], n, **kw)
    assert events == [[10, 20]]  # the second check (sample 19) sees zero twice


def _tol_theta(n, before, after, at):
    th = constant(before, n)
    th[at:] = after
    return th


@pytest.mark.parametrize(
    ("tol", "frozen_at"),
    [
        # theta [1, 0] -> [1.25, 0] between the snapshot (sample 9) and the first check (t = 10,
        # sample 19): relative change 0.25 / ||[1.25, 0]|| = 0.2
        (0.2 * (1 + 1e-9), 20),  # just above: converged at the first check
        (0.2 * (1 - 1e-9), 30),  # just below: not yet; the next check (no change) converges
        (0.22, 20),  # the change is relative to ||theta(k)|| (0.2), not to the old theta (0.25)
    ],
)
def test_tol_boundary(tol, frozen_at):
    n = 60
    th = _tol_theta(n, [1.0, 0.0], [1.25, 0.0], 15)
    events, _ = run_scheduler(
        [th], [0], [1.0], n, warmup=10, min_dwell=10, max_dwell=1000, check_every=10, tol=tol
    )
    assert events == [[10, frozen_at]]


def test_tol_equality_counts_as_converged():
    # exact in binary: [1, 0] -> [2, 0], ||change|| / ||theta|| = 1 / 2 = tol
    n = 60
    th = _tol_theta(n, [1.0, 0.0], [2.0, 0.0], 15)
    events, _ = run_scheduler(
        [th], [0], [1.0], n, warmup=10, min_dwell=10, max_dwell=1000, check_every=10, tol=0.5
    )
    assert events == [[10, 20]]


@pytest.mark.parametrize("identify_during_control", [False, True])
@pytest.mark.parametrize("excite_during_control", [False, True])
def test_identify_and_excite_during_control(identify_during_control, excite_during_control):
    n = 100
    events, rec = run_scheduler(
        [constant([1.0, 0.5], n), constant([0.0, 2.0], n)],
        [0, 1],
        [2.0, 3.0],
        n,
        warmup=10,
        min_dwell=20,
        max_dwell=1000,
        check_every=10,
        identify_during_control=identify_during_control,
        excite_during_control=excite_during_control,
    )
    # region 0: identify [0, 10), control [10, 30); region 1: identify [30, 40), control [40, 60)
    assert events == [[10, 30], [40, 60]]
    ident0 = (0, 30) if identify_during_control else (0, 10)
    ident1 = (30, 60) if identify_during_control else (30, 40)
    exc0 = (0, 30) if excite_during_control else (0, 10)
    exc1 = (30, 60) if excite_during_control else (30, 40)
    np.testing.assert_array_equal(rec["identify0"], on(n, ident0))
    np.testing.assert_array_equal(rec["identify1"], on(n, ident1))
    np.testing.assert_array_equal(rec["adapt0"], on(n, (10, 30)))
    np.testing.assert_array_equal(rec["adapt1"], on(n, (40, 60)))
    np.testing.assert_array_equal(rec["level0"], 2.0 * on(n, exc0))
    np.testing.assert_array_equal(rec["level1"], 3.0 * on(n, exc1))
    # after the last region nothing identifies, adapts or is excited
    for port in ("identify0", "identify1", "adapt0", "adapt1", "level0", "level1", "joint"):
        assert np.all(rec[port][60:] == 0.0), port


def test_simultaneous_mode_runs_all_regions_at_once_and_waits_for_the_last():
    n, warmup, every = 120, 10, 10
    late = moving(n, 2)
    late[45:] = [0.7, -0.4]  # moves until sample 44
    thetas = [constant([1.0, 0.5], n), constant([0.0, 2.0], n), late]
    events, rec = run_scheduler(
        thetas,
        [0, 1, 0],
        [1.0, 2.0, 3.0],
        n,
        warmup=warmup,
        min_dwell=10,
        max_dwell=1000,
        check_every=every,
        mode="simultaneous",
    )
    # all enter phase 1 at 10; checks at samples 19, 29, ..., 49 (theta(49) vs the moving
    # theta(39): not converged), 59 (theta(59) = theta(49)): all converged -> frozen at 60
    assert events == [[10, 60]] * 3
    for i in range(3):
        np.testing.assert_array_equal(rec[f"identify{i}"], on(n, (0, 10)))
        np.testing.assert_array_equal(rec[f"adapt{i}"], on(n, (10, 60)))
    # each actuator at the largest level of its regions: actuator 0 has regions 0 and 2
    np.testing.assert_array_equal(rec["level0"], 3.0 * on(n, (0, 10)))
    np.testing.assert_array_equal(rec["level1"], 2.0 * on(n, (0, 10)))
    np.testing.assert_array_equal(rec["region"], np.r_[np.zeros(60), 3 * np.ones(n - 60)])


def test_simultaneous_mode_stops_every_region_at_max_dwell_when_one_never_converges():
    n = 120
    events, rec = run_scheduler(
        [constant([1.0, 0.5], n), moving(n, 3)],
        [0, 1],
        [1.0, 2.0],
        n,
        warmup=10,
        min_dwell=0,
        max_dwell=45,
        check_every=10,
        mode="simultaneous",
        excite_during_control=True,
    )
    assert events == [[10, 55], [10, 55]]
    np.testing.assert_array_equal(rec["level0"], on(n, (0, 55)))
    np.testing.assert_array_equal(rec["level1"], 2.0 * on(n, (0, 55)))


def test_tracking_keeps_converged_regions_adapting_and_listen_delays_everything():
    """``mode = "tracking"``: the events of the sequential schedule; ``adapt_i`` is 1.0 for every
    region before the active one and, after the last, for all; identification and excitation as
    in the sequential mode. ``listen = L``: every output zero for samples 0..L-1 and every event
    L samples later; ``excited`` is 1.0 exactly while some level is above 0."""
    kw = dict(warmup=30, min_dwell=40, max_dwell=90, check_every=10)
    n, L = 600, 25
    thetas = [constant([1.0, 2.0], n)] * 3
    ev_seq, rec_seq = run_scheduler(thetas, [0, 0, 1], [1.0, 2.0, 3.0], n, **kw)
    ev, rec = run_scheduler(thetas, [0, 0, 1], [1.0, 2.0, 3.0], n, mode="tracking", **kw)
    assert ev == ev_seq == constant_events(30, 40, 90, 10, 3)
    for i in range(3):
        np.testing.assert_array_equal(rec[f"identify{i}"], rec_seq[f"identify{i}"])
        start, stop = ev[i]
        adapt = rec[f"adapt{i}"]
        assert np.all(adapt[:start] == 0.0) and np.all(adapt[start:] == 1.0)
        assert np.all(rec_seq[f"adapt{i}"][stop:] == 0.0)
    for c in range(2):
        np.testing.assert_array_equal(rec[f"level{c}"], rec_seq[f"level{c}"])
    excited = (rec["level0"] > 0) | (rec["level1"] > 0)
    np.testing.assert_array_equal(rec["excited"], excited.astype(float))
    longer = [constant([1.0, 2.0], n + L)] * 3
    ev_l, rec_l = run_scheduler(longer, [0, 0, 1], [1.0, 2.0, 3.0], n + L, listen=L, **kw)
    assert ev_l == [[a + L, b + L] for a, b in ev_seq]
    for port in ("identify0", "adapt0", "level0", "level1", "excited"):
        assert np.all(rec_l[port][:L] == 0.0)
        np.testing.assert_array_equal(rec_l[port][L:], rec_seq[port])


def test_tracking_with_a_joint_phase_is_the_sequential_schedule_then_the_joint_phase():
    """``mode = "tracking"`` with ``joint_dwell > 0`` (the joint tracking): the per-region
    outputs are those of the sequential schedule (no region keeps adapting on its own), and the
    joint phase follows the last freeze for ``joint_dwell`` samples."""
    kw = dict(warmup=30, min_dwell=40, max_dwell=90, check_every=10, joint_dwell=10_000)
    n = 600
    thetas = [constant([1.0, 2.0], n)] * 3
    ev_seq, rec_seq = run_scheduler(thetas, [0, 0, 1], [1.0, 2.0, 3.0], n, **kw)
    ev, rec = run_scheduler(thetas, [0, 0, 1], [1.0, 2.0, 3.0], n, mode="tracking", **kw)
    assert ev == ev_seq
    last = ev[2][1]
    assert ev[3] == [last, -1]  # the joint phase began at the last freeze and is still on
    for port in rec_seq:
        np.testing.assert_array_equal(rec[port], rec_seq[port], err_msg=port)
    assert np.all(rec["joint"][last:] == 1.0) and np.all(rec["joint"][:last] == 0.0)
    for i in range(3):
        assert np.all(rec[f"adapt{i}"][last:] == 0.0)
