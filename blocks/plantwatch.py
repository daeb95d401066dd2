"""PlantWatch: the check of all regions' control together, by probes with every region off."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, flag, kernel, whole
from .supervision import (
    DEFAULT_MARGIN_DB,
    DEFAULT_SPILL_MARGIN_DB,
    DEFAULT_WINDOW,
    PROBE_SETTLE,
    band_excess,
    margin_ratio,
)

MUTE = 1.0
"""``command`` while every watching controller holds its taps and outputs zero (a probe)."""
RESET = 2.0
"""``command`` for the one sample after a probe that found the control harmful: every watching
controller sets its taps to zero (a strike of its supervisor) and re-adapts."""
OFF = 3.0
"""``command`` after ``max_resets`` resets: every watching controller's taps go to zero for good
(its region is switched off)."""


@kernel
def _watch_output(k, p, s):
    return (s.command[0],)


@kernel(inline=False)
def _watch_window(k, p, s):
    """The end of a window: judge it, or the probe it was."""
    acc, on, ref = s.acc, s.on, s.ref
    m = s.n[0]
    probing = s.command[0] == MUTE
    s.command[0] = 0.0
    s.n[0] = 0
    for b in range(acc.shape[0]):
        acc[b] = acc[b] / m if m > 0 else 0.0
    dirty = s.dirty[0]
    if s.cool[0] > 0:
        s.cool[0] -= 1
    if dirty > 0:
        s.dirty[0] = dirty - 1
    elif k < p.listen[0]:
        for b in range(acc.shape[0]):
            ref[b] = acc[b]
    elif probing:
        harmful = band_excess(on, acc, acc, -1, p.ratio[0], p.ratio_nb[0])
        for b in range(acc.shape[0]):
            ref[b] = acc[b]
        s.cool[0] = p.cooldown[0]
        n_p = s.probes[0]
        if n_p < s.log.shape[0]:
            s.log[n_p] = k if not harmful else -k
        s.probes[0] = n_p + 1
        if harmful:
            s.resets[0] += 1
            s.spent[0] += 1
            s.command[0] = OFF if s.spent[0] >= p.max_resets[0] else RESET
    elif s.cool[0] == 0 and band_excess(acc, ref, ref, -1, p.ratio[0], p.ratio_nb[0]):
        for b in range(acc.shape[0]):
            on[b] = acc[b]
        s.command[0] = MUTE
    for b in range(acc.shape[0]):
        acc[b] = 0.0


@kernel
def _watch_update(k, p, s, bands, excited):
    if s.command[0] == RESET or s.command[0] == OFF:
        s.command[0] = 0.0
    if excited > 0.5:
        s.dirty[0] = 2
    w = p.window[0]
    pos = k % w
    if s.command[0] != MUTE or pos >= PROBE_SETTLE:
        acc = s.acc
        for b in range(acc.shape[0]):
            acc[b] += bands[b] * bands[b]
        s.n[0] += 1
    if pos == w - 1:
        _watch_window(k, p, s)


@kernel
def _watch_update_joint(k, p, s, bands, excited, joint):
    if joint > 0.5 and s.joint_seen[0] == 0:
        s.joint_seen[0] = 1
        s.spent[0] = 0  # the joint controller's own resets: a fresh budget
        if s.command[0] == MUTE:
            # a probe of the regions' control, which the joint controller now replaces: dropped
            s.command[0] = 0.0
            s.dirty[0] = max(s.dirty[0], 1)
    _watch_update(k, p, s, bands, excited)


class PlantWatch(Block):
    """Every region's control judged together, against the PES with all of it off.

    The regions' own supervisors (:mod:`freqsep.blocks.supervision`) each test their own
    region's effect with the others on; two regions can then keep each other's control in
    place, each cancelling what the other spills into its band, while both together make the
    PES worse than none. Over windows of ``window`` samples aligned on sample 0 this block
    accumulates every band's PES power ``A_b = sum e_b^2 / m`` and keeps ``U``, the band powers
    without any control (the windows of the listening phase, ``k < listen``, then its probes).
    A window is *worse* than ``U`` if::

        sum_b A_b > r sum_b U_b         or      A_b > r_nb U_b for a band with U_b >= s sum U

    (``r = 10^(margin_db / 10)``, ``r_nb = 10^(spill_margin_db / 10)``, ``s`` =
    :data:`~freqsep.blocks.supervision.WATCH_SHARE`). A worse window is verified by a probe: the
    next window ``command = MUTE`` (every watching controller holds its taps and outputs zero);
    after :data:`~freqsep.blocks.supervision.PROBE_SETTLE` samples it measures ``O``, the PES
    without any control now (a drifting vibration makes ``U`` stale), and ``U <- O``. If the
    window before was worse than ``O`` too, ``command = RESET`` for one sample: every watching
    controller's taps go to zero (a strike of its supervisor) and it re-adapts; the
    ``max_resets``-th time, ``command = OFF``: every watching region is switched off (the control
    together, re-adapted, made the PES worse each time). Windows with an excitation on, and the
    one after, are not judged. After a probe ``cooldown`` windows pass before the next one.
    State ``probes`` counts the probes, ``resets`` the resets; ``log`` holds their samples
    (``-k``: a reset). With ``joint=True`` (the joint tracking) an input ``joint`` (the
    scheduler's) gives the joint phase its own ``max_resets``: the resets before it (the
    regions' control, which the joint controller does not apply once it adapts) are not counted
    against it, and a probe asked for by the window before the phase is dropped (the joint
    controller replaces the control it would judge).

    Ports: inputs ``bands`` (width N: every region's subband PES, no feedthrough), ``excited``
    and, with ``joint=True``, ``joint`` (no feedthrough); output ``command`` (0, MUTE, RESET or
    OFF).
    """

    output_kernel = _watch_output
    update_kernel = _watch_update

    def __init__(
        self,
        n_bands: int,
        *,
        window: int = DEFAULT_WINDOW,
        margin_db: float = DEFAULT_MARGIN_DB,
        spill_margin_db: float = DEFAULT_SPILL_MARGIN_DB,
        listen: int = 0,
        cooldown: int = 5,
        max_resets: int = 3,
        joint: bool = False,
        fs=None,
    ) -> None:
        n = whole(self, "n_bands", n_bands, 1)
        joint = flag(self, "joint", joint)
        if joint:
            self.update_kernel = _watch_update_joint
        window = whole(self, "window", window, PROBE_SETTLE + 1)
        super().__init__(
            inputs=[Port("bands", n, feedthrough=False), Port("excited", 1, feedthrough=False)]
            + ([Port("joint", 1, feedthrough=False)] if joint else []),
            outputs=[Port("command", 1)],
            params={
                "window": np.array([window], dtype=np.int64),
                "ratio": np.array([margin_ratio(self, "margin_db", margin_db)]),
                "ratio_nb": np.array([margin_ratio(self, "spill_margin_db", spill_margin_db)]),
                "listen": np.array([whole(self, "listen", listen, 0)], dtype=np.int64),
                "cooldown": np.array([whole(self, "cooldown", cooldown, 0)], dtype=np.int64),
                "max_resets": np.array([whole(self, "max_resets", max_resets, 1)], dtype=np.int64),
            },
            state={
                "command": np.zeros(1),
                "acc": np.zeros(n),
                "on": np.zeros(n),
                "ref": np.zeros(n),
                "n": np.zeros(1, dtype=np.int64),
                "dirty": np.zeros(1, dtype=np.int64),
                "cool": np.zeros(1, dtype=np.int64),
                "probes": np.zeros(1, dtype=np.int64),
                "resets": np.zeros(1, dtype=np.int64),
                "spent": np.zeros(1, dtype=np.int64),
                "joint_seen": np.zeros(1, dtype=np.int64),
                "log": np.full(32, 0, dtype=np.int64),
            },
            fs=fs,
        )
