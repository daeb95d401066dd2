"""Delay-line helpers shared by kernels: a ring of the last n samples stored twice, so that
``line[h : h + n]`` is always the contiguous window ``[x(k-1), x(k-2), ..., x(k-n)]``.

Kernels read a line as ``line[np.uint64(h + j)]``: with an unsigned index Numba emits no
negative-index wraparound (three to four instructions per read in the graph loop)."""

from __future__ import annotations

import numpy as np

from .base import kernel
from .lanes import lane_dot4


def line_state(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A zero line of ``n`` past samples and its head index."""
    return np.zeros(2 * max(n, 1)), np.zeros(1, dtype=np.int64)


@kernel
def line_push(line, head, x):
    """Push ``x`` as the newest sample; afterwards ``line[head[0]]`` is ``x``."""
    n = line.shape[0] // 2
    h = head[0] - 1
    if h < 0:
        h += n
    line[np.uint64(h)] = x
    line[np.uint64(h + n)] = x
    head[0] = h


@kernel
def row_push(lines, heads, i, x):
    """:func:`line_push` on row ``i`` of a stack of lines (``lines[i]``, ``heads[i]``)."""
    n = lines.shape[1] // 2
    h = heads[i] - 1
    if h < 0:
        h += n
    lines[np.uint64(i), np.uint64(h)] = x
    lines[np.uint64(i), np.uint64(h + n)] = x
    heads[i] = h


@kernel
def line_dot(c, x, line, head):
    """``c' [x(k), x(k-1), ..., x(k-T+1)]`` (``T = len(c)``, ``x`` the current sample, the
    past ones in the line) in four partial sums, taps ``j = 1 + 4 m + r`` in sum ``r`` (sum 0
    starting from ``c_0 x``, the taps past the last group of four added to it in order), then
    ``(sum_0 + sum_1) + (sum_2 + sum_3)``: four independent chains of multiply-adds instead of
    one, in the lanes of one vector (:func:`~freqsep.blocks.lanes.lane_dot4`)."""
    h = head[0] - 1  # line[h + j] = x(k - j), j >= 1
    T = c.shape[0]
    groups = (T - 1) // 4 if T > 4 else 0
    acc0, acc1, acc2, acc3 = lane_dot4((c[0] * x, 0.0, 0.0, 0.0), c, 1, line, h + 1, groups)
    j = 1 + 4 * groups
    while j < T:
        acc0 += c[j] * line[np.uint64(h + j)]
        j += 1
    return (acc0 + acc1) + (acc2 + acc3)
