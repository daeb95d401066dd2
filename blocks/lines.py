"""Delay-line helpers shared by kernels: a ring of the last n samples stored twice, so that
``line[h : h + n]`` is always the contiguous window ``[x(k-1), x(k-2), ..., x(k-n)]``.

Kernels read a line as ``line[np.uint64(h + j)]``: with an unsigned index Numba emits no
negative-index wraparound (three to four instructions per read in the graph loop)."""

from __future__ import annotations

import numpy as np

from .base import kernel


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
    past ones in the line) in four partial sums, taps ``j = 1 + 4 m + r`` in sum ``r``: four
    independent chains of multiply-adds instead of one, about a quarter of the latency of a
    long sum, which otherwise bounds the graph loop."""
    h = head[0] - 1  # line[h + j] = x(k - j), j >= 1
    T = c.shape[0]
    acc0 = c[0] * x
    acc1 = 0.0
    acc2 = 0.0
    acc3 = 0.0
    j = 1
    while j + 3 < T:
        acc0 += c[j] * line[np.uint64(h + j)]
        acc1 += c[j + 1] * line[np.uint64(h + j + 1)]
        acc2 += c[j + 2] * line[np.uint64(h + j + 2)]
        acc3 += c[j + 3] * line[np.uint64(h + j + 3)]
        j += 4
    while j < T:
        acc0 += c[j] * line[np.uint64(h + j)]
        j += 1
    return (acc0 + acc1) + (acc2 + acc3)
