"""AutoExcitation: the excitation level of each region set from the PES it measures."""

from __future__ import annotations

import math

import numpy as np

from .base import Block, Port, fail, kernel, positive_float, whole
from .values import as_array


@kernel
def _auto_output(k, p, s, gate, region):
    r = int(region)
    if 0 <= r < p.mine.shape[0] and p.mine[r] == 1:
        return (gate * s.level[r],)
    return (gate,)


@kernel
def _auto_update(k, p, s, gate, region, e):
    v = as_array(e, s.tmp)
    if k < p.listen[0]:
        for i in range(p.mine.shape[0]):
            s.base[i] += v[i] * v[i] / p.listen[0]
        return
    r = int(region)
    if r != s.current[0] or (gate > 0.0 and _settling(p, s, r)):
        _measure(p, s, gate, r, v)


@kernel
def _settling(p, s, r):
    """Whether region ``r`` is this actuator's and within its first ``settle`` samples."""
    return 0 <= r < p.mine.shape[0] and p.mine[r] == 1 and s.elapsed[r] < p.settle[0]


@kernel(inline=False)
def _measure(p, s, gate, r, v):
    """A new active region, or one of this actuator's within its first ``settle`` samples:
    measure, and every ``every`` samples scale its level. Compiled on its own and called only
    then, so that the per-sample update stays under the graph compiler's inlining threshold
    (:data:`~freqsep.graphs.compiler.CALL_ABOVE`)."""
    if r != s.current[0]:
        s.current[0] = r
        s.acc[0] = 0.0
        s.count[0] = 0
    if not (gate > 0.0 and _settling(p, s, r)):
        return
    s.elapsed[r] += 1
    s.acc[0] += v[r] * v[r]
    s.count[0] += 1
    if s.count[0] < p.every[0]:
        return
    power = s.acc[0] / s.count[0]
    s.acc[0] = 0.0
    s.count[0] = 0
    base = s.base[r]
    step = p.max_step[0]
    if not power > p.visible[0] * base:
        f = step
    else:
        f = math.sqrt(p.ratio[0] * base / (power - base))
        f = min(max(f, 1.0 / step), step)
    s.level[r] = min(s.level[r] * f, p.limit[0])


class AutoExcitation(Block):
    """Excitation level of an actuator's regions, set from the PES they measure.

    During the first ``listen`` samples (the scheduler's listening phase: nothing adapts or
    is excited) it measures each region's subband PES power ``B_i = mean e_i^2``. While region
    r of this actuator identifies (``gate > 0``), for its first ``settle`` samples, every
    ``every`` samples it measures ``P = mean e_r^2`` over those samples and scales the level::

        P > visible B_r:  level_r <- level_r sqrt(ratio B_r / (P - B_r))   (clipped to
                                                                           [1/max_step, max_step])
        otherwise:        level_r <- level_r max_step                      (not yet visible)

    so that the excitation's in-band PES settles at ``ratio`` times the vibration's (the
    excitation is independent of the vibration, so their powers add), never above ``limit``
    (the actuator's largest command). Output ``level = gate level_r`` for region r of this
    actuator, else ``gate`` (the scheduler's level output: 1.0 while an automatic region is
    excited, a region's explicit level, or 0).

    Ports: inputs ``gate`` (the scheduler's level for this actuator), ``region`` (the active
    region), ``e`` (width N: every region's subband PES, no feedthrough); output ``level``.
    State ``level`` holds the regions' levels, ``base`` the listening phase's powers.
    """

    output_kernel = _auto_output
    update_kernel = _auto_update

    def __init__(
        self,
        regions,
        start,
        *,
        ratio_db: float = 10.0,
        listen: int = 20_000,
        settle: int = 50_000,
        every: int = 2_000,
        limit: float = 1e6,
        visible: float = 1.25,
        max_step: float = 4.0,
        fs=None,
    ) -> None:
        mine = np.asarray(regions, dtype=bool)
        if mine.ndim != 1 or mine.size == 0:
            raise fail(self, "regions", "one flag per region (this actuator drives it)", regions)
        n = mine.size
        level = np.broadcast_to(np.asarray(start, dtype=float), (n,)).copy()
        if np.any(~np.isfinite(level)) or np.any(level <= 0):
            raise fail(self, "start", "starting levels > 0", start)
        listen = whole(self, "listen", listen, 1)
        every = whole(self, "every", every, 1)
        settle = whole(self, "settle", settle, every)
        limit = positive_float(self, "limit", limit)
        ratio_db = float(ratio_db)
        if not math.isfinite(ratio_db):
            raise fail(self, "ratio_db", "a finite ratio in dB", ratio_db)
        visible = positive_float(self, "visible", visible)
        if visible <= 1.0:
            raise fail(self, "visible", "a power ratio > 1", visible)
        max_step = positive_float(self, "max_step", max_step)
        if max_step <= 1.0:
            raise fail(self, "max_step", "a factor > 1", max_step)
        self.n_regions = n
        super().__init__(
            inputs=[Port("gate", 1), Port("region", 1), Port("e", n, feedthrough=False)],
            outputs=[Port("level", 1)],
            params={
                "mine": mine.astype(np.int64),
                "ratio": np.array([10.0 ** (ratio_db / 10.0)]),
                "listen": np.array([listen], dtype=np.int64),
                "settle": np.array([settle], dtype=np.int64),
                "every": np.array([every], dtype=np.int64),
                "limit": np.array([limit]),
                "visible": np.array([visible]),
                "max_step": np.array([max_step]),
            },
            state={
                "level": np.minimum(level, limit),
                "base": np.zeros(n),
                "elapsed": np.zeros(n, dtype=np.int64),
                "current": np.full(1, -1, dtype=np.int64),
                "acc": np.zeros(1),
                "count": np.zeros(1, dtype=np.int64),
                "tmp": np.zeros(1),
            },
            fs=fs,
        )
