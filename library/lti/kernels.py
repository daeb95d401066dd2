"""Numba simulation kernels (compiled once, cached on disk).

* :func:`_ss_run` -- the state-space recursion ``y = C x + D u``, ``x <- A x + B u`` for a
  block-diagonal ``A`` (a dense ``A`` is one block); optionally records the states.
* :func:`_parallel_sos_run` -- a parallel (modal) bank of second-order sections plus a direct
  term, the recursion of ``freqsep.blocks.IIR(form="parallel")``.

Both update their state arrays in place so that a long signal can be run chunk by chunk.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _ss_run(A, B, C, D, starts, u, x0, keep_states):  # pragma: no cover - compiled
    """``y[k] = C x[k] + D u[k]``, ``x[k+1] = A x[k] + B u[k]`` from ``x[0] = x0``.

    ``A`` is block diagonal with blocks ``starts[b]:starts[b+1]`` (``starts = [0, n]`` for a
    dense ``A``); only the blocks are read. Sums run in index order (``C x`` then ``D u``, ``A x``
    then ``B u``), the order of the dense recursion. Returns ``(y, x_final, X)`` with ``X`` the
    states ``x[0..n_steps-1]`` when ``keep_states`` (else an empty ``(0, n)`` array); pass ``C``
    and ``D`` with no rows to compute the states only.
    """
    n_steps = u.shape[0]
    n = A.shape[0]
    p = C.shape[0]
    m = B.shape[1]
    nb = starts.shape[0] - 1
    y = np.zeros((n_steps, p))
    X = np.zeros((n_steps if keep_states else 0, n))
    x = x0.copy()
    xn = np.zeros(n)
    for k in range(n_steps):
        if keep_states:
            for i in range(n):
                X[k, i] = x[i]
        for i in range(p):
            acc = 0.0
            for j in range(n):
                acc += C[i, j] * x[j]
            for j in range(m):
                acc += D[i, j] * u[k, j]
            y[k, i] = acc
        for b in range(nb):
            # views of the block: loops from 0 let LLVM drop negative-index handling (measured
            # 30 % faster than indexing A[i, j] over range(starts[b], starts[b + 1]))
            s0 = starts[b]
            s1 = starts[b + 1]
            w = s1 - s0
            Ab = A[s0:s1, s0:s1]
            Bb = B[s0:s1]
            xb = x[s0:s1]
            xnb = xn[s0:s1]
            for i in range(w):
                acc = 0.0
                for j in range(w):
                    acc += Ab[i, j] * xb[j]
                for j in range(m):
                    acc += Bb[i, j] * u[k, j]
                xnb[i] = acc
        for i in range(n):
            x[i] = xn[i]
    return y, x, X


@njit(cache=True)
def _parallel_sos_run(sos, direct, u, z):  # pragma: no cover - compiled
    """``y = direct u + sum_i S_i(z) u`` with transposed direct-form-II sections; ``z`` in place.

    ``sos`` rows are ``[b0, b1, b2, 1, a1, a2]``; ``z`` has shape ``(n_sections, 2)``.
    """
    n_steps = u.shape[0]
    ns = sos.shape[0]
    y = np.empty(n_steps)
    for k in range(n_steps):
        uk = u[k]
        acc = direct * uk
        for i in range(ns):
            yi = sos[i, 0] * uk + z[i, 0]
            z[i, 0] = sos[i, 1] * uk - sos[i, 4] * yi + z[i, 1]
            z[i, 1] = sos[i, 2] * uk - sos[i, 5] * yi
            acc += yi
        y[k] = acc
    return y
