"""Small discrete-time LTI models used across freqsep.

Every model is single-rate, discrete-time at a sample rate ``fs`` [Hz] and gives

* ``freqresp(f_hz) -> complex ndarray``: ``H(exp(j 2 pi f / fs))``,
* ``impulse(n)`` and ``simulate(u)`` (zero initial state),
* ``to_block()``: the equivalent freqsep block (``freqsep.blocks`` is imported lazily),
* ``to_ss()``: a :class:`DiscreteStateSpace` realisation.

Classes
-------
:class:`DiscreteTF`
    ``H(z) = (b0 + b1 z^-1 + ... + bM z^-M) / (a0 + a1 z^-1 + ... + aN z^-N)``, coefficients in
    ascending powers of ``z^-1`` exactly as :func:`scipy.signal.lfilter`. A leading zero numerator
    coefficient (``b0 = 0``, one sample of delay) is kept: the response is evaluated by direct
    polynomial evaluation (the same expression as :func:`scipy.signal.freqz`) and never goes through
    ``tf2zpk``/``zpk2sos``, which drop ``b0 = 0`` and shift the response by one sample.
:class:`DiscreteSOS`
    cascade of second-order sections, ``sos`` of shape ``(n, 6)`` as :func:`scipy.signal.sosfilt`.
:class:`DiscreteStateSpace`
    ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]`` (MIMO allowed; SISO gives 1-D
    arrays).
    ``block_sizes`` optionally records a block-diagonal ``A`` (modal models) so that long
    simulations run block by block.
:class:`ContinuousStateSpace`
    ``dx/dt = A x + B u``, ``y = C x + D u``; only used to build discrete models (``c2d``).

Builders and composition
------------------------
:func:`modal` builds ``G(s) = gain * sum_i kappa_i / (s^2 + 2 zeta_i w_i s + w_i^2)`` as a
block-diagonal continuous state space (one 2 x 2 block per mode, ``w_i = 0`` is a rigid-body
double integrator); :meth:`ContinuousStateSpace.c2d` discretises it block by block with a zero-order
hold, so lightly damped modes are never expanded into one polynomial.
:func:`series`, :func:`parallel`, :func:`feedback` compose models in state space;
:func:`as_model` converts python-control / scipy systems, ``(b, a)`` tuples and SOS arrays.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal
from numba import njit
from numpy.polynomial import polynomial as npp

__all__ = [
    "LTIError",
    "DiscreteLTI",
    "DiscreteTF",
    "DiscreteSOS",
    "DiscreteStateSpace",
    "ContinuousStateSpace",
    "modal",
    "series",
    "parallel",
    "feedback",
    "delay",
    "as_model",
]


class LTIError(ValueError):
    """A model was built or combined with inconsistent arguments."""


def _check_fs(fs: Any, name: str = "fs") -> float:
    try:
        value = float(fs)
    except (TypeError, ValueError):
        raise LTIError(f"{name} must be a positive sample rate in Hz, got {fs!r}") from None
    if not np.isfinite(value) or value <= 0.0:
        raise LTIError(f"{name} must be a positive sample rate in Hz, got {fs!r}")
    return value


def _same_fs(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b))


def _omega(f_hz: Any, fs: float) -> np.ndarray:
    return 2.0 * np.pi * np.asarray(f_hz, dtype=np.float64) / fs


# --------------------------------------------------------------------------------------------
# numba kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _ss_run(A, B, C, D, u, x0):  # pragma: no cover - compiled
    n_steps = u.shape[0]
    n = A.shape[0]
    p = C.shape[0]
    m = B.shape[1]
    y = np.zeros((n_steps, p))
    x = x0.copy()
    xn = np.zeros(n)
    for k in range(n_steps):
        for i in range(p):
            acc = 0.0
            for j in range(n):
                acc += C[i, j] * x[j]
            for j in range(m):
                acc += D[i, j] * u[k, j]
            y[k, i] = acc
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += A[i, j] * x[j]
            for j in range(m):
                acc += B[i, j] * u[k, j]
            xn[i] = acc
        for i in range(n):
            x[i] = xn[i]
    return y, x


@njit(cache=True)
def _ss_run_states(A, B, u, x0):  # pragma: no cover - compiled
    """States x[0..n_steps-1] (row k is the state before input k is applied)."""
    n_steps = u.shape[0]
    n = A.shape[0]
    m = B.shape[1]
    X = np.zeros((n_steps, n))
    x = x0.copy()
    xn = np.zeros(n)
    for k in range(n_steps):
        for i in range(n):
            X[k, i] = x[i]
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += A[i, j] * x[j]
            for j in range(m):
                acc += B[i, j] * u[k, j]
            xn[i] = acc
        for i in range(n):
            x[i] = xn[i]
    return X, x


@njit(cache=True)
def _ss_run_blocks(A, B, C, D, starts, u, x0):  # pragma: no cover - compiled
    """Like _ss_run for a block-diagonal A; starts[b]..starts[b+1] index block b."""
    n_steps = u.shape[0]
    n = A.shape[0]
    p = C.shape[0]
    m = B.shape[1]
    nb = starts.shape[0] - 1
    y = np.zeros((n_steps, p))
    x = x0.copy()
    xn = np.zeros(n)
    for k in range(n_steps):
        for i in range(p):
            acc = 0.0
            for j in range(n):
                acc += C[i, j] * x[j]
            for j in range(m):
                acc += D[i, j] * u[k, j]
            y[k, i] = acc
        for b in range(nb):
            s0 = starts[b]
            s1 = starts[b + 1]
            for i in range(s0, s1):
                acc = 0.0
                for j in range(s0, s1):
                    acc += A[i, j] * x[j]
                for j in range(m):
                    acc += B[i, j] * u[k, j]
                xn[i] = acc
        for i in range(n):
            x[i] = xn[i]
    return y, x


def _freqresp_ss(A, B, C, D, z: np.ndarray, chunk: int = 256) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` for every ``z`` by LU solves in the model's own coordinates.

    A dense LU per frequency keeps the sparsity-respecting rounding of the realisation; an
    orthogonal Hessenberg reduction was measured 1e5 times less accurate on the lifted benchmark
    plant (state scales 1e-5..1e5).
    """
    n = A.shape[0]
    z = np.ascontiguousarray(z, dtype=np.complex128).ravel()
    out = np.empty((z.size, C.shape[0], B.shape[1]), dtype=np.complex128)
    eye = np.eye(n)
    Bc = B.astype(np.complex128)
    for s0 in range(0, z.size, chunk):
        zz = z[s0 : s0 + chunk]
        M = zz[:, None, None] * eye[None, :, :] - A[None, :, :]
        X = np.linalg.solve(M, np.broadcast_to(Bc, (zz.size,) + B.shape))
        out[s0 : s0 + chunk] = C[None, :, :] @ X + D[None, :, :]
    return out


# --------------------------------------------------------------------------------------------
# base class
# --------------------------------------------------------------------------------------------


class DiscreteLTI:
    """Common interface of the discrete-time models: ``fs`` [Hz], freqresp, simulate, to_block."""

    fs: float

    @property
    def dt(self) -> float:
        """Sample period ``1 / fs`` [s]."""
        return 1.0 / self.fs

    def freqresp(self, f_hz: Any) -> np.ndarray:  # pragma: no cover - abstract
        """Frequency response ``H(exp(j 2 pi f / fs))`` at the frequencies ``f_hz`` [Hz]."""
        raise NotImplementedError

    def simulate(self, u: Any) -> np.ndarray:  # pragma: no cover - abstract
        """Output for the input sequence ``u`` from zero initial state."""
        raise NotImplementedError

    def to_ss(self) -> DiscreteStateSpace:  # pragma: no cover - abstract
        """A state-space realisation of the same transfer function."""
        raise NotImplementedError

    def to_block(self):  # pragma: no cover - abstract
        """The equivalent freqsep block."""
        raise NotImplementedError

    def impulse(self, n: int) -> np.ndarray:
        """First ``n`` samples of the impulse response ``h[k]`` (``u = [1, 0, 0, ...]``)."""
        n = int(n)
        if n < 1:
            raise LTIError(f"impulse: n must be a positive number of samples, got {n}")
        u = np.zeros(n)
        u[0] = 1.0
        return self.simulate(u)

    def poles(self) -> np.ndarray:
        """Poles (eigenvalues of the state-space realisation)."""
        return np.linalg.eigvals(self.to_ss().A)

    def is_stable(self, margin: float = 0.0) -> bool:
        """True when every pole satisfies ``|p| < 1 - margin``."""
        p = self.poles()
        return bool(p.size == 0 or np.max(np.abs(p)) < 1.0 - margin)

    # operator sugar: G2 @ G1 is "G1 then G2"; + is parallel; - negates
    def __matmul__(self, other: DiscreteLTI) -> DiscreteStateSpace:
        return series(other, self)

    def __add__(self, other: DiscreteLTI) -> DiscreteStateSpace:
        return parallel(self, other)

    def __neg__(self) -> DiscreteStateSpace:
        return self.to_ss().scaled(-1.0)

    def __sub__(self, other: DiscreteLTI) -> DiscreteStateSpace:
        return parallel(self, -other)


# --------------------------------------------------------------------------------------------
# transfer function
# --------------------------------------------------------------------------------------------


class DiscreteTF(DiscreteLTI):
    """``H(z) = sum_k b_k z^-k / sum_k a_k z^-k`` (ascending powers of ``z^-1``, lfilter order).

    ``num``/``den`` are stored normalised so that ``den[0] == 1``; leading zeros of ``num`` are
    kept (``b0 = 0`` is a one-sample delay).
    """

    def __init__(self, num: Any, den: Any, fs: float):
        b = np.atleast_1d(np.asarray(num, dtype=np.float64)).copy()
        a = np.atleast_1d(np.asarray(den, dtype=np.float64)).copy()
        if b.ndim != 1 or a.ndim != 1 or b.size == 0 or a.size == 0:
            raise LTIError("DiscreteTF: num and den must be non-empty 1-D coefficient sequences")
        if not (np.all(np.isfinite(b)) and np.all(np.isfinite(a))):
            raise LTIError("DiscreteTF: num and den must be finite")
        if a[0] == 0.0:
            raise LTIError(
                "DiscreteTF: den[0] (the z^0 coefficient of the denominator) must be non-zero; "
                "coefficients are in ascending powers of z^-1 as in scipy.signal.lfilter"
            )
        self.fs = _check_fs(fs)
        self.num = b / a[0]
        self.den = a / a[0]

    def __repr__(self) -> str:
        return f"DiscreteTF(order {self.den.size - 1}/{self.num.size - 1}, fs={self.fs:g})"

    def freqresp(self, f_hz: Any) -> np.ndarray:
        """``H`` at ``exp(j 2 pi f/fs)``; the same expression as :func:`scipy.signal.freqz`."""
        zm1 = np.exp(-1j * _omega(f_hz, self.fs))
        return npp.polyval(zm1, self.num) / npp.polyval(zm1, self.den)

    def simulate(self, u: Any) -> np.ndarray:
        """``scipy.signal.lfilter(num, den, u)`` along axis 0."""
        return scipy.signal.lfilter(self.num, self.den, np.asarray(u, dtype=np.float64), axis=0)

    def to_ss(self) -> DiscreteStateSpace:
        """Controllable-canonical realisation (:func:`scipy.signal.tf2ss`)."""
        n = max(self.num.size, self.den.size)
        b = np.concatenate([self.num, np.zeros(n - self.num.size)])
        a = np.concatenate([self.den, np.zeros(n - self.den.size)])
        if n == 1:
            return DiscreteStateSpace(
                np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[b[0]]], self.fs
            )
        with warnings.catch_warnings():
            # tf2ss warns about the leading zero of b (b0 = 0), which is intended here
            warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
            A, B, C, D = scipy.signal.tf2ss(b, a)
        return DiscreteStateSpace(A, B, C, D, self.fs)

    def to_block(self):
        """``freqsep.blocks.IIR.from_tf(num, den, fs=fs)``."""
        from freqsep import blocks

        return blocks.IIR.from_tf(self.num, self.den, fs=self.fs)

    def poles(self) -> np.ndarray:
        """Roots of the denominator in ``z``."""
        a = np.trim_zeros(self.den, "b")
        return np.roots(a) if a.size > 1 else np.zeros(0, dtype=complex)


# --------------------------------------------------------------------------------------------
# second-order sections
# --------------------------------------------------------------------------------------------


class DiscreteSOS(DiscreteLTI):
    """Cascade ``H(z) = prod_i (b0i + b1i z^-1 + b2i z^-2) / (1 + a1i z^-1 + a2i z^-2)``.

    ``sos`` has shape ``(n_sections, 6)`` with rows ``[b0, b1, b2, a0, a1, a2]`` as in
    :func:`scipy.signal.sosfilt`.
    """

    def __init__(self, sos: Any, fs: float):
        s = np.atleast_2d(np.asarray(sos, dtype=np.float64)).copy()
        if s.ndim != 2 or s.shape[1] != 6 or s.shape[0] == 0:
            raise LTIError(f"DiscreteSOS: sos must have shape (n_sections, 6), got {s.shape}")
        if np.any(s[:, 3] == 0.0) or not np.all(np.isfinite(s)):
            raise LTIError("DiscreteSOS: every section needs a finite sos and a0 != 0")
        s[:, :3] /= s[:, 3:4]
        s[:, 3:] /= s[:, 3:4]
        self.sos = s
        self.fs = _check_fs(fs)

    def __repr__(self) -> str:
        return f"DiscreteSOS({self.sos.shape[0]} sections, fs={self.fs:g})"

    def freqresp(self, f_hz: Any) -> np.ndarray:
        """Product of the sections' responses at ``exp(j 2 pi f/fs)``."""
        zm1 = np.exp(-1j * _omega(f_hz, self.fs))
        h = np.ones_like(zm1)
        for row in self.sos:
            h = h * (npp.polyval(zm1, row[:3]) / npp.polyval(zm1, row[3:]))
        return h

    def simulate(self, u: Any) -> np.ndarray:
        """``scipy.signal.sosfilt(sos, u)`` along axis 0."""
        return scipy.signal.sosfilt(self.sos, np.asarray(u, dtype=np.float64), axis=0)

    def to_ss(self) -> DiscreteStateSpace:
        """Series connection of the sections' realisations."""
        parts = [DiscreteTF(row[:3], row[3:], self.fs).to_ss() for row in self.sos]
        return series(*parts)

    def to_block(self):
        """``freqsep.blocks.IIR.from_sos(sos, fs=fs)``."""
        from freqsep import blocks

        return blocks.IIR.from_sos(self.sos, fs=self.fs)

    def poles(self) -> np.ndarray:
        """Roots of every section's denominator."""
        out = [np.roots(np.trim_zeros(row[3:], "b")) for row in self.sos]
        return np.concatenate(out) if out else np.zeros(0, dtype=complex)


# --------------------------------------------------------------------------------------------
# state space
# --------------------------------------------------------------------------------------------


def _as_matrices(A: Any, B: Any, C: Any, D: Any, who: str):
    A = np.atleast_2d(np.asarray(A, dtype=np.float64))
    n = A.shape[0] if A.size else 0
    if A.size == 0:
        A = np.zeros((0, 0))
    B = np.asarray(B, dtype=np.float64)
    C = np.asarray(C, dtype=np.float64)
    D = np.atleast_2d(np.asarray(D, dtype=np.float64))
    if B.ndim == 1:
        B = B.reshape(n, -1) if n else B.reshape(0, max(D.shape[1], 1))
    if C.ndim == 1:
        C = C.reshape(-1, n) if n else C.reshape(max(D.shape[0], 1), 0)
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n:
        raise LTIError(
            f"{who}: inconsistent shapes A {A.shape}, B {B.shape}, C {C.shape}; "
            "need A (n, n), B (n, m), C (p, n), D (p, m)"
        )
    if D.shape != (C.shape[0], B.shape[1]):
        raise LTIError(
            f"{who}: D must have shape (p, m) = {(C.shape[0], B.shape[1])}, got {D.shape}"
        )
    for name, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(M)):
            raise LTIError(f"{who}: {name} must be finite")
    return A.copy(), B.copy(), C.copy(), D.copy()


def _check_blocks(block_sizes: Sequence[int] | None, A: np.ndarray) -> tuple[int, ...] | None:
    if block_sizes is None:
        return None
    sizes = tuple(int(s) for s in block_sizes)
    if sum(sizes) != A.shape[0] or any(s <= 0 for s in sizes):
        raise LTIError(f"block_sizes {sizes} must be positive and sum to the state dimension")
    starts = np.concatenate([[0], np.cumsum(sizes)])
    mask = np.zeros(A.shape, dtype=bool)
    for s0, s1 in zip(starts[:-1], starts[1:], strict=True):
        mask[s0:s1, s0:s1] = True
    if np.any(A[~mask] != 0.0):
        raise LTIError("block_sizes given but A is not block diagonal with those blocks")
    return sizes


class DiscreteStateSpace(DiscreteLTI):
    """``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]`` at sample rate ``fs``.

    ``block_sizes`` (optional) declares a block-diagonal ``A`` (a modal model); simulations then
    update each block on its own. SISO models return 1-D arrays from ``freqresp``/``simulate``.

    ``response`` (optional) is a callable ``f_hz (1-D) -> (n_f, p, m)`` complex array giving the
    same transfer function from the factors the model was composed of (set by :func:`series`,
    :func:`parallel`, :func:`feedback`); ``freqresp`` then evaluates the factors instead of
    solving with the full state matrix, which is faster and more accurate for large composed
    models. Without it, ``freqresp`` solves ``(zI - A) X = B`` by LU per frequency.
    """

    def __init__(
        self,
        A: Any,
        B: Any,
        C: Any,
        D: Any,
        fs: float,
        block_sizes: Sequence[int] | None = None,
        response: Callable[[np.ndarray], np.ndarray] | None = None,
    ):
        self.A, self.B, self.C, self.D = _as_matrices(A, B, C, D, "DiscreteStateSpace")
        self.fs = _check_fs(fs)
        self.block_sizes = _check_blocks(block_sizes, self.A)
        self._response = response

    def __repr__(self) -> str:
        return (
            f"DiscreteStateSpace(n={self.n_states}, inputs={self.n_inputs}, "
            f"outputs={self.n_outputs}, fs={self.fs:g})"
        )

    @property
    def n_states(self) -> int:
        """State dimension ``n``."""
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m``."""
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs ``p``."""
        return self.C.shape[0]

    @property
    def is_siso(self) -> bool:
        """True for one input and one output."""
        return self.n_inputs == 1 and self.n_outputs == 1

    def to_ss(self) -> DiscreteStateSpace:
        """Itself."""
        return self

    def scaled(self, k: float) -> DiscreteStateSpace:
        """``k * H`` (output scaled)."""
        resp = None
        if self._response is not None:
            base = self._response

            def resp(f, base=base, k=float(k)):
                return k * base(f)

        return DiscreteStateSpace(
            self.A, self.B, k * self.C, k * self.D, self.fs, self.block_sizes, resp
        )

    def select(self, outputs: Any = None, inputs: Any = None) -> DiscreteStateSpace:
        """Sub-system with the given output rows and input columns (index, list or slice)."""
        oi = np.atleast_1d(np.arange(self.n_outputs)[slice(None) if outputs is None else outputs])
        ii = np.atleast_1d(np.arange(self.n_inputs)[slice(None) if inputs is None else inputs])
        resp = None
        if self._response is not None:
            base = self._response

            def resp(f, base=base, oi=oi, ii=ii):
                return base(f)[:, oi][:, :, ii]

        return DiscreteStateSpace(
            self.A,
            self.B[:, ii],
            self.C[oi, :],
            self.D[np.ix_(oi, ii)],
            self.fs,
            self.block_sizes,
            resp,
        )

    def response_matrix(self, f_hz: Any) -> np.ndarray:
        """``H`` at the 1-D frequencies ``f_hz`` as an ``(n_f, p, m)`` array."""
        f = np.asarray(f_hz, dtype=np.float64).ravel()
        if self._response is not None:
            return self._response(f)
        z = np.exp(1j * _omega(f, self.fs))
        if self.n_states == 0:
            return np.broadcast_to(self.D.astype(complex), (z.size,) + self.D.shape).copy()
        if self.block_sizes is not None and len(self.block_sizes) > 1:
            out = np.broadcast_to(self.D.astype(complex), (z.size,) + self.D.shape).copy()
            s0 = 0
            for size in self.block_sizes:
                s1 = s0 + size
                out += _freqresp_ss(
                    self.A[s0:s1, s0:s1], self.B[s0:s1], self.C[:, s0:s1], 0.0 * self.D, z
                )
                s0 = s1
            return out
        return _freqresp_ss(self.A, self.B, self.C, self.D, z)

    def freqresp(self, f_hz: Any) -> np.ndarray:
        """``C (zI - A)^-1 B + D`` at ``z = exp(j 2 pi f/fs)``.

        Returns shape ``f.shape`` for SISO models, ``f.shape + (p, m)`` otherwise. At a pole of
        the realisation on the unit circle (e.g. ``z = 1`` of a rigid-body mode cancelled by the
        loop) the value is not defined.
        """
        f = np.asarray(f_hz, dtype=np.float64)
        out = self.response_matrix(f.ravel())
        if self.is_siso:
            return out[:, 0, 0].reshape(f.shape)
        return out.reshape(f.shape + self.D.shape)

    def simulate(self, u: Any, x0: Any = None, return_state: bool = False):
        """Output ``y`` (and the final state if ``return_state``) for input ``u``.

        ``u`` has shape ``(n_steps,)`` for one input or ``(n_steps, m)``.
        """
        u = np.asarray(u, dtype=np.float64)
        one_d = u.ndim == 1
        U = u.reshape(-1, 1) if one_d else u
        if U.ndim != 2 or U.shape[1] != self.n_inputs:
            raise LTIError(
                f"simulate: u must have shape (n_steps, {self.n_inputs}) (or (n_steps,) for one "
                f"input), got {u.shape}"
            )
        x = np.zeros(self.n_states) if x0 is None else np.asarray(x0, dtype=np.float64).copy()
        if x.shape != (self.n_states,):
            raise LTIError(f"simulate: x0 must have shape ({self.n_states},), got {x.shape}")
        U = np.ascontiguousarray(U)
        if self.block_sizes is not None and len(self.block_sizes) > 1:
            starts = np.concatenate([[0], np.cumsum(self.block_sizes)]).astype(np.int64)
            y, xf = _ss_run_blocks(self.A, self.B, self.C, self.D, starts, U, x)
        else:
            y, xf = _ss_run(self.A, self.B, self.C, self.D, U, x)
        if one_d and self.n_outputs == 1:
            y = y[:, 0]
        return (y, xf) if return_state else y

    def states(self, u: Any, x0: Any = None) -> np.ndarray:
        """State trajectory ``x[k]`` for ``k = 0..n_steps-1`` (before input ``u[k]`` acts)."""
        U = np.asarray(u, dtype=np.float64)
        U = U.reshape(-1, 1) if U.ndim == 1 else U
        if U.shape[1] != self.n_inputs:
            raise LTIError(f"states: u must have {self.n_inputs} columns, got {U.shape}")
        x = np.zeros(self.n_states) if x0 is None else np.asarray(x0, dtype=np.float64)
        X, _ = _ss_run_states(self.A, self.B, np.ascontiguousarray(U), x.copy())
        return X

    def held_resample(self, factor: int) -> DiscreteStateSpace:
        """Input held over ``factor`` samples, output sampled every ``factor`` samples.

        The result runs at ``fs / factor``: ``A' = A^N``, ``B' = (A^(N-1) + ... + A + I) B``,
        ``C' = C``, ``D' = D`` (MATLAB ``d2d(sys, N*Ts, 'zoh')`` for a held input). Its
        frequency response is evaluated from the fast model's:
        ``H'(z) = (1/N) sum_k H(w_k) (1 + w_k^-1 + ... + w_k^-(N-1))``, ``w_k^N = z``.
        """
        N = int(factor)
        if N < 1:
            raise LTIError(f"held_resample: factor must be a positive integer, got {factor}")
        n = self.n_states
        Ak = np.eye(n)
        Bs = np.zeros_like(self.B)
        for _ in range(N):
            Bs = self.A @ Bs + self.B
            Ak = self.A @ Ak
        fast, fs_fast, fs_slow = self, self.fs, self.fs / N

        def resp(f):
            # decimation of the held input's response: (1/N) sum_k G(w_k) sum_i w_k^-i,
            # w_k = exp(j 2 pi (f - k fs_slow) / fs_fast), w_k^N = z
            out = 0.0
            for k in range(N):
                fk = f - k * fs_slow
                w = np.exp(2j * np.pi * fk / fs_fast)
                hold = sum(w**-i for i in range(N))
                out = out + fast.response_matrix(fk) * hold[:, None, None]
            return out / N

        return DiscreteStateSpace(Ak, Bs, self.C, self.D, fs_slow, response=resp)

    def to_block(self):
        """``freqsep.blocks.StateSpace(A, B, C, D, fs=fs)``."""
        from freqsep import blocks

        return blocks.StateSpace(self.A, self.B, self.C, self.D, fs=self.fs)

    def modal_sections(self) -> tuple[np.ndarray, float]:
        """Parallel (modal) form of a SISO model: ``H(z) = d + sum_i S_i(z)``.

        From the eigen-decomposition ``A = V diag(lambda) V^-1`` with residues
        ``r_i = (C V)_i (V^-1 B)_i``: a real pole gives ``r z^-1 / (1 - lambda z^-1)``, a
        conjugate pair ``(2 Re r z^-1 - 2 Re(r conj(lambda)) z^-2) / (1 - 2 Re(lambda) z^-1 +
        |lambda|^2 z^-2)``. Returns (SOS rows (n, 6), d). Exact up to the conditioning of V;
        O(n) per sample instead of O(n^2) for the dense realisation.
        """
        if not self.is_siso:
            raise LTIError("modal_sections: only SISO models")
        lam, V = np.linalg.eig(self.A)
        left = np.linalg.solve(V, self.B[:, 0])
        res = (self.C[0] @ V) * left
        rows, used = [], np.zeros(lam.size, dtype=bool)
        order = np.argsort(-np.abs(lam.imag))
        for i in order:
            if used[i]:
                continue
            used[i] = True
            li, ri = lam[i], res[i]
            if abs(li.imag) > 1e-12 * max(1.0, abs(li)):
                j = next(j for j in order if not used[j] and abs(lam[j] - np.conj(li)) < 1e-9)
                used[j] = True
                rows.append(
                    [
                        0.0,
                        2 * ri.real,
                        -2 * (ri * np.conj(li)).real,
                        1.0,
                        -2 * li.real,
                        abs(li) ** 2,
                    ]
                )
            else:
                rows.append([0.0, ri.real, 0.0, 1.0, -li.real, 0.0])
        return np.array(rows), float(self.D[0, 0])

    def to_modal_block(self):
        """``freqsep.blocks.IIR.from_modes`` of :meth:`modal_sections` (fast for large n)."""
        from freqsep import blocks

        rows, d = self.modal_sections()
        return blocks.IIR.from_modes(rows, fs=self.fs, direct=d)

    def to_tf(self) -> DiscreteTF:
        """SISO transfer function (only sensible for low orders; modal models stay in SS)."""
        if not self.is_siso:
            raise LTIError("to_tf: only SISO state-space models convert to a transfer function")
        if self.n_states == 0:
            return DiscreteTF([self.D[0, 0]], [1.0], self.fs)
        b, a = scipy.signal.ss2tf(self.A, self.B, self.C, self.D)
        return DiscreteTF(b[0], a, self.fs)


# --------------------------------------------------------------------------------------------
# continuous-time state space and modal builder
# --------------------------------------------------------------------------------------------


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
    (truncation below 1e-27) is squared ``s`` times; this agrees with
    :func:`scipy.linalg.expm` to rounding and avoids its per-call BLAS threading overhead
    (about 10 ms per call on the 2-core test machines) for the many 2 x 2 modal blocks.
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

    def then(self, other: ContinuousStateSpace) -> ContinuousStateSpace:
        """Series connection: ``other(self(u))`` (``self`` sees the input)."""
        if other.B.shape[1] != self.C.shape[0]:
            raise LTIError("then: input count of the second system must equal outputs of the first")
        n1, n2 = self.n_states, other.n_states
        A = np.block([[self.A, np.zeros((n1, n2))], [other.B @ self.C, other.A]])
        B = np.vstack([self.B, other.B @ self.D])
        C = np.hstack([other.D @ self.C, other.C])
        return ContinuousStateSpace(A, B, C, other.D @ self.D)

    def plus(self, other: ContinuousStateSpace) -> ContinuousStateSpace:
        """Parallel connection ``self(u) + other(u)`` (block-diagonal structure kept)."""
        if other.D.shape != self.D.shape:
            raise LTIError("plus: both systems need the same numbers of inputs and outputs")
        A = scipy.linalg.block_diag(self.A, other.A)
        sizes = None
        if self.block_sizes is not None and other.block_sizes is not None:
            sizes = self.block_sizes + other.block_sizes
        return ContinuousStateSpace(
            A,
            np.vstack([self.B, other.B]),
            np.hstack([self.C, other.C]),
            self.D + other.D,
            sizes,
        )

    def c2d(self, fs: float, method: str = "zoh") -> DiscreteStateSpace:
        """Zero-order-hold discretisation at ``fs`` [Hz], block by block when block-diagonal."""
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
    diagonal (one block per mode).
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


# --------------------------------------------------------------------------------------------
# composition
# --------------------------------------------------------------------------------------------


def _ss_of(model: Any, fs: float | None = None) -> DiscreteStateSpace:
    m = as_model(model, fs=fs)
    return m.to_ss()


def _response_of(model: DiscreteLTI, f: np.ndarray) -> np.ndarray:
    """``(n_f, p, m)`` response of any model (polynomials for TF/SOS, factors for SS)."""
    if isinstance(model, DiscreteStateSpace):
        return model.response_matrix(f)
    return model.freqresp(f).reshape(-1, 1, 1)


def _common_fs(models: Sequence[DiscreteStateSpace], who: str) -> float:
    fs = models[0].fs
    for m in models[1:]:
        if not _same_fs(m.fs, fs):
            raise LTIError(f"{who}: sample rates differ ({fs:g} Hz and {m.fs:g} Hz)")
    return fs


def series(*models: Any) -> DiscreteStateSpace:
    """``y = G_n(...G_2(G_1 u))``: models in signal order (first model sees the input)."""
    if not models:
        raise LTIError("series: need at least one model")
    originals = [as_model(m) for m in models]
    ss = [m.to_ss() for m in originals]
    fs = _common_fs(ss, "series")
    out = ss[0]
    for g in ss[1:]:
        if g.n_inputs != out.n_outputs:
            raise LTIError(f"series: {g.n_inputs} inputs cannot follow {out.n_outputs} outputs")
        n1, n2 = out.n_states, g.n_states
        A = (
            np.block([[out.A, np.zeros((n1, n2))], [g.B @ out.C, g.A]])
            if n1 + n2
            else np.zeros((0, 0))
        )
        B = np.vstack([out.B, g.B @ out.D])
        C = np.hstack([g.D @ out.C, g.C])
        D = g.D @ out.D
        out = DiscreteStateSpace(A, B, C, D, fs)

    def resp(f, parts=tuple(originals)):
        h = _response_of(parts[0], f)
        for part in parts[1:]:
            h = _response_of(part, f) @ h
        return h

    return DiscreteStateSpace(out.A, out.B, out.C, out.D, fs, None, resp)


def parallel(*models: Any) -> DiscreteStateSpace:
    """``y = G_1 u + G_2 u + ...`` (same input, outputs summed)."""
    if not models:
        raise LTIError("parallel: need at least one model")
    originals = [as_model(m) for m in models]
    ss = [m.to_ss() for m in originals]
    fs = _common_fs(ss, "parallel")
    m0, p0 = ss[0].n_inputs, ss[0].n_outputs
    for g in ss:
        if (g.n_inputs, g.n_outputs) != (m0, p0):
            raise LTIError("parallel: every model needs the same numbers of inputs and outputs")
    A = (
        scipy.linalg.block_diag(*[g.A for g in ss])
        if sum(g.n_states for g in ss)
        else np.zeros((0, 0))
    )
    B = np.vstack([g.B for g in ss])
    C = np.hstack([g.C for g in ss])
    D = sum(g.D for g in ss)
    sizes = None
    if all(g.block_sizes is not None or g.n_states == 0 for g in ss):
        sizes = tuple(s for g in ss for s in (g.block_sizes or ()))

    def resp(f, parts=tuple(originals)):
        return sum(_response_of(part, f) for part in parts)

    return DiscreteStateSpace(A, B, C, D, fs, sizes or None, resp)


def feedback(G: Any, H: Any = None, sign: float = -1.0) -> DiscreteStateSpace:
    """Closed loop ``y = G (r + sign * H y)``, i.e. ``G / (1 - sign G H)``; ``H = 1`` if omitted.

    The loop ``G H`` must not be algebraic: ``I - sign * D_G D_H`` must be invertible.
    """
    g = _ss_of(G)
    h = (
        _ss_of(H, fs=g.fs)
        if H is not None
        else DiscreteStateSpace(
            np.zeros((0, 0)),
            np.zeros((0, g.n_outputs)),
            np.zeros((g.n_inputs, 0)),
            np.eye(g.n_inputs, g.n_outputs),
            g.fs,
        )
    )
    _common_fs([g, h], "feedback")
    if h.n_inputs != g.n_outputs or h.n_outputs != g.n_inputs:
        raise LTIError("feedback: H must map the outputs of G back to its inputs")
    # u = r + s*(Ch xh + Dh y); y = Cg xg + Dg u
    M = np.eye(g.n_inputs) - sign * h.D @ g.D
    try:
        Mi = np.linalg.inv(M)
    except np.linalg.LinAlgError:
        raise LTIError("feedback: algebraic loop (I - sign*D_H*D_G singular)") from None
    # u = Mi (r + s Ch xh + s Dh Cg xg)
    Ux_g = Mi @ (sign * h.D @ g.C)
    Ux_h = Mi @ (sign * h.C)
    Ur = Mi
    A = np.block(
        [
            [g.A + g.B @ Ux_g, g.B @ Ux_h],
            [h.B @ (g.C + g.D @ Ux_g), h.A + h.B @ g.D @ Ux_h],
        ]
    )
    B = np.vstack([g.B @ Ur, h.B @ g.D @ Ur])
    C = np.hstack([g.C + g.D @ Ux_g, g.D @ Ux_h])
    D = g.D @ Ur

    def resp(f, g=g, h=h, sign=float(sign)):
        Gf, Hf = _response_of(g, f), _response_of(h, f)
        eye = np.eye(g.n_outputs)[None]
        # y = G u, u = r + s H y  =>  y = (I - s G H)^-1 G r
        return np.linalg.solve(eye - sign * (Gf @ Hf), Gf)

    return DiscreteStateSpace(A, B, C, D, g.fs, None, resp)


def delay(n: int, fs: float) -> DiscreteTF:
    """Pure delay ``z^-n``."""
    n = int(n)
    if n < 0:
        raise LTIError(f"delay: n must be >= 0 samples, got {n}")
    return DiscreteTF([0.0] * n + [1.0], [1.0], fs)


# --------------------------------------------------------------------------------------------
# conversion
# --------------------------------------------------------------------------------------------

_ACCEPTED = (
    "a freqsep.library.lti model (DiscreteTF, DiscreteSOS, DiscreteStateSpace), a discrete "
    "python-control TransferFunction/StateSpace, a discrete scipy.signal dlti "
    "(TransferFunction/StateSpace/ZerosPolesGain with dt), a (b, a) tuple of lfilter "
    "coefficients, or an SOS array of shape (n, 6)"
)


def _descending_to_ascending(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``num(z)/den(z)`` (descending powers of z) -> lfilter coefficients in ``z^-1``."""
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if den.size == 0:
        raise LTIError("as_model: the denominator is zero")
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise LTIError("as_model: improper transfer function (numerator degree > denominator)")
    b = np.concatenate([np.zeros(den.size - num.size), num])
    return b, den


def _check_dt(dt: Any, fs: float | None, who: str) -> float:
    if dt is None or dt is False or (not isinstance(dt, bool) and float(dt) == 0.0):
        raise LTIError(f"as_model: {who} is continuous-time (dt={dt!r}); need a discrete system")
    if dt is True:
        if fs is None:
            raise LTIError(f"as_model: {who} has an unspecified sample time (dt=True); pass fs=...")
        return fs
    sys_fs = 1.0 / float(dt)
    if fs is not None and not _same_fs(sys_fs, float(fs)):
        raise LTIError(
            f"as_model: {who} has dt={float(dt):.12g} s (fs={sys_fs:.12g} Hz) but "
            f"fs={float(fs):.12g} Hz was requested"
        )
    return sys_fs


def as_model(obj: Any, fs: float | None = None) -> DiscreteLTI:
    """Convert ``obj`` to a :class:`DiscreteLTI` at sample rate ``fs``.

    Accepted: a model of this module (its ``fs`` must equal ``fs`` if given), a discrete
    python-control ``TransferFunction``/``StateSpace`` (``dt`` must equal ``1/fs`` if given), a
    discrete :class:`scipy.signal.dlti`, a ``(b, a)`` tuple (ascending powers of ``z^-1``, needs
    ``fs``), or an SOS array of shape ``(n, 6)`` (needs ``fs``).
    """
    if isinstance(obj, DiscreteLTI):
        if fs is not None and not _same_fs(obj.fs, float(fs)):
            raise LTIError(
                f"as_model: model has fs={obj.fs:.12g} Hz but fs={float(fs):.12g} Hz was requested"
            )
        return obj
    mod = type(obj).__module__ or ""
    name = type(obj).__name__
    if mod.startswith("control"):
        if (
            not (getattr(obj, "ninputs", 1) == 1 and getattr(obj, "noutputs", 1) == 1)
            and name != "StateSpace"
        ):
            raise LTIError("as_model: only SISO python-control transfer functions are accepted")
        sys_fs = _check_dt(getattr(obj, "dt", None), fs, f"python-control {name}")
        if name == "TransferFunction":
            b, a = _descending_to_ascending(obj.num[0][0], obj.den[0][0])
            return DiscreteTF(b, a, sys_fs)
        if name == "StateSpace":
            return DiscreteStateSpace(obj.A, obj.B, obj.C, obj.D, sys_fs)
        raise LTIError(f"as_model: unsupported python-control object {name}; accepted: {_ACCEPTED}")
    if isinstance(obj, scipy.signal.dlti):
        sys_fs = _check_dt(obj.dt, fs, f"scipy {name}")
        if isinstance(obj, scipy.signal.StateSpace):
            return DiscreteStateSpace(obj.A, obj.B, obj.C, obj.D, sys_fs)
        tf = obj.to_tf() if not isinstance(obj, scipy.signal.TransferFunction) else obj
        b, a = _descending_to_ascending(tf.num, tf.den)
        return DiscreteTF(b, a, sys_fs)
    if isinstance(obj, tuple) and len(obj) == 2:
        if fs is None:
            raise LTIError("as_model: a (b, a) tuple needs fs=... (sample rate in Hz)")
        return DiscreteTF(obj[0], obj[1], fs)
    if isinstance(obj, np.ndarray | list) and np.ndim(obj) == 2 and np.shape(obj)[1] == 6:
        if fs is None:
            raise LTIError("as_model: an SOS array needs fs=... (sample rate in Hz)")
        return DiscreteSOS(obj, fs)
    raise LTIError(f"as_model: cannot use {name}; accepted: {_ACCEPTED}")
