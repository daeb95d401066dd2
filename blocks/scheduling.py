"""RegionScheduler: the paper's Algorithm 1 (FREQ_SEPA), one region adapting at a time."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, finite_float, kernel, whole
from .values import as_array

SEQUENTIAL, SIMULTANEOUS, TRACKING = 0, 1, 2
MODES = {"sequential": SEQUENTIAL, "simultaneous": SIMULTANEOUS, "tracking": TRACKING}


@kernel
def _sched_output(k, p, s):
    # packed: identify_0..N-1, adapt_0..N-1, level_0..A-1, region, joint, excited
    act, gain = p.actuator, p.excitation
    out = s.out
    n = act.shape[0]
    n_act = out.shape[0] - 2 * n - 3
    r, phase = s.region[0], s.phase[0]
    listening = 1 if k < p.listen[0] else 0
    # the outputs are a function of (region, phase, joint phase, listening): recomputed only
    # when one of them changed since the last sample
    key = s.shown
    if key[0] == r and key[1] == phase and key[2] == s.joint_phase[0] and key[3] == listening:
        return (out,)
    key[0], key[1], key[2], key[3] = r, phase, s.joint_phase[0], listening
    idc, edc = p.identify_during_control[0], p.excite_during_control[0]
    mode = p.mode[0]
    for i in range(out.shape[0]):
        out[i] = 0.0
    if listening == 1:
        return (out,)
    if r < n:
        ident = phase == 0 or idc == 1
        excite = phase == 0 or edc == 1
        for i in range(n):
            if mode == SIMULTANEOUS or i == r:
                if ident:
                    out[i] = 1.0
                if phase == 1:
                    out[n + i] = 1.0
                if excite:
                    c = act[i]
                    if gain[i] > out[2 * n + c]:
                        out[2 * n + c] = gain[i]
            elif mode == TRACKING and i < r and p.joint_dwell[0] == 0:
                out[n + i] = 1.0
    elif mode == TRACKING and p.joint_dwell[0] == 0:
        for i in range(n):
            out[n + i] = 1.0
    out[2 * n + n_act] = r
    if r >= n and s.joint_phase[0] == 1:
        out[2 * n + n_act + 1] = 1.0
    for c in range(n_act):
        if out[2 * n + c] > 0.0:
            out[2 * n + n_act + 2] = 1.0
    return (out,)


@kernel
def _relative_change(theta, snap, tmp):
    v = as_array(theta, tmp)
    num = 0.0
    nrm = 0.0
    for j in range(v.shape[0]):
        num += (v[j] - snap[j]) ** 2
        nrm += v[j] ** 2
        snap[j] = v[j]
    return num, nrm


@kernel(inline=False)
def _set_event(events, i, j, value):
    """``events[i, j] = value``. Not inlined: written inline in ``_sched_update``, the stores to
    the joint-phase row were dropped by the compiled code (Numba 0.68.1)."""
    events[i, j] = value


@kernel
def _region_span(p, r):
    # the regions that adapt together: all of them (simultaneous) or the active one
    n = p.actuator.shape[0]
    if p.mode[0] == SIMULTANEOUS:
        return 0, n
    return r, r + 1


@kernel(inline=False)
def _start_control(k, p, s, thetas):
    """Phase 0 -> 1 at sample k + 1: the event, and the controllers' taps as the snapshot the
    first convergence check compares with. Compiled on its own: it runs once per region."""
    lo, hi = _region_span(p, s.region[0])
    s.phase[0] = 1
    s.elapsed[0] = 0
    for i in range(lo, hi):
        s.events[i, 0] = k + 1
        v = as_array(thetas[i], s.tmp)
        for j in range(v.shape[0]):
            s.snapshot[i, j] = v[j]


@kernel(inline=False)
def _check_phase(k, p, s, thetas, t):
    """At a convergence check (``t % check_every == 0``) or at ``max_dwell``: freeze the
    region(s) if converged or over time, and move on. Compiled on its own: it runs once per
    ``check_every`` samples."""
    n = p.actuator.shape[0]
    r = s.region[0]
    lo, hi = _region_span(p, r)
    tol = p.tol[0]
    done = t >= p.max_dwell[0]
    if t % p.check_every[0] == 0:
        converged = t >= p.min_dwell[0]
        for i in range(lo, hi):
            num, nrm = _relative_change(thetas[i], s.snapshot[i], s.tmp)
            # a theta at zero now and at the previous check: a controller that does not adapt
            # (switched off, or withheld by its identification check) has nothing to wait for
            still_zero = num == 0.0 and nrm == 0.0
            if not ((num <= tol * tol * nrm and nrm > 0.0) or still_zero):
                converged = False
        if converged:
            done = True
    if done:
        for i in range(lo, hi):
            s.events[i, 1] = k + 1
        s.region[0] = r + 1 if p.mode[0] != SIMULTANEOUS else n
        s.phase[0] = 0
        s.elapsed[0] = 0
        if s.region[0] >= n and p.joint_dwell[0] > 0:
            s.joint_phase[0] = 1
            _set_event(s.events, n, 0, k + 1)


@kernel(inline=False)
def _joint_tick(k, p, s):
    """One sample of the joint phase; at its end the event. Called only during that phase."""
    s.joint_elapsed[0] += 1
    if s.joint_elapsed[0] >= p.joint_dwell[0]:
        s.joint_phase[0] = 2
        _set_event(s.events, p.actuator.shape[0], 1, k + 1)


@kernel
def _sched_update(k, p, s, thetas):
    # the per-sample part (counting); the transitions are called functions, so that this stays
    # small enough for the graph to inline
    if k < p.listen[0]:
        return
    if s.region[0] >= p.actuator.shape[0]:
        if s.joint_phase[0] == 1:
            _joint_tick(k, p, s)
        return
    s.elapsed[0] += 1
    t = s.elapsed[0]
    if s.phase[0] == 0:
        if t >= p.warmup_len[0]:
            _start_control(k, p, s, thetas)
        return
    if t >= p.max_dwell[0] or t % p.check_every[0] == 0:
        _check_phase(k, p, s, thetas, t)


class RegionScheduler(Block):
    """Region-by-region schedule of FREQ_SEPA (the paper's Algorithm 1).

    With ``listen > 0`` the schedule starts after ``listen`` samples in which nothing adapts and
    nothing is excited (the supervisors and :class:`~freqsep.blocks.AutoExcitation` measure the PES
    without control then). Region r starts in phase 0, *identify*: its identifier adapts and the
    excitation of its actuator is on (level ``excitation[r]``), its controller holds. After
    ``warmup`` samples it enters phase 1, *control*: its FxRLS controller adapts (the identifier
    keeps adapting only with ``identify_during_control``, the excitation stays on only with
    ``excite_during_control``). Every ``check_every`` samples of phase 1 the relative change
    ``||theta_Q(k) - theta_Q(k - check_every)|| / ||theta_Q(k)||`` of the controller (as seen on its
    ``theta`` output) is compared with ``tol``; the region has converged when it is at most ``tol``
    (theta not zero; a theta that is zero at this check and was at the previous one, a
    controller that does not adapt, counts as converged) and at least ``min_dwell`` samples of
    phase 1 have passed (the first
    check at or after ``min_dwell``: ``min_dwell`` need not be a multiple of ``check_every``), and
    is stopped anyway after ``max_dwell``. Then R_hat_r and W_r freeze (the controller keeps
    running) and region r + 1 begins; after the last region nothing adapts and the excitation is
    off. Decisions at sample k take effect at k + 1. With ``joint_dwell > 0`` a *joint* phase
    follows the last freeze: ``region`` stays N and the ``joint`` output is 1.0 for ``joint_dwell``
    samples (a :class:`~freqsep.blocks.JointFxRLSController` adapts every W_i at once), then 0.0.
    ``mode="simultaneous"`` runs every region's phases at once (each actuator excited at the
    largest level of its regions) and stops when all converged. ``mode="tracking"`` is the
    sequential schedule in which a region, once converged, keeps its controller adapting (its
    model stays frozen, its excitation off), so that W_i follows a vibration that drifts: the
    ``adapt`` output of every region before the active one is 1.0, and after the last region
    all are; with ``joint_dwell > 0`` it tracks through the joint phase instead (the regions
    sequential as in Algorithm 1, then the joint controller adapts, ``joint_dwell`` long).

    Ports: inputs ``theta0`` .. ``theta{N-1}`` (the controllers' theta, no feedthrough); outputs
    ``identify0..N-1``, ``adapt0..N-1`` (1.0 / 0.0), ``level0..A-1`` (excitation level per
    actuator), ``region`` (the active region, N when done), ``joint`` (1.0 during the joint phase)
    and ``excited`` (1.0 while any excitation level is above 0). The state ``events`` (N x 2) holds,
    per region, the sample where phase 1 began and where it froze (-1: never); with ``joint_dwell >
    0`` it has one more row, the joint phase's [first sample, first sample after it].
    """

    output_kernel = _sched_output
    update_kernel = _sched_update
    packed_outputs = True
    packed_inputs = True

    def __init__(
        self,
        region_actuator,
        excitation,
        *,
        n_q: int = 4,
        n_actuators: int | None = None,
        warmup: int = 100_000,
        min_dwell: int = 150_000,
        max_dwell: int = 350_000,
        check_every: int = 20_000,
        tol: float = 0.01,
        identify_during_control: bool = False,
        excite_during_control: bool = False,
        mode: str = "sequential",
        joint_dwell: int = 0,
        listen: int = 0,
        fs=None,
    ) -> None:
        act = np.asarray(region_actuator)
        if act.ndim != 1 or act.size == 0 or not np.issubdtype(act.dtype, np.integer):
            raise fail(self, "region_actuator", "a sequence of actuator indices", region_actuator)
        n = act.size
        n_act = (
            int(act.max()) + 1
            if n_actuators is None
            else whole(self, "n_actuators", n_actuators, 1)
        )
        if act.min() < 0 or act.max() >= n_act:
            raise fail(self, "region_actuator", f"indices in 0..{n_act - 1}", region_actuator)
        gain = np.asarray(excitation, dtype=float)
        if gain.shape != (n,) or np.any(gain < 0) or not np.all(np.isfinite(gain)):
            raise fail(self, "excitation", f"{n} levels >= 0 (one per region)", excitation)
        times = {
            "warmup_len": whole(self, "warmup", warmup, 1),
            "min_dwell": whole(self, "min_dwell", min_dwell, 0),
            "max_dwell": whole(self, "max_dwell", max_dwell, 1),
            "check_every": whole(self, "check_every", check_every, 1),
            "joint_dwell": whole(self, "joint_dwell", joint_dwell, 0),
            "listen": whole(self, "listen", listen, 0),
        }
        self.joint_dwell = times["joint_dwell"]
        tol = finite_float(self, "tol", tol)
        if tol <= 0:
            raise fail(self, "tol", "a number > 0", tol)
        if mode not in MODES:
            raise fail(self, "mode", "'sequential', 'simultaneous' or 'tracking'", mode)
        self.n_q = whole(self, "n_q", n_q, 1)
        self.region_actuator = act.astype(np.int64)
        self.mode = mode
        flags = {
            "identify_during_control": int(bool(identify_during_control)),
            "excite_during_control": int(bool(excite_during_control)),
            "mode": MODES[mode],
        }
        counter = np.zeros(1, dtype=np.int64)
        super().__init__(
            inputs=[Port(f"theta{i}", self.n_q, feedthrough=False) for i in range(n)],
            outputs=[Port(f"identify{i}", 1) for i in range(n)]
            + [Port(f"adapt{i}", 1) for i in range(n)]
            + [Port(f"level{c}", 1) for c in range(n_act)]
            + [Port("region", 1), Port("joint", 1), Port("excited", 1)],
            params={
                "actuator": self.region_actuator,
                "excitation": gain,
                **{key: np.array([v], dtype=np.int64) for key, v in flags.items()},
                **{key: np.array([v], dtype=np.int64) for key, v in times.items()},
                "tol": np.array([tol]),
            },
            state={
                # the active region (N when done), its phase (0 identify, 1 control) and the
                # samples spent in that phase
                "region": counter.copy(),
                "phase": counter.copy(),
                "elapsed": counter.copy(),
                "snapshot": np.zeros((n, self.n_q)),
                "events": np.full((n + (self.joint_dwell > 0), 2), -1, dtype=np.int64),
                "out": np.zeros(2 * n + n_act + 3),
                # (region, phase, joint phase, listening) that "out" shows; -1: not computed yet
                "shown": np.full(4, -1, dtype=np.int64),
                "tmp": np.zeros(1),
                # joint phase: 0 not begun, 1 running, 2 over; and the samples spent in it
                "joint_phase": counter.copy(),
                "joint_elapsed": counter.copy(),
            },
            fs=fs,
        )
