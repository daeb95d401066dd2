"""The region supervisor shared by the feed-forward controllers: it reverts W_i when its control
makes the region's PES worse than no control.

Over consecutive windows of ``window`` samples (aligned on sample 0) the controller
accumulates::

    E = sum e(k)^2                          (the PES it sees, with its control)
    D = sum (e(k) - y_hat(k))^2             (its model's estimate of that PES without its control)
    y_hat(k) = theta_Q^T phi_Q(k)           (its own contribution through the model, phi_Q the
                                             filtered reference x delayed as in the update)

and judges the window at its end (``ratio = 10^(margin_db / 10)``):

* a window in which the excitation was on at any sample (input ``excited``), and the window
  after it, are not judged (the excitation's response, and its decaying tail through the
  plant, inflate E);
* a window in which the taps stayed zero measures the PES without this region's control
  directly: ``B = E / window`` becomes the *baseline* (the first window, when the scheduler
  listens before anything starts, gives the first one);
* a window whose E exceeds ``ratio B window`` before its end (a diverging loop) ends there
  and is judged at once;
* otherwise the window is *harmful* if ``E > ratio D`` (the model says the control makes it
  worse: a frozen W_i the vibration has drifted away from) or ``E / window > ratio B`` (the
  measured PES is worse than the last measured PES without control: this catches a wrong model,
  for which the FxRLS fixed point makes ``D = E + sum y_hat^2`` look better than ``E``).

A harmful window reverts the taps to the last good value (the taps at the end of the last window
that was not harmful) on the first strike and to zero on the next ones, and re-opens adaptation
for ``reopen`` samples (whatever the scheduler's ``enable``), with the controller's
adaptation state as it is. After
``max_strikes`` strikes the region stays at zero and does not re-open: it is not used for
control. :data:`CLEAR_AFTER` good windows in a row take one strike back. Every revert is counted
(``sup_events``) and the first :data:`LOG_SIZE` samples at which one happened are logged
(``sup_log``, -1 unused).

**Watching every band, and probes** (``bands = N``, the number of regions, and ``slot = i``,
this region's index; :func:`supervise_bands`, input ``bands`` = ``[e_0, ..., e_{N-1}]``). A
region's control spills out of its band: its taps can amplify the edges of the band, where a
neighbour's band lies, and a low-frequency spill is raised further by the actuator's gain there.
Its own band then looks fine while a neighbour's is made worse, and the neighbour's supervisor,
seeing its band worse, would revert the wrong region. So each supervisor also accumulates every
band's power ``A_b = sum e_b^2`` and keeps ``R_b``, the band powers per sample of its last window
with its taps at zero (``F_b``: the first such window's). A window is *spilling* if all bands
together are worse, ``sum A / m > r_nb sum R``, or a band ``b != i`` that held at least
:data:`WATCH_SHARE` of ``sum F`` is, ``A_b / m > r_nb R_b`` (``r_nb = 10^(spill_margin_db /
10)``: the other regions' narrow peaks, most of the total, vary by 0.3-0.5 dB from window to
window, so the total gets the spill margin, not the own band's); it is *suspect* if it is
harmful as above or spilling. Probes run in even windows only (below), and a window in which
another region probes has that region's band worse, so only odd windows (``floor(k / window)``
odd) are judged for spill. A window in which the region itself was in its schedule
(identifying or adapting: the scheduler's ``region`` input is its own index) is not suspect:
its taps are still converging, which the scheduler's convergence test judges (holding them for
a probe would stop them, and the test would freeze them early). Only a loop diverging within
such a window that its own contribution explains (below) is reverted, and a probe asked for
before is withdrawn. Windows in which other regions identify or adapt are judged as any other:
a frozen region whose taps a drifting vibration made harmful is reverted while the next one
adapts.
A suspect window is not punished at once: after
:data:`SUSPECT_WINDOWS` suspect windows in a row (or one judged early) it is verified by a
*probe*, an experiment. The region holds its taps, and at the start of the next window in its
slot (``floor(k / window) mod 2N = 2i``: probes of different regions never overlap, so each
measures its own region's effect alone, and the window before a probe, the one it is compared
with, has no probe in it) sets them to zero for one window. After :data:`PROBE_SETTLE`
samples (the plant's response to the old taps) it measures the band powers ``O_b`` without its
control. The region is *guilty* if its own band was worse with its control,
``A_i / m > r O_i``, or the window was spilling against ``O`` (``O`` in place of ``R``). Then
its taps go to zero (a strike, counted and logged as a revert, and
adaptation re-opens as above). Otherwise its taps are restored. Either way ``O`` becomes the new
baseline ``B``, ``R`` (a fresh measurement of the PES without its control, which a drifting
vibration makes stale). A probe during which an excitation comes on is abandoned and retried.
While a probe is pending or running the region does not adapt. Only a loop diverging within a
window whose own estimated contribution is far larger than the PES it should cancel,
``sum y_hat^2 > K B m`` (:data:`OWN_EXCESS`), is reverted at once, without a probe. Probes are
counted (``sup_probes``) and their start samples logged (``sup_probe_log``).

**Rechecks** (``recheck = R > 0``, with the band watch). Every judgement above compares with a
PES measured without the control, and a vibration whose level or frequency drifts makes that
measurement stale: a falling level hides a control that has become harmful (its band is
better than before, yet worse than without it now). So after ``R`` good full windows with its
taps in use since its last probe the supervisor asks for a probe anyway; each probe that finds it
innocent doubles that interval, up to :data:`RECHECK_GROWTH` ``R``, and a guilty one sets it
back to ``R``. A probe costs the band its attenuation for a window, hence the growing
interval. A
:class:`~freqsep.blocks.PlantWatch` checks all regions' control together (input ``command``).
"""

from __future__ import annotations

import numpy as np

from .base import Port, fail, finite_float, kernel, whole

LOG_SIZE = 32
"""Revert samples kept in ``sup_log``."""
CLEAR_AFTER = 10
"""Good windows in a row that take one strike back."""

DEFAULT_WINDOW = 20_000
"""Samples per supervision window (0.48 s at 41,760 Hz)."""
DEFAULT_MARGIN_DB = 0.25
"""How much worse than the estimated PES without control (dB) a window may be."""
DEFAULT_REOPEN = 100_000
"""Samples of re-opened adaptation after a revert."""
DEFAULT_MAX_STRIKES = 4
"""Harmful windows in a row after which the region's control stays off."""
DEFAULT_SPILL_MARGIN_DB = 1.0
"""How much worse another band may be with a region's control than without it (dB): wider than
the own band's margin, as the power of a band whose own control works fluctuates by about
0.5 dB from one 20,000-sample window to the next."""
WATCH_SHARE = 0.01
"""Bands holding less than this share of the PES power without the region's control (its first
measurement of it) are not watched for spill on their own (a margin below the 5 % of the
robustness study's criterion); every band counts in the total."""
PROBE_SETTLE = 1_000
"""Samples at the start of a probe that are not measured (the plant's response to the old
taps)."""
SUSPECT_WINDOWS = 2
"""Suspect windows in a row (a window not judged for spill does not break the row) before a
probe is asked for: a narrow peak's band power varies by 0.3-0.5 dB from one window to the
next, so one suspect window is often chance, and each probe costs a window without the
region's control; a diverging loop (judged early) is probed at once."""
RECHECK_GROWTH = 8
"""With rechecks (``supervisor_recheck = R`` windows), the interval doubles after each probe
that finds the control innocent, up to this many times ``R``, and falls back to ``R`` after
a guilty one."""
OWN_EXCESS = 4.0
"""A diverging window is blamed on the region without a probe when its own estimated
contribution's power exceeds this many times the baseline PES (a controller that cancels its
band's vibration contributes about 1 times it)."""


def margin_ratio(owner, name: str, margin_db: float) -> float:
    """``10^(margin_db / 10)`` for a margin checked to be a finite number >= 0 dB (errors name
    the block and ``name``)."""
    margin = finite_float(owner, name, margin_db)
    if margin < 0:
        raise fail(owner, name, "a margin >= 0 dB", margin_db)
    return 10.0 ** (margin / 10.0)


IDLE, PENDING, PROBING, MUTED = 0, 1, 2, 3
"""``sup_probe[0]``: no probe; one asked for (the taps held until the region's slot); one
running; muted by a :class:`~freqsep.blocks.PlantWatch` probe."""


def band_watch_ports(sup_state: dict) -> list[Port]:
    """The inputs a controller with the band watch (:func:`supervisor_parts` with ``bands > 0``)
    adds for :func:`supervise_bands`: ``bands`` (every region's subband PES), ``command`` (a
    :class:`~freqsep.blocks.PlantWatch`'s) and ``region`` (the scheduler's active region), all
    without feedthrough; none without the band watch."""
    if "sup_acc" not in sup_state:
        return []
    return [
        Port("bands", sup_state["sup_acc"].size, feedthrough=False),
        Port("command", 1, feedthrough=False),
        Port("region", 1, feedthrough=False),
    ]


def supervisor_parts(
    owner,
    n_q: int,
    *,
    window: int = DEFAULT_WINDOW,
    margin_db: float = DEFAULT_MARGIN_DB,
    reopen: int = DEFAULT_REOPEN,
    max_strikes: int = DEFAULT_MAX_STRIKES,
    bands: int = 0,
    slot: int = 0,
    spill_margin_db: float = DEFAULT_SPILL_MARGIN_DB,
    recheck: int = 0,
) -> tuple[dict, dict]:
    """The supervisor's ``(params, state)`` entries for a controller of ``n_q`` taps
    (``window = 0``: no supervision); ``bands > 0``: it watches that many bands (its own is
    ``slot``) and verifies by probes (:func:`supervise_bands`), and with ``recheck > 0`` also
    probes after that many good windows in a row (see the module docstring)."""
    window = whole(owner, "supervisor_window", window, 0)
    params = {
        "sup_window": np.array([window], dtype=np.int64),
        "sup_ratio": np.array([margin_ratio(owner, "supervisor_margin_db", margin_db)]),
        "sup_reopen": np.array([whole(owner, "supervisor_reopen", reopen, 0)], dtype=np.int64),
        "sup_max_strikes": np.array(
            [whole(owner, "supervisor_max_strikes", max_strikes, 1)], dtype=np.int64
        ),
    }
    state = {
        "sup_e2": np.zeros(1),
        "sup_d2": np.zeros(1),
        "sup_n": np.zeros(1, dtype=np.int64),
        "sup_dirty": np.zeros(1, dtype=np.int64),
        "sup_moved": np.zeros(1, dtype=np.int64),
        "sup_base": np.zeros(1),
        "sup_streak": np.zeros(1, dtype=np.int64),
        "sup_strikes": np.zeros(1, dtype=np.int64),
        "sup_open": np.zeros(1, dtype=np.int64),
        "sup_events": np.zeros(1, dtype=np.int64),
        "sup_log": np.full(LOG_SIZE, -1, dtype=np.int64),
        "theta_good": np.zeros(n_q),
    }
    bands = whole(owner, "supervisor_bands", bands, 0)
    if bands:
        slot = whole(owner, "supervisor_slot", slot, 0)
        if slot >= bands:
            raise fail(owner, "supervisor_slot", f"a band index < supervisor_bands = {bands}", slot)
        spill = margin_ratio(owner, "supervisor_spill_margin_db", spill_margin_db)
        if window and window <= PROBE_SETTLE:
            raise fail(
                owner, "supervisor_window", f"more than {PROBE_SETTLE} samples to probe", window
            )
        params["sup_slot"] = np.array([slot, bands], dtype=np.int64)
        params["sup_ratio_nb"] = np.array([spill])
        recheck = whole(owner, "supervisor_recheck", recheck, 0)
        params["sup_recheck"] = np.array([recheck, RECHECK_GROWTH * recheck], dtype=np.int64)
        state.update(
            {
                "sup_y2": np.zeros(1),
                "sup_acc": np.zeros(bands),
                "sup_on": np.zeros(bands),
                "sup_ref": np.zeros(bands),
                "sup_first": np.zeros(bands),
                "sup_probe": np.zeros(2, dtype=np.int64),
                "sup_suspect": np.zeros(1, dtype=np.int64),
                "sup_probes": np.zeros(1, dtype=np.int64),
                "sup_probe_log": np.full(LOG_SIZE, -1, dtype=np.int64),
                "theta_hold": np.zeros(n_q),
                "sup_since": np.array([0, recheck], dtype=np.int64),
                "sup_busy": np.zeros(1, dtype=np.int64),
            }
        )
    return params, state


@kernel
def contribution(theta, x, xl, xh, delay):
    """``y_hat = theta^T phi``, ``phi_j = x(k - delay - j)`` (``x`` the current sample, the
    line holding the past ones); also fills nothing, reads only."""
    acc = 0.0
    for j in range(theta.shape[0]):
        lag = delay + j
        acc += theta[j] * (x if lag == 0 else xl[np.uint64(xh[0] + lag - 1)])
    return acc


@kernel
def _accumulate(p, s, e, y_hat, excited):
    """Accumulate one sample; whether the window is to be judged now (at its end, or early for
    a diverging loop)."""
    s.sup_e2[0] += e * e
    dd = e - y_hat
    s.sup_d2[0] += dd * dd
    s.sup_n[0] += 1
    if excited > 0.5:
        s.sup_dirty[0] = 2
    if s.sup_moved[0] == 0:
        theta = s.theta
        for j in range(theta.shape[0]):
            if theta[j] != 0.0:
                s.sup_moved[0] = 1
    if s.sup_n[0] < p.sup_window[0]:
        # a diverging loop is judged as soon as its energy exceeds the whole window's allowance
        early = s.sup_e2[0] > p.sup_ratio[0] * s.sup_base[0] * p.sup_window[0] > 0.0
        if not (early and s.sup_dirty[0] == 0 and s.sup_moved[0] == 1):
            return False
    return True


@kernel
def supervise(k, p, s, e, y_hat, excited):
    """Accumulate one sample; at a window's end, or early for a diverging loop, judge the
    window (:func:`judge_window`)."""
    if p.sup_window[0] == 0:
        return
    if _accumulate(p, s, e, y_hat, excited):
        judge_window(k, p, s)


@kernel
def _restart(s):
    s.sup_e2[0] = 0.0
    s.sup_d2[0] = 0.0
    s.sup_n[0] = 0
    s.sup_moved[0] = 0


@kernel
def _restart_bands(s):
    _restart(s)
    s.sup_y2[0] = 0.0
    s.sup_busy[0] = 0
    acc = s.sup_acc
    for b in range(acc.shape[0]):
        acc[b] = 0.0


@kernel
def _keep(s):
    """A window that was not harmful: its taps are the last good ones."""
    theta, good = s.theta, s.theta_good
    s.sup_streak[0] += 1
    if s.sup_streak[0] >= CLEAR_AFTER and s.sup_strikes[0] > 0:
        s.sup_strikes[0] -= 1
        s.sup_streak[0] = 0
    for j in range(theta.shape[0]):
        good[j] = theta[j]


@kernel
def _strike(k, p, s, to_zero):
    """Revert the taps (to the last good ones on a first strike, else to zero), log it, and
    re-open adaptation (or switch the region off after ``max_strikes``)."""
    theta, good = s.theta, s.theta_good
    s.sup_streak[0] = 0
    s.sup_strikes[0] += 1
    strikes = s.sup_strikes[0]
    back = strikes == 1 and not to_zero
    for j in range(theta.shape[0]):
        theta[j] = good[j] if back else 0.0
        good[j] = theta[j]
    n_ev = s.sup_events[0]
    if n_ev < s.sup_log.shape[0]:
        s.sup_log[n_ev] = k
    s.sup_events[0] = n_ev + 1
    s.sup_open[0] = p.sup_reopen[0] if strikes < p.sup_max_strikes[0] else -1


@kernel(inline=False)
def judge_window(k, p, s):
    """Judge the window just accumulated and start the next; revert the taps if it was harmful.

    Called once per window, so it is compiled on its own rather than inlined into every
    controller of the graph loop."""
    e2, d2, m = s.sup_e2[0], s.sup_d2[0], s.sup_n[0]
    dirty, moved = s.sup_dirty[0], s.sup_moved[0]
    _restart(s)
    if dirty > 0:
        s.sup_dirty[0] = dirty - 1
        return
    if moved == 0:
        s.sup_base[0] = e2 / m
        return
    ratio, base = p.sup_ratio[0], s.sup_base[0]
    if not (e2 > ratio * d2 or (base > 0.0 and e2 > ratio * base * m)):
        _keep(s)
        return
    _strike(k, p, s, False)


@kernel
def band_excess(power, ref, first, skip, ratio, ratio_nb):
    """Whether ``power`` (band powers per sample) is worse than ``ref`` over all bands together,
    ``sum power > ratio sum ref``, or in a band other than ``skip`` that held at least
    :data:`WATCH_SHARE` of ``sum first``, ``power_b > ratio_nb ref_b`` (``first``: the band
    powers whose shares say which bands are watched; ``skip = -1``: none skipped)."""
    total, total_ref, total_first = 0.0, 0.0, 0.0
    for b in range(ref.shape[0]):
        total += power[b]
        total_ref += ref[b]
        total_first += first[b]
    if total > ratio * total_ref > 0.0:
        return True
    for b in range(ref.shape[0]):
        if b != skip and ref[b] > 0.0 and first[b] >= WATCH_SHARE * total_first:
            if power[b] > ratio_nb * ref[b]:
                return True
    return False


@kernel
def _new_reference(s, power):
    """Band powers measured without the region's control: the reference ``R``, and the first
    such measurement, whose shares say which bands are watched."""
    ref, first = s.sup_ref, s.sup_first
    seen = 0.0
    for b in range(ref.shape[0]):
        ref[b] = power[b]
        seen += first[b]
    if seen == 0.0:
        for b in range(ref.shape[0]):
            first[b] = power[b]


@kernel
def in_own_schedule(p, region):
    """Whether this controller's region is in its schedule (identifying or adapting: the
    scheduler's input ``region``, N once the schedule is done, is this controller's slot)."""
    r = int(region + 0.5)
    return r == p.sup_slot[0]


@kernel
def supervise_bands(k, p, s, e, y_hat, excited, bands, command, region):
    """:func:`supervise`, watching every band's PES ``bands`` and verifying a suspect window by
    a probe (see the module docstring); ``command`` from a
    :class:`~freqsep.blocks.PlantWatch` mutes the taps (1) or resets them (2); ``region``: the
    scheduler's active region (:func:`in_own_schedule`)."""
    if p.sup_window[0] == 0:
        return
    if in_own_schedule(p, region):
        s.sup_busy[0] = 1
        if s.sup_probe[0] == PENDING:
            # asked for before the region's own schedule began: withdrawn, as a suspicion
            # raised then would not be (the taps are no longer held)
            s.sup_probe[0] = IDLE
    c = int(command + 0.5)
    if c == 1 or s.sup_probe[0] == MUTED:
        if follow_command(k, p, s, c):
            return
    if s.sup_probe[0] == PROBING:
        _probe_sample(k, p, s, e, excited, bands)
        return
    if s.sup_probe[0] == PENDING and s.sup_dirty[0] == 0 and excited < 0.5:
        w = p.sup_window[0]
        if k % w == 0 and (k // w) % (2 * p.sup_slot[1]) == 2 * p.sup_slot[0]:
            start_probe(k, p, s)
            _probe_sample(k, p, s, e, excited, bands)
            return
    acc = s.sup_acc
    for b in range(acc.shape[0]):
        acc[b] += bands[b] * bands[b]
    s.sup_y2[0] += y_hat * y_hat
    if _accumulate(p, s, e, y_hat, excited):
        judge_bands(k, p, s)


@kernel(inline=False)
def judge_bands(k, p, s):
    """:func:`judge_window` with the band watch: a suspect window asks for a probe; only a
    diverging loop that its own contribution explains is reverted at once."""
    e2, d2, m, y2 = s.sup_e2[0], s.sup_d2[0], s.sup_n[0], s.sup_y2[0]
    dirty, moved = s.sup_dirty[0], s.sup_moved[0]
    acc, on, ref = s.sup_acc, s.sup_on, s.sup_ref
    busy = s.sup_busy[0] == 1
    for b in range(acc.shape[0]):
        on[b] = acc[b] / m
    _restart_bands(s)
    if dirty > 0:
        s.sup_dirty[0] = dirty - 1
        return
    if moved == 0:
        s.sup_base[0] = e2 / m
        _new_reference(s, on)
        return
    if s.sup_probe[0] == PENDING:
        return  # the taps are held until the probe: this window is the one it is compared with
    ratio, base = p.sup_ratio[0], s.sup_base[0]
    harmful = e2 > ratio * d2 or (base > 0.0 and e2 > ratio * base * m)
    # another region may be probing in an even window: its band then looks spilled into
    odd = (k // p.sup_window[0]) % 2 == 1
    spill_ratio = p.sup_ratio_nb[0]
    spill = odd and band_excess(on, ref, s.sup_first, p.sup_slot[0], spill_ratio, spill_ratio)
    if busy and m == p.sup_window[0]:
        # the region identified or adapted in this window: the scheduler judges its convergence
        harmful = False
        spill = False
    if not (harmful or spill):
        if odd or s.sup_suspect[0] == 0:  # an even window does not clear a spill suspicion
            s.sup_suspect[0] = 0
            _keep(s)
        since = s.sup_since
        if p.sup_recheck[0] > 0 and m == p.sup_window[0]:
            since[0] += 1
            if since[0] >= since[1]:  # the baseline may be stale: measure it again
                s.sup_probe[0] = PENDING
        return
    if m < p.sup_window[0]:  # judged early: a loop diverging within the window
        if y2 > OWN_EXCESS * base * m:
            _strike(k, p, s, False)
        elif not busy:  # in its schedule, only a divergence its own contribution explains
            s.sup_probe[0] = PENDING
        return
    s.sup_suspect[0] += 1
    if s.sup_suspect[0] >= SUSPECT_WINDOWS:
        s.sup_suspect[0] = 0
        s.sup_probe[0] = PENDING


@kernel
def _hold_taps(s):
    theta, hold = s.theta, s.theta_hold
    for j in range(theta.shape[0]):
        hold[j] = theta[j]
        theta[j] = 0.0


@kernel
def _restore_taps(s):
    theta, hold = s.theta, s.theta_hold
    for j in range(theta.shape[0]):
        theta[j] = hold[j]


@kernel(inline=False)
def follow_command(k, p, s, c):
    """A PlantWatch probe (``c == 1``: hold the taps, output zero) or its end (restore them;
    ``c == 2``: then zero them as a strike; ``c == 3``: and switch the region off). Whether the
    supervisor is muted this sample."""
    if c == 1:
        if s.sup_probe[0] == MUTED:
            return True
        if s.sup_probe[0] == PROBING:
            abandon_probe(s)
        _hold_taps(s)
        s.sup_probe[0] = MUTED
        return True
    _restore_taps(s)
    s.sup_probe[0] = IDLE
    _restart_bands(s)
    if c == 2:
        _strike(k, p, s, True)
    elif c == 3:
        _strike(k, p, s, True)
        s.sup_open[0] = -1
    return False


@kernel(inline=False)
def start_probe(k, p, s):
    """Hold the taps and set them to zero for one window."""
    _hold_taps(s)
    s.sup_probe[0] = PROBING
    s.sup_probe[1] = 0
    _restart_bands(s)
    n_p = s.sup_probes[0]
    if n_p < s.sup_probe_log.shape[0]:
        s.sup_probe_log[n_p] = k
    s.sup_probes[0] = n_p + 1


@kernel
def _probe_sample(k, p, s, e, excited, bands):
    s.sup_probe[1] += 1
    if excited > 0.5:
        abandon_probe(s)
        return
    if s.sup_probe[1] > PROBE_SETTLE:
        s.sup_e2[0] += e * e
        s.sup_n[0] += 1
        acc = s.sup_acc
        for b in range(acc.shape[0]):
            acc[b] += bands[b] * bands[b]
    if s.sup_probe[1] >= p.sup_window[0]:
        finish_probe(k, p, s)


@kernel(inline=False)
def abandon_probe(s):
    """An excitation came on during the probe: restore the taps and retry at a later slot."""
    _restore_taps(s)
    s.sup_probe[0] = PENDING
    s.sup_dirty[0] = 2
    _restart_bands(s)


@kernel(inline=False)
def finish_probe(k, p, s):
    """Judge the probe: guilty (its control made its band, or a watched band, worse) zeroes the
    taps as a strike; otherwise they are restored. The probe is the new baseline."""
    acc, on, ref = s.sup_acc, s.sup_on, s.sup_ref
    m = s.sup_n[0]
    slot, ratio = p.sup_slot[0], p.sup_ratio[0]
    for b in range(acc.shape[0]):
        acc[b] = acc[b] / m
    _new_reference(s, acc)
    s.sup_base[0] = s.sup_e2[0] / m
    _restart_bands(s)
    s.sup_probe[0] = IDLE
    spill_ratio = p.sup_ratio_nb[0]
    guilty = on[slot] > ratio * ref[slot] or band_excess(
        on, ref, s.sup_first, slot, spill_ratio, spill_ratio
    )
    _restore_taps(s)
    since = s.sup_since
    since[0] = 0
    if guilty:
        _strike(k, p, s, True)
        since[1] = p.sup_recheck[0]
    else:
        theta = s.theta
        for j in range(theta.shape[0]):
            s.theta_good[j] = theta[j]
        since[1] = min(2 * since[1], p.sup_recheck[1])


@kernel
def adapting(s, enable):
    """Whether the controller adapts this sample: the scheduler says so, or a revert re-opened
    it (and the region is not switched off)."""
    if s.sup_open[0] < 0:
        return False
    if s.sup_open[0] > 0:
        s.sup_open[0] -= 1
        return True
    return enable > 0.5


@kernel
def adapting_bands(s, enable):
    """:func:`adapting`, and not while a probe is pending or running (the taps it tests are
    held)."""
    if s.sup_probe[0] != IDLE:
        return False
    return adapting(s, enable)
