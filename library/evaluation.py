"""Evaluation of feed-forward vibration control against the TRUE models.

Models are anything :func:`freqsep.library.lti.as_model` accepts (a ``(b, a)`` tuple is in
``scipy.signal.lfilter`` order); signals are 1-D float arrays. Signal model (the paper's
eq. (1), dual-stage form)::

    e(k) = d(k) + sum_act (R_act u_act)(k),      d = P vib + n  (PES without feed-forward)
    a(k) = (S_D vib)(k)                          (accelerometer)

Power reduction is ``10 log10(mean(e_before^2) / mean(e_after^2))`` (positive = less power).
Band powers integrate a Welch PSD (Hann window, ``nperseg`` samples, one-sided) over bands
``[lo, hi)`` (a band ending at fs/2 takes the Nyquist bin); this is independent of any analysis
bank, so it measures the PES itself rather than the bank's view of it.

Least-squares optima (lags of model outputs, ``numpy.linalg.lstsq``):

* structure optimum: per region i an ``n_q``-tap FIR ``W_i`` on ``a_i = H_i a`` through that
  region's actuator's true ``R``, all regions solved jointly:
  ``min_w || d + sum_i sum_j w_ij (R_act(i) H_i a)(k - j) ||^2``;
* full-band optimum: per actuator an ``L``-tap causal FIR on ``a`` itself:
  ``min_w || d + sum_act sum_j w_act,j (R_act a)(k - j) ||^2``.

:func:`evaluate_run` is what a ``freqsep run`` reports; :class:`EvaluationSettings` names every
window and resolution it uses.

Streaming (flat memory, for runs of up to 1e8 samples fed in chunks):

* :class:`WelchAccumulator`: the Welch PSD of a signal fed chunk by chunk, segments continuing
  across chunk boundaries (equal to :func:`scipy.signal.welch` of the concatenation);
* :class:`LeastSquaresAccumulator`: ``min_w ||d + X w||^2`` from row blocks of ``[X | d]`` by a
  chunked QR (TSQR): only the ``(p + 1) x (p + 1)`` triangle ``R`` is kept;
* :class:`RunEvaluator`: :func:`evaluate_run` chunk by chunk; :func:`evaluate_run` feeds its
  whole-run arrays through it, so both are one implementation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.fft
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from . import lti
from .lti.streaming import LfilterSimulator

__all__ = [
    "EvaluationSettings",
    "evaluation_window",
    "power_reduction_db",
    "band_powers",
    "band_reduction_db",
    "lagged_regressors",
    "LSResult",
    "structure_optimum",
    "fullband_fir_optimum",
    "fir_response",
    "ba_response",
    "model_error",
    "ControllerError",
    "controller_error",
    "ideal_controller_response",
    "RegionEvaluation",
    "RunEvaluation",
    "evaluate_run",
    "WelchAccumulator",
    "LeastSquaresAccumulator",
    "RunEvaluator",
]

Band = tuple[float, float]

#: samples per chunk with which :func:`evaluate_run` feeds :class:`RunEvaluator`
EVALUATION_CHUNK = 262_144
#: target size (float64 elements) of one row block of a least-squares update
_BLOCK_ELEMENTS = 1 << 20
#: Welch segments transformed in one batch
_SEGMENT_BATCH = 64


@dataclass(frozen=True)
class EvaluationSettings:
    """The windows and resolutions of an evaluation (defaults: what ``freqsep run`` uses).

    * ``schedule_margin``: the evaluation window starts where the schedule finished, if that
      is at least this many samples before the end;
    * ``fallback_start``: otherwise it is the last ``1 - fallback_start`` of the run;
    * ``bound_min_samples``: the least-squares bounds use the evaluation window, or the last
      ``bound_min_samples`` samples if the window is shorter;
    * ``startup_filters``: the bounds skip ``startup_filters`` bank lengths at their start
      (the filters' start-up transient);
    * ``welch_nperseg``: Welch segment length of the band powers;
    * ``model_points``: frequencies over a region's band for the model error;
    * ``controller_points`` and ``inner_fraction``: frequencies over the inner fraction of a
      region's band for the controller error;
    * ``fullband_taps``: taps per actuator of the full-band causal FIR bound.
    """

    schedule_margin: int = 1000
    fallback_start: float = 0.75
    bound_min_samples: int = 400_000
    startup_filters: int = 2
    welch_nperseg: int = 4096
    model_points: int = 256
    controller_points: int = 128
    inner_fraction: float = 0.5
    fullband_taps: int = 16


def evaluation_window(n: int, done_at: int, settings: EvaluationSettings | None = None) -> slice:
    """Samples evaluated in a run of ``n`` whose schedule finished at ``done_at`` (-1: never)."""
    st = settings or EvaluationSettings()
    start = done_at if _schedule_window_valid(n, done_at, st) else int(st.fallback_start * n)
    return slice(start, n)


def _schedule_window_valid(n: int, done_at: int, st: EvaluationSettings) -> bool:
    """Whether the window starts at ``done_at``: ``0 <= done_at < n - schedule_margin``."""
    return 0 <= done_at < n - st.schedule_margin


def _bound_start(n: int, window_start: int, st: EvaluationSettings) -> int:
    """First sample of the bounds' segment ``[n - m, n)``, ``m = max(n - start, min(n, B))``.

    Equals ``min(window_start, n - min(n, bound_min_samples))``.
    """
    return n - max(n - window_start, min(n, st.bound_min_samples))


def _model(m: Any, fs: float | None) -> lti.DiscreteLTI:
    if isinstance(m, lti.DiscreteLTI):
        return m
    if isinstance(m, tuple) and len(m) == 2:
        try:
            b = np.atleast_1d(np.asarray(m[0], dtype=np.float64))
            a = np.atleast_1d(np.asarray(m[1], dtype=np.float64))
        except (TypeError, ValueError):
            raise TypeError("a model tuple must be a (num, den) pair of coefficients") from None
        return lti.DiscreteTF(b, a, fs or 1.0)
    if isinstance(m, (int, float, np.number)):
        raise TypeError(f"a model must be a (num, den) pair or an LTI model, got {m!r}")
    return lti.as_model(m, fs=fs)


def _as_signal(x: ArrayLike, name: str) -> NDArray[np.float64]:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {x.shape}")
    return x


def power_reduction_db(before: ArrayLike, after: ArrayLike) -> float:
    """PES power reduction ``10 log10(mean(before^2) / mean(after^2))`` in dB (positive = less)."""
    b = _as_signal(before, "before")
    a = _as_signal(after, "after")
    return float(10.0 * np.log10(np.mean(b * b) / np.mean(a * a)))


CONVERGE_WINDOW = 1 << 16
"""Samples of the sliding window of the running attenuation (:func:`running_attenuation_db`).

Long enough (1.6 s at 41,760 Hz) that a converged controller's running attenuation stays
within about +-0.5 dB on narrowband vibration (measured on the paper scenario: 1-99 % spread
0.9 dB for the delayless controller, 1.2 dB for the full-band oracle), so that the 1 dB
criterion of :func:`converge_samples` measures convergence; over 16,384 samples the vibration's
own fluctuation spread 2.1-3.0 dB and every algorithm "converged" at the end of the run."""

CONVERGE_TOL_DB = 1.0
"""Tolerance of :func:`converge_samples` around the running attenuation's final value, dB."""


def running_attenuation_db(
    d: np.ndarray, e: np.ndarray, window: int = CONVERGE_WINDOW
) -> tuple[np.ndarray, np.ndarray]:
    """The running PES power reduction over a sliding window of ``W = min(window, len(d))``::

        r(k) = 10 log10( sum_{j=k-W+1}^{k} d(j)^2 / sum_{j=k-W+1}^{k} e(j)^2 ),
        k = W-1, ..., n-1

    (from cumulative sums of the squares). Returns ``(k, r(k))``.
    """
    d = np.asarray(d, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    if d.ndim != 1 or d.shape != e.shape or d.size == 0:
        raise ValueError(f"d and e must be 1-D of one length, got {d.shape} and {e.shape}")
    w = int(min(max(int(window), 1), d.size))
    cd = np.concatenate([[0.0], np.cumsum(d * d)])
    ce = np.concatenate([[0.0], np.cumsum(e * e)])
    num = cd[w:] - cd[:-w]
    den = ce[w:] - ce[:-w]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 10.0 * np.log10(num / den)
    return np.arange(w - 1, d.size), r


def converge_samples(
    samples: np.ndarray, running_db: np.ndarray, tol_db: float = CONVERGE_TOL_DB
) -> int:
    """The first sample after which the running attenuation stays within ``tol_db`` of its
    final value::

        r_f = r(k_last),    converge = min{ k_i : |r(k_j) - r_f| <= tol_db for all j >= i }

    over the points ``(samples[i], running_db[i])`` (``samples`` increasing, e.g. from
    :func:`running_attenuation_db`). A non-finite point counts as outside the tolerance; if
    the final value is not finite, the answer is the last sample."""
    k = np.asarray(samples)
    r = np.asarray(running_db, dtype=np.float64)
    if k.ndim != 1 or k.shape != r.shape or k.size == 0:
        raise ValueError(f"samples and running_db must be 1-D of one length, got {k.shape}")
    final = r[-1]
    if not np.isfinite(final):
        return int(k[-1])
    with np.errstate(invalid="ignore"):
        outside = ~(np.abs(r - final) <= tol_db)
    bad = np.flatnonzero(outside)
    return int(k[0] if bad.size == 0 else k[bad[-1] + 1])


def _uniform(n_bands: int, fs: float) -> list[Band]:
    if n_bands < 1:
        raise ValueError(f"n_bands must be >= 1, got {n_bands}")
    step = fs / (2.0 * n_bands)
    return [(b * step, (b + 1) * step) for b in range(n_bands)]


def band_powers(
    x: ArrayLike, fs: float, bands: int | Sequence[Band], nperseg: int = 4096
) -> NDArray[np.float64]:
    """Power of ``x`` in each band: ``sum_{f in [lo, hi)} S_xx(f) df`` of a Welch PSD.

    ``bands``: a count of uniform bands ``[b fs/(2N), (b+1) fs/(2N))`` or a list of
    ``(lo, hi)`` in Hz. A band with ``hi >= fs/2`` includes the Nyquist bin, so uniform band
    powers sum to the Welch estimate of the total power. The PSD is
    ``scipy.signal.welch(x, fs, window="hann", nperseg=min(nperseg, len(x)))``, computed by
    :class:`WelchAccumulator` (one implementation for whole arrays and chunks).
    """
    acc = WelchAccumulator(fs, nperseg)
    acc.update(_as_signal(x, "x"))
    return acc.band_powers(bands)


def _band_edges(bands: int | Sequence[Band], fs: float) -> list[Band]:
    if isinstance(bands, (int, np.integer)):
        return _uniform(int(bands), fs)
    return [(float(lo), float(hi)) for lo, hi in bands]


def _integrate_bands(
    f: NDArray[np.float64], pxx: NDArray[np.float64], edges: Sequence[Band], fs: float
) -> NDArray[np.float64]:
    """``P_b = df * sum_{lo <= f < hi} pxx(f)`` (``f >= lo`` when ``hi >= fs/2``)."""
    df = f[1] - f[0]
    out = np.empty(len(edges))
    for j, (lo, hi) in enumerate(edges):
        sel = (f >= lo) & (f < hi) if hi < fs / 2 else (f >= lo)
        out[j] = np.sum(pxx[sel]) * df
    return out


def _periodograms(segments: NDArray[np.float64], window: NDArray[np.float64]) -> NDArray:
    """``|FFT(w (x_s - mean x_s))|^2`` of each row ``x_s`` (one-sided bins, unscaled)."""
    x = (segments - segments.mean(axis=-1, keepdims=True)) * window
    spec = scipy.fft.rfft(x, axis=-1)
    return spec.real**2 + spec.imag**2


class WelchAccumulator:
    """Welch PSD of a signal fed in chunks, equal to ``scipy.signal.welch`` of the whole signal.

    Segments of ``L = nperseg`` samples start every ``L - L // 2`` samples (50 % overlap) of the
    concatenated signal, whatever the chunking; each is detrended (mean removed), Hann-windowed
    (``w = scipy.signal.get_window("hann", L)``) and transformed::

        S(f) = c(f) / (K fs sum_t w(t)^2) * sum_s |X_s(f)|^2,
        X_s(f) = sum_t w(t) (x_s(t) - mean x_s) exp(-j 2 pi f t / fs)

    over the ``K`` complete segments; ``c = 2`` except at DC and Nyquist (one-sided density).
    A signal shorter than ``L`` is one segment of its own length (as ``welch`` with
    ``nperseg = len(x)``): up to ``L`` samples are buffered until the length is known.

    Memory: the segment still open (< ``L`` samples) and the sum of periodograms (``L/2 + 1``).
    """

    def __init__(self, fs: float, nperseg: int = 4096) -> None:
        if isinstance(nperseg, bool) or int(nperseg) != nperseg or nperseg < 1:
            raise ValueError(f"nperseg must be a positive integer, got {nperseg!r}")
        if not np.isfinite(fs) or fs <= 0:
            raise ValueError(f"fs must be a finite rate > 0 Hz, got {fs!r}")
        self.fs = float(fs)
        self.nperseg = int(nperseg)
        self._step = self.nperseg - self.nperseg // 2
        self._window = signal.get_window("hann", self.nperseg)
        self._open = np.zeros(0)  # samples from the start of the next segment on
        self._sum = np.zeros(self.nperseg // 2 + 1)
        self._segments = 0
        self._samples = 0

    @property
    def samples(self) -> int:
        """Samples fed so far."""
        return self._samples

    def update(self, x: ArrayLike) -> None:
        """Feed the next chunk (1-D; may be empty or shorter than ``nperseg``)."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 1:
            raise ValueError(f"x must be a 1-D chunk, got shape {x.shape}")
        if x.size == 0:
            return
        self._samples += x.size
        data = np.concatenate([self._open, x])
        L, step = self.nperseg, self._step
        if data.size < L:
            self._open = data
            return
        k = (data.size - L) // step + 1  # complete segments starting at 0, step, ...
        segs = sliding_window_view(data, L)[::step][:k]
        for b in range(0, k, _SEGMENT_BATCH):
            self._sum += _periodograms(segs[b : b + _SEGMENT_BATCH], self._window).sum(axis=0)
        self._segments += k
        self._open = data[k * step :].copy()

    def psd(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(f, pxx)`` as ``scipy.signal.welch(x, fs, window="hann", nperseg=min(L, len(x)))``."""
        if self._samples == 0:
            raise ValueError("WelchAccumulator.psd: no samples were fed")
        if self._segments == 0:  # shorter than nperseg: one segment of the whole signal
            L = self._open.size
            window = signal.get_window("hann", L)
            total, count = _periodograms(self._open[None, :], window)[0], 1
        else:
            L, window, total, count = self.nperseg, self._window, self._sum, self._segments
        pxx = total / count / (self.fs * np.sum(window * window))
        if L % 2:
            pxx[1:] *= 2.0
        else:
            pxx[1:-1] *= 2.0
        return scipy.fft.rfftfreq(L, 1.0 / self.fs), pxx

    def band_powers(self, bands: int | Sequence[Band]) -> NDArray[np.float64]:
        """Band powers of the PSD, as :func:`band_powers`."""
        f, pxx = self.psd()
        return _integrate_bands(f, pxx, _band_edges(bands, self.fs), self.fs)


def band_reduction_db(
    before: ArrayLike,
    after: ArrayLike,
    fs: float,
    bands: int | Sequence[Band],
    nperseg: int = 4096,
) -> NDArray[np.float64]:
    """Per-band power reduction ``10 log10(P_b(before) / P_b(after))`` from Welch band powers."""
    pb = band_powers(before, fs, bands, nperseg)
    pa = band_powers(after, fs, bands, nperseg)
    return 10.0 * np.log10(pb / pa)


def lagged_regressors(z: ArrayLike, n_lags: int) -> NDArray[np.float64]:
    """Columns ``z(k - j)``, j = 0..n_lags-1, zero before the start (shape ``(len(z), n_lags)``)."""
    z = _as_signal(z, "z")
    out = np.zeros((z.size, n_lags))
    for j in range(n_lags):
        out[j:, j] = z[: z.size - j]
    return out


@dataclass(frozen=True)
class LSResult:
    """Least-squares feed-forward optimum.

    ``weights[g]`` are the FIR taps of group g (a region, or an actuator for the full-band
    case); ``reduction_db`` is ``10 log10(sum d^2 / sum (d + X w)^2)`` over the rows solved.
    ``residual`` is the PES ``d + X w`` with the optimum applied, from sample ``skip`` on, where
    the whole signals were given (:func:`structure_optimum`, :func:`fullband_fir_optimum`);
    ``None`` from the streaming evaluation (:class:`RunEvaluator`, :func:`evaluate_run`), which
    never holds a whole-run array.
    """

    weights: list[NDArray[np.float64]]
    residual: NDArray[np.float64] | None
    reduction_db: float


class LeastSquaresAccumulator:
    """``min_w ||d + X w||^2`` from row blocks of ``[X | d]``, by a chunked QR (TSQR).

    Keeps the triangle ``R`` of ``[X | d] = Q R`` (shape ``(p + 1, p + 1)``): each update
    re-factorises ``[R; X_chunk | d_chunk]``, which has the same ``R`` (up to row signs) as the
    rows seen so far. With ``R = [[R11, r], [0, rho]]``::

        w = -R11^+ r,     ||d + X w||^2 = ||R11 w + r||^2 + rho^2,
        reduction_db = 10 log10(sum d^2 / ||d + X w||^2),

    ``R11^+`` by :func:`numpy.linalg.lstsq` with numpy's default cutoff for the whole ``X``
    (singular values below ``eps max(rows, p) s_max`` dropped; ``R11`` has the singular values
    of ``X``). Backward stable, unlike the normal equations ``X^T X w = -X^T d``, which square
    the condition number of lagged narrow-band regressors. Memory ``(p + 1)^2``.
    """

    def __init__(self, n_columns: int) -> None:
        if isinstance(n_columns, bool) or int(n_columns) != n_columns or n_columns < 1:
            raise ValueError(f"n_columns must be a positive integer, got {n_columns!r}")
        self.n_columns = int(n_columns)
        self._r = np.zeros((self.n_columns + 1, self.n_columns + 1))
        self._rows = 0
        self._dd = 0.0

    @property
    def rows(self) -> int:
        """Rows fed so far."""
        return self._rows

    def update(self, x_chunk: ArrayLike, d_chunk: ArrayLike) -> None:
        """Add rows: ``x_chunk`` of shape ``(m, n_columns)``, ``d_chunk`` of shape ``(m,)``."""
        p = self.n_columns
        x = np.asarray(x_chunk, dtype=np.float64)
        d = np.asarray(d_chunk, dtype=np.float64)
        if x.ndim == 1 and p == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[1] != p or d.shape != (x.shape[0],):
            raise ValueError(
                f"need X of shape (m, {p}) and d of shape (m,), got {x.shape} and {d.shape}"
            )
        block = max(p + 1, _BLOCK_ELEMENTS // (p + 1))
        for r0 in range(0, d.size, block):
            xb, db = x[r0 : r0 + block], d[r0 : r0 + block]
            # column-major: LAPACK's QR on a row-major array is about 10x slower (a transpose)
            stacked = np.empty((p + 1 + db.size, p + 1), order="F")
            stacked[: p + 1] = self._r
            stacked[p + 1 :, :p] = xb
            stacked[p + 1 :, p] = db
            self._r = np.linalg.qr(stacked, mode="r")
            self._rows += db.size
            self._dd += float(db @ db)

    def merge(self, other: LeastSquaresAccumulator) -> None:
        """Add the rows another accumulator (same ``n_columns``) has seen."""
        if other.n_columns != self.n_columns:
            raise ValueError(f"cannot merge {other.n_columns} columns into {self.n_columns}")
        if other._rows == 0:
            return
        self._r = np.linalg.qr(np.vstack([self._r, other._r]), mode="r")
        self._rows += other._rows
        self._dd += other._dd

    def solve(self) -> tuple[NDArray[np.float64], float]:
        """``(weights, reduction_db)`` of the rows fed so far."""
        if self._rows == 0:
            raise ValueError("LeastSquaresAccumulator.solve: no rows were fed")
        p = self.n_columns
        r11, r, rho = self._r[:p, :p], self._r[:p, p], self._r[p, p]
        cutoff = np.finfo(np.float64).eps * max(self._rows, p)
        w = np.linalg.lstsq(r11, -r, rcond=cutoff)[0]
        fit = r11 @ w + r
        residual_power = float(fit @ fit + rho * rho)
        return w, float(10.0 * np.log10(self._dd / residual_power))


def _split(w: NDArray[np.float64], sizes: Sequence[int]) -> list[NDArray[np.float64]]:
    return np.split(w, np.cumsum(sizes)[:-1])


def _solve(
    x: NDArray[np.float64], sizes: Sequence[int], d: NDArray[np.float64], skip: int
) -> LSResult:
    """Whole-array optimum (``numpy.linalg.lstsq``) over rows ``skip:``, with the residual."""
    x = x[skip:]
    w = np.linalg.lstsq(x, -d[skip:], rcond=None)[0]
    residual = d[skip:] + x @ w
    return LSResult(_split(w, sizes), residual, power_reduction_db(d[skip:], residual))


def _pair(a: ArrayLike, d: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    a = _as_signal(a, "a")
    d = _as_signal(d, "d")
    if a.size != d.size:
        raise ValueError(f"a and d must have the same length, got {a.size} and {d.size}")
    return a, d


class _LaggedStream:
    """Regressors ``X[k, g L + j] = z_g(k - j)`` (j < L) of filter chains ``z_g = F_g a``.

    Each chain is a list of streaming filters (``.process(chunk)`` carrying state), run from
    sample 0 of the run; the last ``L - 1`` samples of every ``z_g`` are carried to the next
    chunk (zero before sample 0, as :func:`lagged_regressors`).
    """

    def __init__(self, chains: list[list[Any]], n_lags: int) -> None:
        if isinstance(n_lags, bool) or int(n_lags) != n_lags or n_lags < 1:
            raise ValueError(f"the number of taps must be a positive integer, got {n_lags!r}")
        self.chains = chains
        self.n_lags = int(n_lags)
        self._tails = np.zeros((len(chains), self.n_lags - 1))

    @property
    def sizes(self) -> list[int]:
        """Columns per group."""
        return [self.n_lags] * len(self.chains)

    @property
    def n_columns(self) -> int:
        """Columns of ``X``."""
        return self.n_lags * len(self.chains)

    def advance(self, a_chunk: NDArray[np.float64]) -> NDArray[np.float64]:
        """Run the chains over the next chunk; returns ``[tail | z]`` per group for :meth:`rows`."""
        z = np.empty((len(self.chains), a_chunk.size))
        for g, chain in enumerate(self.chains):
            y = a_chunk
            for stage in chain:
                y = stage.process(y)
            z[g] = y
        full = np.concatenate([self._tails, z], axis=1)
        self._tails = full[:, a_chunk.size :].copy()
        return full

    def rows(self, full: NDArray[np.float64], r0: int, r1: int) -> NDArray[np.float64]:
        """Rows ``r0:r1`` (chunk-relative) of ``X`` from :meth:`advance`'s ``full``."""
        view = sliding_window_view(full, self.n_lags, axis=1)  # [g, r, i] = z_g(r + i - L + 1)
        block = view[:, r0:r1, ::-1]  # [g, r, j] = z_g(r - j)
        return block.transpose(1, 0, 2).reshape(r1 - r0, self.n_columns)


def _check_regions(bank: NDArray[np.float64], region_actuator: Sequence[int], n_act: int) -> None:
    if len(region_actuator) != bank.shape[0]:
        raise ValueError(
            f"region_actuator needs one entry per bank row ({bank.shape[0]}), "
            f"got {len(region_actuator)}"
        )
    for i, act in enumerate(region_actuator):
        if not 0 <= act < n_act:
            raise ValueError(f"region_actuator[{i}] = {act} is not an index into actuators")


class _SharedOutput:
    """A streaming simulator shared by several chains: the output for one input chunk is
    computed once (the chains of one chunk pass the same array)."""

    def __init__(self, sim: Any) -> None:
        self.sim = sim
        self._last: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    def process(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        if self._last is None or self._last[0] is not x:  # the input itself is kept: no id reuse
            self._last = (x, self.sim.process(x))
        return self._last[1]


def _actuator_outputs(models: Sequence[lti.DiscreteLTI]) -> list[_SharedOutput]:
    return [_SharedOutput(m.simulator(method="auto")) for m in models]


def _structure_stream(
    bank: NDArray[np.float64],
    region_actuator: Sequence[int],
    models: Sequence[lti.DiscreteLTI],
    n_taps: int,
    shared: list[_SharedOutput] | None = None,
) -> _LaggedStream:
    """Regressors ``(H_i R_act(i) a)(k - j)`` of the structure bound (H_i: FIR bank row i; the
    LTI filters commute, so ``R_act a`` is computed once per actuator, shared with the full-band
    bound's regressors)."""
    _check_regions(bank, region_actuator, len(models))
    shared = shared or _actuator_outputs(models)
    chains = [
        [shared[act], LfilterSimulator(bank[i], [1.0])] for i, act in enumerate(region_actuator)
    ]
    return _LaggedStream(chains, n_taps)


def _fullband_stream(
    models: Sequence[lti.DiscreteLTI], n_taps: int, shared: list[_SharedOutput] | None = None
) -> _LaggedStream:
    """Regressors ``(R_act a)(k - j)`` of the full-band causal FIR bound."""
    shared = shared or _actuator_outputs(models)
    return _LaggedStream([[s] for s in shared], n_taps)


def _batch_optimum(stream: _LaggedStream, a: NDArray, d: NDArray, skip: int) -> LSResult:
    full = stream.advance(a)
    return _solve(stream.rows(full, 0, a.size), stream.sizes, d, skip)


def structure_optimum(
    a: ArrayLike,
    d: ArrayLike,
    bank: ArrayLike,
    region_actuator: Sequence[int],
    actuators: Sequence[Any],
    n_taps: int,
    skip: int = 0,
    *,
    fs: float | None = None,
) -> LSResult:
    """Joint LS optimum of the frequency-separation structure.

    ``u_act = sum_{i: act(i) = act} W_i a_i`` with ``a_i = H_i a`` and ``W_i`` an ``n_taps`` FIR;
    the PES is ``e = d + sum_i R_act(i) W_i H_i a``. Regressor of region i, tap j:
    ``(R_act(i) H_i a)(k - j)`` (LTI filters commute). Solves ``min_w ||e||^2`` over samples
    ``k >= skip`` (use ``skip`` to drop the filters' start-up), filters from zero state at
    ``a[0]``, by ``numpy.linalg.lstsq``; ``residual`` is set.

    bank: (n_regions, L) FIR analysis filters ``H_i``; region_actuator[i]: index into actuators.
    """
    a, d = _pair(a, d)
    bank = np.atleast_2d(np.asarray(bank, dtype=np.float64))
    models = [_model(m, fs) for m in actuators]
    return _batch_optimum(_structure_stream(bank, region_actuator, models, n_taps), a, d, skip)


def fullband_fir_optimum(
    a: ArrayLike,
    d: ArrayLike,
    actuators: Sequence[Any],
    n_taps: int,
    skip: int = 0,
    *,
    fs: float | None = None,
) -> LSResult:
    """Causal full-band FIR optimum: ``u_act = W_act a`` (``n_taps`` each, all actuators jointly).

    ``min_w || d + sum_act sum_j w_act,j (R_act a)(k - j) ||^2`` over ``k >= skip``.
    """
    a, d = _pair(a, d)
    models = [_model(m, fs) for m in actuators]
    return _batch_optimum(_fullband_stream(models, n_taps), a, d, skip)


def fir_response(taps: ArrayLike, freqs: ArrayLike, fs: float) -> NDArray[np.complex128]:
    """``W(e^{j w}) = sum_j taps[j] e^{-j w j}`` at ``freqs`` (Hz)."""
    return ba_response(taps, [1.0], freqs, fs)


def ba_response(b: ArrayLike, a: ArrayLike, freqs: ArrayLike, fs: float) -> NDArray[np.complex128]:
    """``B(z) / A(z)`` (ascending powers of ``z^-1``) at ``z = exp(j 2 pi f / fs)``."""
    z = np.exp(-2j * np.pi * np.asarray(freqs, dtype=np.float64) / fs)
    poly = np.polynomial.polynomial.polyval
    num = poly(z, np.asarray(b, dtype=np.float64))
    den = poly(z, np.asarray(a, dtype=np.float64))
    return num / den


def model_error(
    model_ba: tuple[ArrayLike, ArrayLike], true: Any, band: Band, fs: float, n_points: int = 256
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Relative model error ``|R_hat(f) - R(f)| / |R(f)|`` over a band (Hz).

    ``model_ba``: ``(b, a)`` of ``R_hat`` in ascending powers of ``z^-1``. Frequencies:
    ``n_points`` from ``max(lo, 1 Hz)`` to ``min(hi, 0.999 fs/2)``. Returns
    ``(median, freqs, curve)``.
    """
    lo, hi = band
    f = np.linspace(max(lo, 1.0), min(hi, fs / 2 * 0.999), n_points)
    rh = ba_response(*model_ba, f, fs)
    rt = _model(true, fs).freqresp(f)
    curve = np.abs(rh - rt) / np.abs(rt)
    return float(np.median(curve)), f, curve


@dataclass(frozen=True)
class ControllerError:
    """An FIR controller against a reference FIR over the inner part of a band.

    ``median_relative = median |W - W_ref| / |W_ref|``; ``max_abs_gain_db = max |20 log10
    |W / W_ref||``; ``max_abs_phase_deg = max |angle(W / W_ref)|`` (degrees).
    """

    freqs: NDArray[np.float64]
    median_relative: float
    max_abs_gain_db: float
    max_abs_phase_deg: float


def controller_error(
    taps: ArrayLike,
    reference: ArrayLike,
    band: Band,
    fs: float,
    n_points: int = 128,
    fraction: float = 0.5,
) -> ControllerError:
    """Compare ``W(z) = sum_j taps[j] z^-j`` with the reference FIR ``reference`` over
    ``n_points`` frequencies spanning the inner ``fraction`` of ``band`` (Hz)."""
    lo, hi = band
    mid, half = (lo + hi) / 2, fraction * (hi - lo) / 2
    f = np.linspace(mid - half, mid + half, n_points)
    w = fir_response(taps, f, fs)
    wref = fir_response(reference, f, fs)
    ratio = w / wref
    with np.errstate(divide="ignore"):  # a W still at zero: an infinite gain error, reported
        gain_db = 20 * np.log10(np.abs(ratio))
    return ControllerError(
        f,
        float(np.median(np.abs(w - wref) / np.abs(wref))),
        float(np.max(np.abs(gain_db))),
        float(np.max(np.abs(np.degrees(np.angle(ratio))))),
    )


def ideal_controller_response(
    primary: Any, sensor: Any, actuator: Any, freqs: ArrayLike, fs: float
) -> NDArray[np.complex128]:
    """Ideal (non-causal) feed-forward ``W(f) = -P(f) / (S_D(f) R(f))`` (cancels ``P vib``)."""
    f = np.asarray(freqs, dtype=np.float64)
    p, s, r = (_model(m, fs).freqresp(f) for m in (primary, sensor, actuator))
    return -p / (s * r)


@dataclass(frozen=True)
class RegionEvaluation:
    """One region's figures (see :func:`evaluate_run`)."""

    band_hz: Band
    attenuation_db: float
    model_error_median: float
    controller: ControllerError


@dataclass(frozen=True)
class RunEvaluation:
    """What :func:`evaluate_run` measured.

    ``spectra``: ``(f, S_dd, S_ee)``, the Welch PSDs of ``d`` (without feed-forward) and ``e``
    over the window (``welch_nperseg``, as the band powers).
    """

    window: slice
    total_db: float
    per_band_db: list[float]
    structure: LSResult
    fullband: LSResult
    regions: list[RegionEvaluation] = field(default_factory=list)
    spectra: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None


class _WindowStats:
    """Sums of squares and Welch accumulators of ``d`` and ``e`` over one candidate window."""

    def __init__(self, fs: float, nperseg: int) -> None:
        self.d = WelchAccumulator(fs, nperseg)
        self.e = WelchAccumulator(fs, nperseg)
        self.dd = 0.0
        self.ee = 0.0

    def update(self, d: NDArray[np.float64], e: NDArray[np.float64]) -> None:
        self.d.update(d)
        self.e.update(e)
        self.dd += float(d @ d)
        self.ee += float(e @ e)


class _SegmentedLeastSquares:
    """One :class:`LeastSquaresAccumulator` per row interval ``[p_k, p_{k+1})`` of the run.

    Rows before the first breakpoint are not kept. :meth:`solve_from` merges the intervals from
    a breakpoint on, so every row is factorised once however many candidate starts there are.
    """

    def __init__(self, n_columns: int, breakpoints: Sequence[int]) -> None:
        self.n_columns = n_columns
        self.parts: dict[int, LeastSquaresAccumulator] = {}
        for b in breakpoints:
            self.add(b)

    def add(self, breakpoint: int) -> None:
        """A new candidate start (at or after every row fed so far)."""
        self.parts.setdefault(int(breakpoint), LeastSquaresAccumulator(self.n_columns))

    def prune(self, first: int) -> None:
        """Drop the intervals before ``first`` (no longer a candidate)."""
        self.parts = {b: acc for b, acc in self.parts.items() if b >= first}

    def feed(
        self, stream: _LaggedStream, full: NDArray[np.float64], d: NDArray[np.float64], c0: int
    ) -> None:
        """Rows ``c0 .. c0 + len(d) - 1`` of the run (``full`` from ``stream.advance``)."""
        c1 = c0 + d.size
        starts = sorted(self.parts)
        block = max(1, _BLOCK_ELEMENTS // (self.n_columns + 1))
        for k, b in enumerate(starts):
            end = starts[k + 1] if k + 1 < len(starts) else c1
            r0, r1 = max(b, c0), min(end, c1)
            for b0 in range(r0, r1, block):
                b1 = min(b0 + block, r1)
                self.parts[b].update(stream.rows(full, b0 - c0, b1 - c0), d[b0 - c0 : b1 - c0])

    def solve_from(self, first: int, sizes: Sequence[int]) -> LSResult:
        acc = LeastSquaresAccumulator(self.n_columns)
        for b in sorted(self.parts):
            if b >= first:
                acc.merge(self.parts[b])
        if acc.rows == 0:
            raise ValueError(
                f"no samples for the least-squares bounds from sample {first} on "
                "(run shorter than startup_filters bank lengths?)"
            )
        w, red = acc.solve()
        return LSResult(_split(w, sizes), None, red)


class RunEvaluator:
    """:func:`evaluate_run` in streaming form: feed a run chunk by chunk, memory flat in ``n``.

    ``update(a, d, e, done_at)`` is called for consecutive chunks from sample 0, ``n`` samples
    in all; ``result(done_at, region_models, controller_taps)`` then gives the
    :class:`RunEvaluation` that :func:`evaluate_run` gives for the concatenated signals.

    ``done_at`` (the sample the schedule finished at, negative while unknown) fixes the window
    ``[start, n)`` of :func:`evaluation_window`: ``start = done_at`` if
    ``0 <= done_at < n - schedule_margin``, else ``F = int(fallback_start n)``; the bounds use
    rows ``[s + S, n)`` with ``s = min(start, B)``, ``B = n - min(n, bound_min_samples)``, and
    ``S = startup_filters x bank length``. Until ``done_at`` is known the evaluator accumulates
    every candidate: window statistics from ``F`` (and from ``done_at`` once known), least
    squares from ``min(F, B) + S``, ``B + S`` (and ``min(done_at, B) + S``). Each chunk is
    evaluated when the next one (or :meth:`result`) arrives, so ``done_at`` may be passed with
    the chunk it lies in or with the next one; once given it must not change.

    The bound regressors ``(R_act(i) H_i a)(k - j)`` and ``(R_act a)(k - j)`` come from
    filters run over the whole run from sample 0 (bank rows: :func:`scipy.signal.lfilter` with
    its state; actuators: ``model.simulator("auto")``), with lags carried across chunks.

    Memory: one pending chunk, plus per accumulator ``O(columns^2)`` (least squares) or
    ``O(nperseg)`` (Welch), independent of ``n``.
    """

    def __init__(
        self,
        *,
        fs: float,
        bank: ArrayLike,
        bands: Sequence[Band],
        region_actuator: Sequence[int],
        actuators: Sequence[Any],
        n_taps: int,
        n: int,
        settings: EvaluationSettings | None = None,
    ) -> None:
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"n must be a positive number of samples, got {n!r}")
        self.settings = st = settings or EvaluationSettings()
        self.fs = float(fs)
        self.n = n = int(n)
        self.bank = np.atleast_2d(np.asarray(bank, dtype=np.float64))
        self.bands = [(float(lo), float(hi)) for lo, hi in bands]
        self.region_actuator = [int(x) for x in region_actuator]
        self.models = [_model(m, self.fs) for m in actuators]
        shared = _actuator_outputs(self.models)
        self._structure = _structure_stream(
            self.bank, self.region_actuator, self.models, n_taps, shared
        )
        self._fullband = _fullband_stream(self.models, st.fullband_taps, shared)
        self._skip = st.startup_filters * self.bank.shape[1]
        self._fallback = int(st.fallback_start * n)
        self._tail = n - min(n, st.bound_min_samples)
        self._windows = {self._fallback: _WindowStats(self.fs, st.welch_nperseg)}
        first = [_bound_start(n, self._fallback, st) + self._skip, self._tail + self._skip]
        self._ls_structure = _SegmentedLeastSquares(self._structure.n_columns, first)
        self._ls_fullband = _SegmentedLeastSquares(self._fullband.n_columns, first)
        self._done_at = -1
        self._pos = 0  # samples evaluated
        self._pending: tuple[NDArray[np.float64], ...] | None = None

    @property
    def samples(self) -> int:
        """Samples fed so far."""
        return self._pos + (0 if self._pending is None else self._pending[0].size)

    def update(self, a: ArrayLike, d: ArrayLike, e: ArrayLike, done_at: int = -1) -> None:
        """Feed the next chunk of ``a`` (accelerometer), ``d`` (PES without feed-forward) and
        ``e`` (PES); ``done_at``: the schedule's end, negative while unknown."""
        chunk = tuple(np.array(x, dtype=np.float64) for x in (a, d, e))
        if any(x.ndim != 1 for x in chunk) or len({x.size for x in chunk}) != 1:
            raise ValueError(
                f"a, d, e chunks must be 1-D of one length, got {[x.shape for x in chunk]}"
            )
        if self.samples + chunk[0].size > self.n:
            raise ValueError(f"more than n = {self.n} samples fed")
        self._set_done(done_at)
        self._flush()
        self._pending = chunk

    def result(
        self,
        done_at: int,
        region_models: Sequence[tuple[ArrayLike, ArrayLike]],
        controller_taps: Sequence[ArrayLike],
    ) -> RunEvaluation:
        """The :class:`RunEvaluation` of the run (all ``n`` fed), as :func:`evaluate_run`."""
        if done_at < 0 and self._done_at >= 0:
            raise ValueError(f"done_at = {done_at}, but done_at = {self._done_at} was passed")
        self._set_done(done_at)
        self._flush()
        if self._pos != self.n:
            raise ValueError(f"{self._pos} samples fed, the run has n = {self.n}")
        st, n = self.settings, self.n
        win = evaluation_window(n, self._done_at, st)
        stats = self._windows[win.start]
        total = float(10.0 * np.log10(stats.dd / stats.ee))
        pd, pe = stats.d.band_powers(self.bands), stats.e.band_powers(self.bands)
        per_band = 10.0 * np.log10(pd / pe)
        first = _bound_start(n, win.start, st) + self._skip
        struct = self._ls_structure.solve_from(first, self._structure.sizes)
        full = self._ls_fullband.solve_from(first, self._fullband.sizes)
        regions = []
        for i, band in enumerate(self.bands):
            R = self.models[self.region_actuator[i]]
            med, _, _ = model_error(region_models[i], R, band, self.fs, st.model_points)
            ce = controller_error(
                controller_taps[i],
                struct.weights[i],
                band,
                self.fs,
                st.controller_points,
                st.inner_fraction,
            )
            regions.append(RegionEvaluation(band, float(per_band[i]), med, ce))
        f, s_dd = stats.d.psd()
        spectra = (f, s_dd, stats.e.psd()[1])
        per_band_db = [float(x) for x in per_band]
        return RunEvaluation(win, total, per_band_db, struct, full, regions, spectra)

    def _set_done(self, done_at: int) -> None:
        """Fix the window once ``done_at`` is known; drop the candidates it rules out."""
        done_at = int(done_at)
        if done_at < 0:
            return
        if self._done_at >= 0:
            if done_at != self._done_at:
                raise ValueError(f"done_at changed from {self._done_at} to {done_at}")
            return
        st = self.settings
        if _schedule_window_valid(self.n, done_at, st) and done_at < self._pos:
            raise ValueError(
                f"done_at = {done_at} lies before sample {self._pos}, which was already "
                "evaluated: pass done_at with the chunk it lies in or with the next one"
            )
        self._done_at = done_at
        start = evaluation_window(self.n, done_at, st).start
        stats = self._windows.get(start) or _WindowStats(self.fs, st.welch_nperseg)
        self._windows = {start: stats}
        first = _bound_start(self.n, start, st) + self._skip
        for ls in (self._ls_structure, self._ls_fullband):
            ls.add(first)
            ls.prune(first)

    def _flush(self) -> None:
        """Evaluate the pending chunk."""
        if self._pending is None:
            return
        a, d, e = self._pending
        self._pending = None
        c0, c1 = self._pos, self._pos + a.size
        for start, stats in self._windows.items():
            if c1 > start:
                i = max(start - c0, 0)
                stats.update(d[i:], e[i:])
        self._ls_structure.feed(self._structure, self._structure.advance(a), d, c0)
        self._ls_fullband.feed(self._fullband, self._fullband.advance(a), d, c0)
        self._pos = c1


def evaluate_run(
    *,
    a: ArrayLike,
    d: ArrayLike,
    e: ArrayLike,
    fs: float,
    bank: ArrayLike,
    bands: Sequence[Band],
    region_actuator: Sequence[int],
    actuators: Sequence[Any],
    n_taps: int,
    done_at: int,
    region_models: Sequence[tuple[ArrayLike, ArrayLike]],
    controller_taps: Sequence[ArrayLike],
    settings: EvaluationSettings | None = None,
    chunk: int = EVALUATION_CHUNK,
) -> RunEvaluation:
    """Evaluate a run: PES ``e`` against ``d`` (no feed-forward), bounds from the true models.

    * window: :func:`evaluation_window` of the schedule's end ``done_at``;
    * ``total_db``: ``10 log10(sum d^2 / sum e^2)`` over the window; ``per_band_db``: the
      same per region band from Welch band powers (as :func:`band_reduction_db`);
    * ``structure`` / ``fullband``: the LS optima (regressors of :func:`structure_optimum` with
      ``n_taps`` taps per region; of :func:`fullband_fir_optimum` with
      ``settings.fullband_taps``) over the window, or the last ``bound_min_samples`` if the
      window is shorter, skipping ``startup_filters`` bank lengths; the filters run from
      sample 0 of the run; ``residual`` is ``None``;
    * per region: :func:`model_error` of ``region_models[i]`` (``(b, a)`` of R_hat_i) against
      its actuator's R, and :func:`controller_error` of ``controller_taps[i]`` against the
      structure optimum's W_i*.

    The arrays are fed through :class:`RunEvaluator` in chunks of ``chunk`` samples.
    """
    a = _as_signal(a, "a")
    d = _as_signal(d, "d")
    e = _as_signal(e, "e")
    if not a.size == d.size == e.size:
        raise ValueError(f"a, d, e must have one length, got {a.size}, {d.size}, {e.size}")
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    ev = RunEvaluator(
        fs=fs,
        bank=bank,
        bands=bands,
        region_actuator=region_actuator,
        actuators=actuators,
        n_taps=n_taps,
        n=d.size,
        settings=settings,
    )
    for k in range(0, d.size, chunk):
        ev.update(a[k : k + chunk], d[k : k + chunk], e[k : k + chunk], done_at)
    return ev.result(done_at, region_models, controller_taps)
