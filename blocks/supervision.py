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
"""

from __future__ import annotations

import numpy as np

from .base import fail, finite_float, kernel, whole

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


def supervisor_parts(
    owner,
    n_q: int,
    *,
    window: int = DEFAULT_WINDOW,
    margin_db: float = DEFAULT_MARGIN_DB,
    reopen: int = DEFAULT_REOPEN,
    max_strikes: int = DEFAULT_MAX_STRIKES,
) -> tuple[dict, dict]:
    """The supervisor's ``(params, state)`` entries for a controller of ``n_q`` taps
    (``window = 0``: no supervision)."""
    window = whole(owner, "supervisor_window", window, 0)
    margin = finite_float(owner, "supervisor_margin_db", margin_db)
    if margin < 0:
        raise fail(owner, "supervisor_margin_db", "a margin >= 0 dB", margin_db)
    params = {
        "sup_window": np.array([window], dtype=np.int64),
        "sup_ratio": np.array([10.0 ** (margin / 10.0)]),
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
def supervise(k, p, s, e, y_hat, excited):
    """Accumulate one sample; at a window's end, or early for a diverging loop, judge the
    window (:func:`judge_window`)."""
    if p.sup_window[0] == 0:
        return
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
            return
    judge_window(k, p, s)


@kernel(inline=False)
def judge_window(k, p, s):
    """Judge the window just accumulated and start the next; revert the taps if it was harmful.

    Called once per window, so it is compiled on its own rather than inlined into every
    controller of the graph loop."""
    theta, good = s.theta, s.theta_good
    e2, d2, m = s.sup_e2[0], s.sup_d2[0], s.sup_n[0]
    dirty, moved = s.sup_dirty[0], s.sup_moved[0]
    s.sup_e2[0] = 0.0
    s.sup_d2[0] = 0.0
    s.sup_n[0] = 0
    s.sup_moved[0] = 0
    if dirty > 0:
        s.sup_dirty[0] = dirty - 1
        return
    if moved == 0:
        s.sup_base[0] = e2 / m
        return
    ratio, base = p.sup_ratio[0], s.sup_base[0]
    if not (e2 > ratio * d2 or (base > 0.0 and e2 > ratio * base * m)):
        s.sup_streak[0] += 1
        if s.sup_streak[0] >= CLEAR_AFTER and s.sup_strikes[0] > 0:
            s.sup_strikes[0] -= 1
            s.sup_streak[0] = 0
        for j in range(theta.shape[0]):
            good[j] = theta[j]
        return
    s.sup_streak[0] = 0
    s.sup_strikes[0] += 1
    strikes = s.sup_strikes[0]
    for j in range(theta.shape[0]):
        theta[j] = good[j] if strikes == 1 else 0.0
        good[j] = theta[j]
    n_ev = s.sup_events[0]
    if n_ev < s.sup_log.shape[0]:
        s.sup_log[n_ev] = k
    s.sup_events[0] = n_ev + 1
    s.sup_open[0] = p.sup_reopen[0] if strikes < p.sup_max_strikes[0] else -1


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
