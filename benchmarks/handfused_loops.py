"""Hand-written fused Numba loops: the speed references of the core benchmarks.

Each function performs exactly the arithmetic of the corresponding freqsep graph, in one loop,
with every signal in a local variable.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def feedback_loop(x: np.ndarray, sos: np.ndarray, gain: float, out: np.ndarray) -> None:
    """``s = x - g y``, ``y = H s`` with H one DF2T biquad with b0 = 0; ``out[k] = y(k)``."""
    z0 = 0.0
    z1 = 0.0
    b1, b2, a1, a2 = sos[1], sos[2], sos[4], sos[5]
    for k in range(x.shape[0]):
        y = z0
        s = x[k] - gain * y
        out[k] = y
        z0 = b1 * s - a1 * y + z1
        z1 = b2 * s - a2 * y


@njit(cache=True)
def bank_rls(
    x: np.ndarray,
    d: np.ndarray,
    H: np.ndarray,
    lam: float,
    p0: float,
    n_params: int,
    theta_out: np.ndarray,
) -> None:
    """A FIR bank (B x L) on ``x``; band m feeds an RLS of ``n_params`` taps of its own output
    history with target ``d``; ``theta_out[m]`` holds the final estimate."""
    B, L = H.shape
    n = n_params
    line = np.zeros(2 * (L - 1))
    h = 0
    reg = np.zeros((B, 2 * n))
    rh = np.zeros(B, dtype=np.int64)
    theta = np.zeros((B, n))
    P = np.zeros((B, n, n))
    for m in range(B):
        for i in range(n):
            P[m, i, i] = p0
    Pphi = np.zeros(n)
    for k in range(x.shape[0]):
        u = x[k]
        for m in range(B):
            acc = H[m, 0] * u
            for j in range(1, L):
                acc += H[m, j] * line[h + j - 1]
            # regressor of band m: its own last n outputs, newest first
            r = rh[m] - 1
            if r < 0:
                r += n
            reg[m, r] = acc
            reg[m, r + n] = acc
            rh[m] = r
            phi = reg[m, r : r + n]
            th = theta[m]
            Pm = P[m]
            acc = 0.0
            for i in range(n):
                acc += th[i] * phi[i]
            e = d[k] - acc
            den = lam
            for i in range(n):
                s = 0.0
                for j in range(n):
                    s += Pm[i, j] * phi[j]
                Pphi[i] = s
                den += phi[i] * s
            if not den > 1e-300:
                continue
            g = e / den
            for i in range(n):
                th[i] += Pphi[i] * g
            inv = 1.0 / den
            il = 1.0 / lam
            for i in range(n):
                for j in range(i, n):
                    v = (Pm[i, j] - Pphi[i] * Pphi[j] * inv) * il
                    Pm[i, j] = v
                    Pm[j, i] = v
        h -= 1
        if h < 0:
            h += L - 1
        line[h] = u
        line[h + L - 1] = u
    for m in range(B):
        theta_out[m] = theta[m]
