"""Discrete-time models: :class:`DiscreteLTI` and its three realisations.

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
    arrays). ``block_sizes`` optionally records a block-diagonal ``A`` (modal models) so that
    long simulations run block by block.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.signal
from numpy.polynomial import polynomial as npp

from .errors import LTIError
from .kernels import _ss_run
from .matrices import (
    _as_matrices,
    _block_starts,
    _check_blocks,
    _check_fs,
    _freqresp_ss,
    _omega,
)

if TYPE_CHECKING:  # pragma: no cover
    from .streaming import Simulator

__all__ = ["DiscreteLTI", "DiscreteTF", "DiscreteSOS", "DiscreteStateSpace"]

MARKOV_DOUBLING_STATES = 16
"""Above this many states, :meth:`DiscreteStateSpace.markov` doubles by matrix products."""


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

    def simulate(self, u: Any, method: str = "dense") -> np.ndarray:  # pragma: no cover
        """Output for the input sequence ``u`` from zero initial state."""
        raise NotImplementedError

    def to_ss(self) -> DiscreteStateSpace:  # pragma: no cover - abstract
        """A state-space realisation of the same transfer function."""
        raise NotImplementedError

    def to_block(self):
        """The equivalent freqsep block (:func:`freqsep.library.lti.blocks.to_block`)."""
        from .blocks import to_block

        return to_block(self)

    def simulator(self, method: str = "auto") -> Simulator:
        """A streaming simulator: ``.process(u_chunk) -> y_chunk``, ``.reset()``.

        ``method="auto"`` picks the fastest accurate form (see
        :func:`freqsep.library.lti.streaming.simulator`); ``"dense"`` runs the model as it is
        realised (the numbers of :meth:`simulate`).
        """
        from .streaming import simulator

        return simulator(self, method)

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
        from .composition import series

        return series(other, self)

    def __add__(self, other: DiscreteLTI) -> DiscreteStateSpace:
        from .composition import parallel

        return parallel(self, other)

    def __neg__(self) -> DiscreteStateSpace:
        return self.to_ss().scaled(-1.0)

    def __sub__(self, other: DiscreteLTI) -> DiscreteStateSpace:
        from .composition import parallel

        return parallel(self, -other)


def _check_method(method: str, who: str) -> None:
    if method not in ("dense", "auto"):
        raise LTIError(f"{who}: method must be 'dense' or 'auto', got {method!r}")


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

    def simulate(self, u: Any, method: str = "dense") -> np.ndarray:
        """``scipy.signal.lfilter(num, den, u)`` along axis 0 (already the fast form)."""
        _check_method(method, "DiscreteTF.simulate")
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

    def poles(self) -> np.ndarray:
        """Roots of the denominator in ``z``."""
        a = np.trim_zeros(self.den, "b")
        return np.roots(a) if a.size > 1 else np.zeros(0, dtype=complex)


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

    def simulate(self, u: Any, method: str = "dense") -> np.ndarray:
        """``scipy.signal.sosfilt(sos, u)`` along axis 0 (already the fast form)."""
        _check_method(method, "DiscreteSOS.simulate")
        return scipy.signal.sosfilt(self.sos, np.asarray(u, dtype=np.float64), axis=0)

    def to_ss(self) -> DiscreteStateSpace:
        """Series connection of the sections' realisations."""
        from .composition import series

        parts = [DiscreteTF(row[:3], row[3:], self.fs).to_ss() for row in self.sos]
        return series(*parts)

    def poles(self) -> np.ndarray:
        """Roots of every section's denominator."""
        out = [np.roots(np.trim_zeros(row[3:], "b")) for row in self.sos]
        return np.concatenate(out) if out else np.zeros(0, dtype=complex)


class DiscreteStateSpace(DiscreteLTI):
    """``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]`` at sample rate ``fs``.

    ``block_sizes`` (optional) declares a block-diagonal ``A`` (a modal model); simulations then
    update each block on its own. SISO models return 1-D arrays from ``freqresp``/``simulate``.

    ``response`` (optional) is a callable ``f_hz (1-D) -> (n_f, p, m)`` complex array giving the
    same transfer function from the factors the model was composed of (set by :func:`series`,
    :func:`parallel`, :func:`feedback`); ``freqresp`` then evaluates the factors instead of
    solving with the full state matrix, which is faster and more accurate for large composed
    models. Without it, ``freqresp`` solves ``(zI - A) X = B`` by LU per frequency.

    :func:`series` and :func:`parallel` also record the models they combined (``_parts``, a
    ``("series" | "parallel", models)`` pair) so that :meth:`simulator` can run the factors
    in their own fast forms; every other operation returns a model without it.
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
        self._parts: tuple[str, tuple[DiscreteLTI, ...]] | None = None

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

        out = DiscreteStateSpace(
            self.A, self.B, k * self.C, k * self.D, self.fs, self.block_sizes, resp
        )
        if self._parts is not None:  # keep the factors, so that the fast forms still apply
            kind, parts = self._parts
            if kind == "series":
                parts = (*parts[:-1], _scaled(parts[-1], k))
            else:
                parts = tuple(_scaled(m, k) for m in parts)
            out._parts = (kind, parts)
        return out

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

    def _inputs(self, u: Any, who: str) -> tuple[np.ndarray, bool]:
        u = np.asarray(u, dtype=np.float64)
        one_d = u.ndim == 1
        U = u.reshape(-1, 1) if one_d else u
        if U.ndim != 2 or U.shape[1] != self.n_inputs:
            raise LTIError(
                f"{who}: u must have shape (n_steps, {self.n_inputs}) (or (n_steps,) for one "
                f"input), got {u.shape}"
            )
        return np.ascontiguousarray(U), one_d

    def _initial_state(self, x0: Any, who: str) -> np.ndarray:
        x = np.zeros(self.n_states) if x0 is None else np.asarray(x0, dtype=np.float64).copy()
        if x.shape != (self.n_states,):
            raise LTIError(f"{who}: x0 must have shape ({self.n_states},), got {x.shape}")
        return x

    def simulate(
        self, u: Any, x0: Any = None, return_state: bool = False, method: str = "dense"
    ) -> Any:
        """Output ``y`` (and the final state if ``return_state``) for input ``u``.

        ``u`` has shape ``(n_steps,)`` for one input or ``(n_steps, m)``. ``method="dense"``
        (default) runs the realisation ``(A, B, C, D)`` as it is, block by block when
        ``block_sizes`` is set; ``method="auto"`` runs ``simulator("auto")`` (modal /
        factor-by-factor when accurate, see :func:`freqsep.library.lti.streaming.simulator`),
        from zero state only (``x0`` and ``return_state`` need ``method="dense"``).
        """
        _check_method(method, "simulate")
        if method == "auto":
            if x0 is not None or return_state:
                raise LTIError("simulate: x0 and return_state need method='dense'")
            return self.simulator("auto").process(u)
        U, one_d = self._inputs(u, "simulate")
        x = self._initial_state(x0, "simulate")
        starts = _block_starts(self.block_sizes, self.n_states)
        y, xf, _ = _ss_run(self.A, self.B, self.C, self.D, starts, U, x, False)
        if one_d and self.n_outputs == 1:
            y = y[:, 0]
        return (y, xf) if return_state else y

    def simulate_sampled(self, u: Any, factor: int) -> np.ndarray:
        """``simulate(u)[::factor]`` from zero state, without the samples in between.

        With ``R = factor`` the states at the kept instants obey the lifted recursion
        ``x[(k+1)R] = A^R x[kR] + sum_{j<R} A^(R-1-j) B u[kR + j]``: the forcing of every
        step is one matrix product over the reshaped input, and the recursion runs at the
        slow rate (block by block when ``block_sizes`` is set; ``A^R`` keeps the blocks).
        Equal to the fast recursion up to rounding.
        """
        R = int(factor)
        if R < 1:
            raise LTIError(f"simulate_sampled: factor must be a positive integer, got {factor}")
        U, one_d = self._inputs(u, "simulate_sampled")
        N = U.shape[0]
        if N == 0:
            return self.simulate(u)
        n_out = (N - 1) // R + 1
        ns, m = self.n_states, self.n_inputs
        G = np.empty((R, m, ns))  # G[j] = (A^(R-1-j) B)'
        Ak_B = self.B.copy()
        for j in range(R - 1, -1, -1):
            G[j] = Ak_B.T
            Ak_B = self.A @ Ak_B
        AR = np.linalg.matrix_power(self.A, R)
        F = np.zeros((n_out, ns))
        F[:-1] = U[: (n_out - 1) * R].reshape(n_out - 1, R * m) @ G.reshape(R * m, ns)
        starts = _block_starts(self.block_sizes, ns)
        y, _, _ = _ss_run(
            AR, np.eye(ns), self.C, np.zeros((self.n_outputs, ns)), starts, F, np.zeros(ns), False
        )
        y = y + U[::R][:n_out] @ self.D.T
        if one_d and self.n_outputs == 1:
            y = y[:, 0]
        return y

    def markov(self, n: int) -> np.ndarray:
        """Impulse responses ``h[k] = C A^(k-1) B`` (``h[0] = D``), shape ``(n, outputs, inputs)``.

        Models of more than :data:`MARKOV_DOUBLING_STATES` states are computed by doubling,
        ``[B, AB, ..., A^(c-1) B] -> [.., A^c B, ..., A^(2c-1) B]`` with ``A^c`` squared each
        step: the same ``n^2`` work per sample as :meth:`simulate`, but as matrix products
        (``O(n^3 log n_samples)`` more for the squarings). Equal to the recursion up to
        rounding; the impulse checks of :mod:`~freqsep.library.lti.modalform` compare to
        ``1e-8`` of the peak.
        """
        n = int(n)
        if n < 1:
            raise LTIError(f"markov: n must be a positive number of samples, got {n}")
        p, m, ns = self.n_outputs, self.n_inputs, self.n_states
        if ns <= MARKOV_DOUBLING_STATES:
            H = np.empty((n, p, m))
            for i in range(m):
                U = np.zeros((n, m))
                U[0, i] = 1.0
                H[:, :, i] = self.simulate(U).reshape(n, p)
            return H
        H = np.empty((n, p, m))
        H[0] = self.D
        if n == 1:
            return H
        K = self.B.copy()  # columns [A^0 B, ..., A^(c-1) B], c blocks of m columns
        P = self.A.copy()  # A^c
        while K.shape[1] < (n - 1) * m:
            K = np.hstack([K, P @ K])
            P = P @ P
        CK = self.C @ K[:, : (n - 1) * m]
        H[1:] = CK.reshape(p, n - 1, m).transpose(1, 0, 2)
        return H

    def impulse(self, n: int) -> np.ndarray:
        """First ``n`` samples of the impulse response: ``(n,)`` SISO, ``(n, p)`` one input,
        else ``(n, p, m)``."""
        H = self.markov(n)
        if self.n_inputs > 1:
            return H
        return H[:, 0, 0] if self.n_outputs == 1 else H[:, :, 0]

    def states(self, u: Any, x0: Any = None) -> np.ndarray:
        """State trajectory ``x[k]`` for ``k = 0..n_steps-1`` (before input ``u[k]`` acts)."""
        U = np.asarray(u, dtype=np.float64)
        U = U.reshape(-1, 1) if U.ndim == 1 else U
        if U.shape[1] != self.n_inputs:
            raise LTIError(f"states: u must have {self.n_inputs} columns, got {U.shape}")
        x = np.zeros(self.n_states) if x0 is None else np.asarray(x0, dtype=np.float64)
        n, m = self.n_states, self.n_inputs
        _, _, X = _ss_run(
            self.A,
            self.B,
            np.zeros((0, n)),
            np.zeros((0, m)),
            np.array([0, n], dtype=np.int64),
            np.ascontiguousarray(U),
            x.copy(),
            True,
        )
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

    def modal_sections(self) -> tuple[np.ndarray, float]:
        """Parallel (modal) form ``H(z) = d + sum_i S_i(z)`` of a SISO model.

        See :func:`freqsep.library.lti.modalform.modal_sections`.
        """
        from .modalform import modal_sections

        return modal_sections(self)

    def to_modal_block(self):
        """The parallel-form IIR block (:func:`freqsep.library.lti.blocks.modal_block`)."""
        from .blocks import modal_block

        return modal_block(self)

    def to_tf(self) -> DiscreteTF:
        """SISO transfer function (only sensible for low orders; modal models stay in SS)."""
        if not self.is_siso:
            raise LTIError("to_tf: only SISO state-space models convert to a transfer function")
        if self.n_states == 0:
            return DiscreteTF([self.D[0, 0]], [1.0], self.fs)
        b, a = scipy.signal.ss2tf(self.A, self.B, self.C, self.D)
        return DiscreteTF(b[0], a, self.fs)


def _scaled(m: DiscreteLTI, k: float) -> DiscreteLTI:
    """``k * m`` in the form of ``m``."""
    if isinstance(m, DiscreteTF):
        return DiscreteTF(k * m.num, m.den, m.fs)
    if isinstance(m, DiscreteSOS):
        sos = m.sos.copy()
        sos[0, :3] *= k
        return DiscreteSOS(sos, m.fs)
    return m.to_ss().scaled(k)
