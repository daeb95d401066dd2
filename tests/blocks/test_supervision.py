"""The region supervisor (blocks/supervision.py) in the FxRLS and FxNLMS controllers: it reverts
W_i when its control makes the PES worse than no control, judged per window."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs

W = 2_000  # supervision window of these tests
PLANT = [0.0, 0.5, 0.2]
TARGET = np.array([0.6, -0.3, 0.2])


def _signals(n, seed=0, flip_at=None):
    rng = np.random.default_rng(seed)
    a = signal.lfilter([1.0], [1.0, -0.7], rng.standard_normal(n))
    d = -signal.lfilter(PLANT, [1.0], signal.lfilter(TARGET, [1.0], a))
    if flip_at is not None:  # the "vibration" changes: the disturbance path flips sign
        d[flip_at:] *= -1.0
    return a, d + 1e-3 * rng.standard_normal(n)


def _loop(ctrl, a, d, enable, excited=None, model_sign=1.0):
    """e = d + R W a; x = model_sign R a (the controller's model of R)."""
    n = a.size
    g = graphs.Graph(fs=1.0)
    g.add("a", blocks.ArraySource(a))
    g.add("d", blocks.ArraySource(d))
    g.add("en", blocks.ArraySource(enable))
    g.add("ex", blocks.ArraySource(np.zeros(n) if excited is None else excited))
    g.add("W", ctrl)
    g.add("R", blocks.FIR(PLANT))
    g.add("Rx", blocks.FIR(model_sign * np.asarray(PLANT)))
    g.add("e", blocks.Sum("++"))
    g.connect("a", "W.a")
    g.chain("a", "Rx", "W.x")
    g.chain("W.u", "R", "e.in1")
    g.connect("d", "e.in0")
    g.connect("e", "W.e")
    g.connect("en", "W.enable")
    g.connect("ex", "W.excited")
    g.add("pe", blocks.Probe())
    g.connect("e", "pe")
    g.add("th", blocks.Probe())
    g.connect("W.theta", "th")
    sim = g.compile()
    out = sim.run(n)
    return out["pe"], out["th"], sim.state("W")


def _rls(**kw):
    return blocks.FxRLSController(3, lam=0.999, p0=10.0, supervisor_window=W, **kw)


def _power(x):
    return float(np.mean(np.square(x)))


def _nlms(**kw):
    return blocks.FxNLMSController(3, mu=0.05, supervisor_window=W, **kw)


@pytest.mark.parametrize("make", [_rls, _nlms])
def test_a_wrong_model_is_caught_by_the_measured_baseline_and_switched_off(make):
    """x = -R a: the filtered-x update climbs the error. The first window (taps zero) measures
    the PES without control; every later harmful window reverts, and after max_strikes the
    region stays off: the PES ends no worse than without control. Without the supervisor the
    same loop ends far worse (the test can fail)."""
    n = 40 * W
    a, d = _signals(n)
    enable = np.r_[np.zeros(W), np.ones(n - W)]
    e, th, st = _loop(make(), a, d, enable, model_sign=-1.0)
    assert st["sup_events"][0] == 4  # DEFAULT_MAX_STRIKES
    assert st["sup_open"][0] == -1  # switched off
    assert np.all(st["theta"] == 0.0)
    assert _power(e[-10 * W :]) <= _power(d[-10 * W :]) * (1 + 1e-12)
    log = st["sup_log"][st["sup_log"] >= 0]
    # the divergence is judged as soon as its energy passes the window's allowance
    assert W <= log[0] < 2 * W - 1 and np.all(np.diff(log) > 0)
    _, _, st1 = _loop(make(supervisor_max_strikes=1), a, d, enable, model_sign=-1.0)
    assert st1["sup_events"][0] == 1 and st1["sup_open"][0] == -1
    try:  # unsupervised, the same loop diverges (or at least ends far worse)
        e0, _, st0 = _loop(_off(make), a, d, enable, model_sign=-1.0)
    except graphs.NonFiniteError:
        return
    assert st0["sup_events"][0] == 0
    assert _power(e0[-10 * W :]) > 2.0 * _power(d[-10 * W :])


def _off(make):
    if make is _rls:
        return blocks.FxRLSController(3, lam=0.999, p0=10.0, supervisor_window=0)
    return blocks.FxNLMSController(3, mu=0.05, supervisor_window=0)


@pytest.mark.parametrize("listen", [True, False])
def test_a_frozen_controller_that_the_vibration_left_is_reverted(listen):
    """Right model, converged W, frozen (enable 0); then the disturbance flips sign, so the
    frozen W doubles it (4x the power). With a first window without control (``listen``) the
    measured baseline catches it as soon as the energy passes the window's allowance; without
    one only the model's estimate e - theta^T phi can, at the end of the first window after the
    flip. Either way: revert to the last good taps (harmful now too), then to zero, re-open: the
    FxRLS re-adapts and cancels the new disturbance."""
    n, flip = 60 * W, 20 * W
    a, d = _signals(n, seed=1, flip_at=flip)
    enable = np.r_[np.zeros(W if listen else 0), np.ones(10 * W)]
    enable = np.r_[enable, np.zeros(n - enable.size)]
    e, th, st = _loop(_rls(), a, d, enable)
    np.testing.assert_allclose(th[flip - 1], TARGET, atol=1e-3)  # converged: u cancels d
    log = st["sup_log"][st["sup_log"] >= 0]
    if listen:
        # E reaches 1.06 * B * W after about W * 1.06 / 4 samples
        assert flip + W // 5 < log[0] < flip + W // 3
    else:
        assert st["sup_base"][0] == 0.0
        assert log[0] == flip + W - 1
    assert st["sup_events"][0] >= 1  # last good (harmful now; re-opened, it re-adapts)
    np.testing.assert_allclose(th[-1], -TARGET, atol=1e-3)  # re-adapted to the flipped d
    assert _power(e[-10 * W :]) < 1e-3 * _power(d[-10 * W :])


def test_windows_with_excitation_and_the_window_after_are_not_judged():
    """The same wrong-model loop with ``excited`` on all the time never reverts; with the
    excitation on in samples [3W, 5W), nothing is reverted there."""
    n = 12 * W
    a, d = _signals(n, seed=2)
    enable = np.r_[np.zeros(W), np.ones(n - W)]
    _, _, st = _loop(_rls(), a, d, enable, excited=np.ones(n), model_sign=-1.0)
    assert st["sup_events"][0] == 0
    ex = np.zeros(n)
    ex[3 * W : 5 * W] = 1.0
    _, _, st = _loop(_rls(supervisor_max_strikes=20), a, d, enable, excited=ex, model_sign=-1.0)
    log = st["sup_log"][st["sup_log"] >= 0]
    assert np.any(log < 3 * W)
    assert not np.any((log >= 3 * W) & (log < 5 * W))


def test_no_revert_when_the_control_helps():
    n = 30 * W
    a, d = _signals(n, seed=3)
    enable = np.r_[np.zeros(W), np.ones(n - W)]
    e, th, st = _loop(_rls(), a, d, enable)
    assert st["sup_events"][0] == 0
    assert st["sup_base"][0] == pytest.approx(_power(d[:W]), rel=1e-9)
    np.testing.assert_allclose(st["theta_good"], th[-1], atol=1e-4)  # taps at the last window end


def test_supervisor_parameters_are_checked():
    with pytest.raises(blocks.BlockError, match="supervisor_margin_db"):
        blocks.FxRLSController(3, supervisor_margin_db=-1.0)
    with pytest.raises(blocks.BlockError, match="supervisor_window"):
        blocks.FxRLSController(3, supervisor_window=-5)
    with pytest.raises(blocks.BlockError, match="supervisor_max_strikes"):
        blocks.FxNLMSController(3, supervisor_max_strikes=0)


# -- the band watch and probes ---------------------------------------------------------------


def _watch_loop(ctrl, a, d, d1, enable, spill, harm=None, command=None, xref=None, region=None):
    """Region 0 of two bands: e = d + R W a is its own band; the other band's PES is
    e1 = d1 + spill * (R W a)(k-1) (its control leaking into band 1) + harm (something else
    that makes band 1 worse). ``bands`` = [e, e1]. ``xref``: the filtered reference, if not R a
    (the exact model); ``region``: the scheduler's active region (default 2: done)."""
    n = a.size
    g = graphs.Graph(fs=1.0)
    for name, x in (("a", a), ("d", d), ("d1", d1), ("en", enable), ("ex", np.zeros(n))):
        g.add(name, blocks.ArraySource(x))
    g.add("harm", blocks.ArraySource(np.zeros(n) if harm is None else harm))
    g.add("W", ctrl)
    g.add("R", blocks.FIR(PLANT))
    g.add("S", blocks.FIR([0.0, spill]))
    g.add("e", blocks.Sum("++"))
    g.add("e1", blocks.Sum("+++"))
    g.add("bands", blocks.Mux([1, 1]))
    g.connect("a", "W.a")
    if xref is None:
        g.add("Rx", blocks.FIR(PLANT))
        g.chain("a", "Rx", "W.x")
    else:
        g.add("x", blocks.ArraySource(xref))
        g.connect("x", "W.x")
    g.chain("W.u", "R", "e.in1")
    g.connect("d", "e.in0")
    g.chain("R", "S", "e1.in1")
    g.connect("d1", "e1.in0")
    g.connect("harm", "e1.in2")
    g.connect("e", "W.e")
    g.connect("e", "bands.in0")
    g.connect("e1", "bands.in1")
    if ctrl.input("bands") is not None:
        g.connect("bands", "W.bands")
        g.add("cmd", blocks.ArraySource(np.zeros(n) if command is None else command))
        g.connect("cmd", "W.command")
        g.add("reg", blocks.ArraySource(np.full(n, 2.0) if region is None else region))
        g.connect("reg", "W.region")
    g.connect("en", "W.enable")
    g.connect("ex", "W.excited")
    for name, src in (("pe", "e"), ("pe1", "e1"), ("th", "W.theta")):
        g.add(name, blocks.Probe())
        g.connect(src, name)
    sim = g.compile()
    out = sim.run(n)
    return out["pe"], out["pe1"], out["th"], sim.state("W")


def _watching(slot=0, **kw):
    return _rls(supervisor_bands=2, supervisor_slot=slot, **kw)


def test_a_region_whose_control_spills_into_another_band_is_found_by_a_probe():
    """The controller cancels its own band, but its output leaks into band 1 (1.5x R W a, one
    sample late), making band 1 many dB worse. Its own supervisor without the band watch never
    reverts; with it, the suspect window is verified by a probe in the region's slot (taps zero
    for one window: band 1 recovers), the taps go to zero, and after max_strikes the region is
    off: band 1 ends no worse than without the control."""
    n = 40 * W
    rng = np.random.default_rng(7)
    a, d = _signals(n, seed=4)
    d1 = 0.3 * rng.standard_normal(n)
    enable = np.r_[np.zeros(W), np.ones(n - W)]
    e, e1, th, st = _watch_loop(_rls(), a, d, d1, enable, spill=1.5)
    assert st["sup_events"][0] == 0  # the own band alone looks fine
    assert _power(e1[-10 * W :]) > 2.0 * _power(d1[-10 * W :])
    e, e1, th, st = _watch_loop(_watching(), a, d, d1, enable, spill=1.5)
    probes = st["sup_probe_log"][st["sup_probe_log"] >= 0]
    assert st["sup_probes"][0] >= 1
    assert np.all(probes % W == 0) and np.all((probes // W) % 4 == 0)  # slot 0 of 2
    assert st["sup_events"][0] >= 1
    log = st["sup_log"][st["sup_log"] >= 0]
    assert log[0] == probes[0] + W - 1  # the strike is the probe's verdict
    assert _power(e1[-10 * W :]) <= 1.12 * _power(d1[-10 * W :])  # within 0.5 dB of no control


def test_a_region_whose_band_another_makes_worse_is_not_punished():
    """Band 0's own control works; from 10 W on something else (uncorrelated with a) adds to the
    PES of its band. Its window is then worse than the PES it measured without control. The
    plain supervisor reverts its good taps; with the band watch a probe shows the taps are not
    to blame: they are restored, nothing is reverted, and the probe is the new baseline."""
    n, on = 30 * W, 10 * W
    rng = np.random.default_rng(8)
    a, d = _signals(n, seed=5)
    harm = np.zeros(n)
    harm[on:] = 1.5 * np.sqrt(_power(d)) * rng.standard_normal(n - on)
    enable = np.r_[np.zeros(W), np.ones(n - W)]
    d_harmed = d + harm
    _, _, st = _loop(_rls(), a, d_harmed, enable)
    assert st["sup_events"][0] >= 1  # the plain supervisor blames its own taps
    e, _, th, st = _watch_loop(
        _watching(), a, d_harmed, 0.3 * rng.standard_normal(n), enable, spill=0.0
    )
    assert st["sup_probes"][0] >= 1
    probes = st["sup_probe_log"][st["sup_probe_log"] >= 0]
    assert np.all((probes // W) % 4 == 0)  # slot 0 of 2 (even windows)
    assert st["sup_events"][0] == 0
    np.testing.assert_allclose(th[-1], TARGET, atol=0.1)  # still the cancelling taps
    # the baseline is now the harmed PES without control, measured by the probe
    assert st["sup_base"][0] == pytest.approx(_power(harm[on:] + d[on:]), rel=0.2)


def test_another_regions_probes_do_not_make_a_region_suspect():
    """Region 1 (slot 1 of 2) probes in windows floor(k / W) mod 4 = 2: its taps are zero
    then, and its band's PES is many dB worse. Region 0's control works and does not spill; it
    must not take those windows for its own spill: it never probes and never reverts, and its
    taps stay the cancelling ones."""
    n = 40 * W
    rng = np.random.default_rng(11)
    a, d = _signals(n, seed=6)
    d1 = 0.3 * rng.standard_normal(n)
    k = np.arange(n)
    harm = np.where((k // W) % 4 == 2, 0.9 * rng.standard_normal(n), 0.0)  # +10 dB in band 1
    enable = np.r_[np.zeros(W), np.ones(n - W)]
    _, e1, th, st = _watch_loop(_watching(), a, d, d1, enable, spill=0.0, harm=harm)
    assert _power(e1[2 * W : 3 * W]) > 5.0 * _power(d1[2 * W : 3 * W])  # the probe's band
    assert st["sup_probes"][0] == 0
    assert st["sup_events"][0] == 0
    np.testing.assert_allclose(th[-1], TARGET, atol=0.1)


def test_band_watch_parameters_are_checked():
    with pytest.raises(blocks.BlockError, match="supervisor_slot"):
        _rls(supervisor_bands=2, supervisor_slot=2)
    with pytest.raises(blocks.BlockError, match="supervisor_spill_margin_db"):
        _rls(supervisor_bands=2, supervisor_spill_margin_db=-1.0)
    with pytest.raises(blocks.BlockError, match="supervisor_window"):
        blocks.FxRLSController(3, supervisor_window=500, supervisor_bands=2)
    assert blocks.FxRLSController(3, supervisor_window=0, supervisor_bands=2).input("bands") is None


def test_rechecks_find_a_control_that_a_stale_baseline_hides():
    """The taps converge, then the model goes blind (x = 0 from 8 W: the model's estimate of the
    control's effect is zero, so E = D) and at 12 W the vibration changes: the accelerometer's
    level falls by 6 dB and the PES's vibration is a weak one the taps cannot cancel (-14 dB).
    The frozen control now adds a quarter of the old vibration's power to the PES: worse than
    no control, yet better than the baseline measured before the control (the old vibration),
    so no window is harmful or spilling. With supervisor_recheck = 2 the
    supervisor probes after 2, 4, 8, 16 good windows anyway; the probe after 12 W finds the
    control guilty and zeroes it: the PES ends within 0.5 dB of the new vibration."""
    n, blind, change = 60 * W, 8 * W, 12 * W
    rng = np.random.default_rng(11)
    a, d = _signals(n, seed=6)
    weak = 0.2 * np.sqrt(_power(d)) * rng.standard_normal(n)
    d[change:] = weak[change:]
    a[change:] *= 0.5
    x = signal.lfilter(PLANT, [1.0], a)
    x[blind:] = 0.0
    enable = np.r_[np.zeros(W), np.ones(n - W)]
    d1 = 0.3 * rng.standard_normal(n)
    e, _, _, st = _watch_loop(_watching(), a, d, d1, enable, spill=0.0, xref=x)
    assert st["sup_events"][0] == 0 and st["sup_probes"][0] == 0
    assert _power(e[-10 * W :]) > 4.0 * _power(weak[-10 * W :])  # hidden: 6 dB worse
    e, _, th, st = _watch_loop(_watching(supervisor_recheck=2), a, d, d1, enable, 0.0, xref=x)
    probes = st["sup_probe_log"][st["sup_probe_log"] >= 0]
    assert np.all((probes // W) % 4 == 0)  # its slot
    before = probes[probes < change]
    assert before.size >= 1  # innocent (the first strike comes after the change)
    log = st["sup_log"][st["sup_log"] >= 0]
    assert log.size >= 1 and log[0] > change and log[0] in probes + W - 1  # a probe's verdict
    assert _power(e[-10 * W :]) <= 1.12 * _power(weak[-10 * W :])
    np.testing.assert_array_equal(th[-1], 0.0)


def test_recheck_intervals_double_up_to_their_bound():
    """A control that keeps helping: with supervisor_recheck = 1 every probe finds it innocent,
    so the good windows between a probe's end and the next request double, 1, 2, 4, 8, then
    stay at 8 (RECHECK_GROWTH); a probe starts at its slot's next window (every 4 W here)."""
    n = 120 * W
    rng = np.random.default_rng(12)
    a, d = _signals(n, seed=7)
    enable = np.r_[np.zeros(W), np.ones(n - W)]
    e, _, th, st = _watch_loop(
        _watching(supervisor_recheck=1), a, d, 0.3 * rng.standard_normal(n), enable, 0.0
    )
    assert blocks.supervision.RECHECK_GROWTH == 8
    probes = st["sup_probe_log"][st["sup_probe_log"] >= 0] // W
    assert st["sup_events"][0] == 0 and probes.size >= 6
    gaps = np.diff(probes) - 1  # windows from one probe's end to the next one's start
    wanted = np.minimum(2 ** np.arange(1, gaps.size + 1), 8)  # requests after 2, 4, 8, 8 ...
    assert np.all(gaps >= wanted) and np.all(gaps < wanted + 4)  # + the wait for the slot
    np.testing.assert_allclose(th[-1], TARGET, atol=0.1)


def test_no_suspicion_while_the_region_is_in_its_own_schedule():
    """As above, something else makes band 0 worse from 10 W on. With the schedule done
    (region = 2) the region asks for a probe at once and probes in its slot's next window,
    12 W; the same while another region is in its schedule (region = 1 from 12 W to 24 W: a
    frozen region is judged while the next one adapts). While its own region is in the schedule
    (region = 0 until 24 W: its taps still converge, and holding them for a probe would stop
    the scheduler's convergence test) nothing is probed; from 24 W the suspect windows are
    verified by a probe as before. With its own region in the schedule throughout, never."""
    n, on, busy_from, busy_until = 40 * W, 10 * W, 12 * W, 24 * W
    rng = np.random.default_rng(8)
    a, d = _signals(n, seed=5)
    harm = np.zeros(n)
    harm[on:] = 1.5 * np.sqrt(_power(d)) * rng.standard_normal(n - on)
    enable = np.r_[np.zeros(W), np.ones(n - W)]
    k = np.arange(n)
    d1 = 0.3 * rng.standard_normal(n)

    def probes(region):
        _, _, _, st = _watch_loop(_watching(), a, d + harm, d1, enable, 0.0, region=region)
        assert st["sup_events"][0] == 0
        return st["sup_probe_log"][st["sup_probe_log"] >= 0]

    done = probes(np.full(n, 2.0))
    assert done.size >= 1 and done[0] == busy_from
    other = probes(np.where(k < busy_from, 2.0, np.where(k < busy_until, 1.0, 2.0)))
    np.testing.assert_array_equal(other, done)
    own = probes(np.where(k < busy_until, 0.0, 2.0))
    assert own.size >= 1 and own[0] >= busy_until
    assert probes(np.zeros(n)).size == 0
