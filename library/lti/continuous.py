"""Continuous-time state space, the modal builder :func:`modal` and ZOH discretisation.

Only used to build discrete models: :func:`modal` gives a block-diagonal
``G(s) = gain * sum_i kappa_i / (s^2 + 2 zeta_i w_i s + w_i^2)`` (one 2 x 2 block per mode) and
:meth:`ContinuousStateSpace.c2d` discretises it block by block.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal

from .discrete import DiscreteStateSpace
from .errors import LTIError
from .matrices import (
    _as_matrices,
    _check_blocks,
    _check_fs,
    _freqresp_ss,
    _parallel_abcd,
    _series_abcd,
)

__all__ = ["ContinuousStateSpace", "modal"]


def _zoh_pair(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH: ``Ad = e^{A T}``, ``Bd = int_0^T e^{A t} dt B`` (one matrix exponential)."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * T
    M[:n, n:] = B * T
    E = _expm(M)
    return E[:n, :n], E[:n, n:]


def _expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential; small matrices by scaling-and-squaring of a Taylor series.

    For ``n <= 16`` a degree-18 Taylor polynomial of ``M / 2^s`` with ``||M / 2^s||_1 <= 1/4``
    (truncation below 1e-27) is squared ``s`` times; larger matrices use
    :func:`scipy.linalg.expm`. It agrees with :func:`scipy.linalg.expm` to rounding (tested).
    It was written to avoid a per-call overhead of scipy's that is not seen on the current
    machines (2026-12: scipy 20 us, this 100 us per 3 x 3 call); it is kept because the
    benchmark drive's models are defined by its rounding, and replacing it would change every
    one of them in the last bits.
    """
    n = M.shape[0]
    if n > 16:
        return scipy.linalg.expm(M)
    norm = float(np.max(np.sum(np.abs(M), axis=0))) if n else 0.0
    s = max(0, int(np.ceil(np.log2(norm / 0.25)))) if norm > 0.25 else 0
    X = M / (2.0**s)
    E = np.eye(n)
    term = np.eye(n)
    for k in range(1, 19):
        term = term @ X / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


class ContinuousStateSpace:
    """``dx/dt = A x + B u``, ``y = C x + D u``; ``block_sizes`` declares a block-diagonal A."""

    def __init__(self, A: Any, B: Any, C: Any, D: Any, block_sizes: Sequence[int] | None = None):
        self.A, self.B, self.C, self.D = _as_matrices(A, B, C, D, "ContinuousStateSpace")
        self.block_sizes = _check_blocks(block_sizes, self.A)

    def __repr__(self) -> str:
        return f"ContinuousStateSpace(n={self.A.shape[0]})"

    @classmethod
    def from_tf(cls, num: Any, den: Any) -> ContinuousStateSpace:
        """Low-order ``num(s)/den(s)`` (descending powers of ``s``), :func:`scipy.signal.tf2ss`."""
        A, B, C, D = scipy.signal.tf2ss(np.asarray(num, float), np.asarray(den, float))
        return cls(A, B, C, D)

    @property
    def n_states(self) -> int:
        """State dimension."""
        return self.A.shape[0]

    def freqresp(self, f_hz: Any) -> np.ndarray:
        """``C (sI - A)^-1 B + D`` at ``s = j 2 pi f`` (SISO: shape of ``f``)."""
        f = np.asarray(f_hz, dtype=np.float64)
        s = 1j * 2.0 * np.pi * f.ravel()
        if self.n_states == 0:
            out = np.broadcast_to(self.D.astype(complex), (s.size,) + self.D.shape).copy()
        else:
            out = _freqresp_ss(self.A, self.B, self.C, self.D, s)
        if self.D.shape == (1, 1):
            return out[:, 0, 0].reshape(f.shape)
        return out.reshape(f.shape + self.D.shape)

    def scaled(self, k: float) -> ContinuousStateSpace:
        """``k * G``."""
        return ContinuousStateSpace(self.A, self.B, k * self.C, k * self.D, self.block_sizes)

    def balanced(self) -> ContinuousStateSpace:
        """Diagonal similarity ``T^-1 A T`` that balances row and column norms (same G(s))."""
        if self.n_states == 0:
            return self
        _, (scale, _) = scipy.linalg.matrix_balance(self.A, permute=False, separate=True)
        A = self.A / scale[:, None] * scale[None, :]
        return ContinuousStateSpace(A, self.B / scale[:, None], self.C * scale[None, :], self.D)

    def _abcd(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.A, self.B, self.C, self.D

    def then(self, other: ContinuousStateSpace) -> ContinuousStateSpace:
        """Series connection: ``other(self(u))`` (``self`` sees the input; same formula as
        :func:`~freqsep.library.lti.series`)."""
        if other.B.shape[1] != self.C.shape[0]:
            raise LTIError("then: input count of the second system must equal outputs of the first")
        return ContinuousStateSpace(*_series_abcd(self._abcd(), other._abcd()))

    def plus(self, other: ContinuousStateSpace) -> ContinuousStateSpace:
        """Parallel connection ``self(u) + other(u)`` (block-diagonal structure kept; same
        formula as :func:`~freqsep.library.lti.parallel`)."""
        if other.D.shape != self.D.shape:
            raise LTIError("plus: both systems need the same numbers of inputs and outputs")
        A, B, C, D, sizes = _parallel_abcd(
            [self._abcd(), other._abcd()], [self.block_sizes, other.block_sizes]
        )
        return ContinuousStateSpace(A, B, C, D, sizes)

    def c2d(self, fs: float, method: str = "zoh") -> DiscreteStateSpace:
        """Zero-order-hold discretisation at ``fs`` [Hz], block by block when block-diagonal.

        Structure-preserving on purpose, and the reason this is not one call of
        ``control.c2d`` / :func:`scipy.signal.cont2discrete`: a modal model (:func:`modal`) is
        discretised mode by mode (one small exact ZOH per 2 x 2 block), so the discrete model is
        block diagonal by construction (``block_sizes`` kept: block-by-block simulation and
        frequency response) and every lightly damped mode of the stiff HDD plants (modes from DC
        to 45 kHz, ``zeta`` ~ 0.01) keeps its own accurate ``e^{A T}``. Through a polynomial
        (``control.c2d`` of the transfer function) the 13-mode test plant of the tests overflows;
        the whole matrix through ``control.c2d`` of the state space agrees with this to 2e-12
        (measured), but does not return the block structure.
        """
        if method != "zoh":
            raise LTIError(f"c2d: only method='zoh' is implemented, got {method!r}")
        T = 1.0 / _check_fs(fs)
        n = self.n_states
        Ad = np.zeros((n, n))
        Bd = np.zeros_like(self.B)
        sizes = self.block_sizes or ((n,) if n else ())
        s0 = 0
        for size in sizes:
            s1 = s0 + size
            a, b = _zoh_pair(self.A[s0:s1, s0:s1], self.B[s0:s1], T)
            Ad[s0:s1, s0:s1] = a
            Bd[s0:s1] = b
            s0 = s1
        return DiscreteStateSpace(Ad, Bd, self.C, self.D, 1.0 / T, self.block_sizes)


def modal(modes: Any, gain: float = 1.0) -> ContinuousStateSpace:
    """``G(s) = gain * sum_i kappa_i / (s^2 + 2 zeta_i w_i s + w_i^2)``, ``w_i = 2 pi f_i``.

    ``modes`` is a sequence of ``(f_hz, zeta, kappa)`` triples or of mappings with keys
    ``f_Hz``/``f_hz``, ``zeta``, ``kappa``. ``f = 0`` (``zeta`` ignored) is the rigid-body
    ``kappa / s^2``. Each flexible mode is the balanced 2 x 2 block with states
    ``(w * q, dq/dt)``: ``A = [[0, w], [-w, -2 zeta w]]``, ``B = [0, 1]^T``,
    ``C = [gain * kappa / w, 0]``; the rigid body uses ``(q, dq/dt)``. The result is block
    diagonal (one block per mode); :meth:`ContinuousStateSpace.c2d` keeps it so.
    """
    rows = []
    for m in modes:
        if isinstance(m, dict):
            f = m.get("f_Hz", m.get("f_hz"))
            rows.append((float(f), float(m["zeta"]), float(m["kappa"])))
        else:
            f, z, k = m
            rows.append((float(f), float(z), float(k)))
    if not rows:
        raise LTIError("modal: need at least one mode (f_hz, zeta, kappa)")
    n = 2 * len(rows)
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    C = np.zeros((1, n))
    for i, (f, z, k) in enumerate(rows):
        if f < 0 or z < 0:
            raise LTIError(f"modal: mode {i} has f_hz={f}, zeta={z}; both must be >= 0")
        w = 2.0 * np.pi * f
        j = 2 * i
        B[j + 1, 0] = 1.0
        if w == 0.0:
            A[j, j + 1] = 1.0
            C[0, j] = gain * k
        else:
            A[j, j + 1] = w
            A[j + 1, j] = -w
            A[j + 1, j + 1] = -2.0 * z * w
            C[0, j] = gain * k / w
    return ContinuousStateSpace(A, B, C, np.zeros((1, 1)), block_sizes=(2,) * len(rows))
