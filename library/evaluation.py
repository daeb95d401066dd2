"""Evaluation of feed-forward vibration control against the TRUE models.

All functions take plain ``(num, den)`` transfer functions (coefficients in descending powers of
``z``, equivalently ascending powers of ``z^-1`` when ``len(num) == len(den)``) and signals as 1-D
float arrays. Filtering is ``scipy.signal.lfilter`` (direct form, exact for ``b0 = 0``).

Signal model (the paper's eq. (1), dual-stage form)::

    e(k) = d(k) + sum_act (R_act u_act)(k),      d = P vib + n  (PES without feed-forward)
    a(k) = (S_D vib)(k)                          (accelerometer)

Power reduction is ``10 log10(mean(e_before^2) / mean(e_after^2))`` (positive = less power).
Per-band powers integrate a Welch PSD (Hann window, ``nperseg`` samples, one-sided) over the
uniform bands ``[b fs/(2N), (b+1) fs/(2N))``, b = 0..N-1; this is independent of any analysis
bank, so it measures the PES itself rather than the bank's view of it.

Optima (least squares, lags built with ``lfilter`` and ``numpy.linalg.lstsq``):

* structure optimum: per region i an ``n_q``-tap FIR ``W_i`` on ``a_i = H_i a`` through that
  region's actuator's true ``R``, all regions solved jointly:
  ``min_w || d + sum_i sum_j w_ij (R_act(i) H_i a)(k - j) ||^2``;
* full-band optimum: per actuator an ``L``-tap causal FIR on ``a`` itself:
  ``min_w || d + sum_act sum_j w_act,j (R_act a)(k - j) ||^2``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

TransferFunction = tuple[ArrayLike, ArrayLike]

__all__ = [
    "TransferFunction",
    "power_reduction_db",
    "band_powers",
    "band_reduction_db",
    "lagged_regressors",
    "LSResult",
    "structure_optimum",
    "fullband_fir_optimum",
    "frequency_response",
    "band_edges",
    "inner_band_mask",
    "relative_model_error",
    "ideal_controller_response",
    "ControllerError",
    "controller_error",
]


def _as_tf(tf: TransferFunction, name: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    try:
        num, den = tf
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a (num, den) pair of coefficient arrays") from exc
    num = np.atleast_1d(np.asarray(num, dtype=np.float64))
    den = np.atleast_1d(np.asarray(den, dtype=np.float64))
    if num.ndim != 1 or den.ndim != 1 or den.size == 0 or den[0] == 0.0:
        raise ValueError(f"{name}: num and den must be 1-D with den[0] != 0")
    return num, den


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


def band_edges(n_bands: int, fs: float) -> NDArray[np.float64]:
    """Uniform band edges ``b fs / (2 N)``, b = 0..N (Hz)."""
    if n_bands < 1:
        raise ValueError(f"n_bands must be >= 1, got {n_bands}")
    return np.arange(n_bands + 1) * fs / (2.0 * n_bands)


def band_powers(x: ArrayLike, fs: float, n_bands: int, nperseg: int = 4096) -> NDArray[np.float64]:
    """Power of ``x`` in each uniform band: ``sum_{f in band b} S_xx(f) df`` of a Welch PSD.

    Bins are assigned half-open ``[f_b, f_{b+1})``; the Nyquist bin goes to the last band, so
    the band powers sum to the Welch estimate of the total power.
    """
    x = _as_signal(x, "x")
    f, pxx = signal.welch(x, fs=fs, window="hann", nperseg=min(nperseg, x.size))
    df = f[1] - f[0]
    edges = band_edges(n_bands, fs)
    idx = np.clip(np.searchsorted(edges, f, side="right") - 1, 0, n_bands - 1)
    return np.bincount(idx, weights=pxx * df, minlength=n_bands)


def band_reduction_db(
    before: ArrayLike, after: ArrayLike, fs: float, n_bands: int, nperseg: int = 4096
) -> NDArray[np.float64]:
    """Per-band power reduction ``10 log10(P_b(before) / P_b(after))`` from Welch band powers."""
    pb = band_powers(before, fs, n_bands, nperseg)
    pa = band_powers(after, fs, n_bands, nperseg)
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
    case); ``residual`` is the PES ``d + X w`` with the optimum applied; ``reduction_db`` is
    ``10 log10(mean(d^2) / mean(residual^2))`` over the evaluation samples (after ``skip``).
    """

    weights: list[NDArray[np.float64]]
    residual: NDArray[np.float64]
    reduction_db: float


def _solve(
    columns: list[NDArray[np.float64]], d: NDArray[np.float64], sizes: list[int], skip: int
) -> LSResult:
    x = np.hstack(columns)
    w, *_ = np.linalg.lstsq(x[skip:], -d[skip:], rcond=None)
    residual = d + x @ w
    groups, start = [], 0
    for s in sizes:
        groups.append(w[start : start + s].copy())
        start += s
    red = power_reduction_db(d[skip:], residual[skip:])
    return LSResult(groups, residual, red)


def structure_optimum(
    a: ArrayLike,
    d: ArrayLike,
    bank: ArrayLike,
    region_actuator: Sequence[int],
    actuators: Sequence[TransferFunction],
    n_taps: int,
    skip: int = 0,
) -> LSResult:
    """Joint LS optimum of the frequency-separation structure.

    ``u_act = sum_{i: act(i) = act} W_i a_i`` with ``a_i = H_i a`` and ``W_i`` an ``n_taps`` FIR;
    the PES is ``e = d + sum_i R_act(i) W_i H_i a``. Regressor of region i, tap j:
    ``(R_act(i) H_i a)(k - j)`` (LTI filters commute). Solves ``min_w ||e||^2`` over samples
    ``k >= skip`` (use ``skip`` to drop the filters' start-up).

    bank: (n_regions, L) FIR analysis filters ``H_i``; region_actuator[i]: index into actuators.
    """
    a = _as_signal(a, "a")
    d = _as_signal(d, "d")
    if a.size != d.size:
        raise ValueError(f"a and d must have the same length, got {a.size} and {d.size}")
    bank = np.atleast_2d(np.asarray(bank, dtype=np.float64))
    if len(region_actuator) != bank.shape[0]:
        raise ValueError(
            f"region_actuator needs one entry per bank row ({bank.shape[0]}), "
            f"got {len(region_actuator)}"
        )
    tfs = [_as_tf(tf, f"actuators[{j}]") for j, tf in enumerate(actuators)]
    cols = []
    for i, act in enumerate(region_actuator):
        if not 0 <= act < len(tfs):
            raise ValueError(f"region_actuator[{i}] = {act} is not an index into actuators")
        ai = signal.lfilter(bank[i], [1.0], a)
        zi = signal.lfilter(tfs[act][0], tfs[act][1], ai)
        cols.append(lagged_regressors(zi, n_taps))
    return _solve(cols, d, [n_taps] * bank.shape[0], skip)


def fullband_fir_optimum(
    a: ArrayLike,
    d: ArrayLike,
    actuators: Sequence[TransferFunction],
    n_taps: int,
    skip: int = 0,
) -> LSResult:
    """Causal full-band FIR optimum: ``u_act = W_act a`` (``n_taps`` each, all actuators jointly).

    ``min_w || d + sum_act sum_j w_act,j (R_act a)(k - j) ||^2`` over ``k >= skip``.
    """
    a = _as_signal(a, "a")
    d = _as_signal(d, "d")
    if a.size != d.size:
        raise ValueError(f"a and d must have the same length, got {a.size} and {d.size}")
    cols = []
    for j, tf in enumerate(actuators):
        num, den = _as_tf(tf, f"actuators[{j}]")
        cols.append(lagged_regressors(signal.lfilter(num, den, a), n_taps))
    return _solve(cols, d, [n_taps] * len(cols), skip)


def frequency_response(tf: TransferFunction, freqs: ArrayLike, fs: float) -> NDArray[np.complex128]:
    """``H(e^{j 2 pi f / fs})`` of ``num/den`` (descending powers of z, equal-length aware)."""
    num, den = _as_tf(tf, "tf")
    # freqz treats coefficients as ascending powers of z^-1; pad to equal length so that
    # descending-z and ascending-z^-1 readings coincide.
    n = max(num.size, den.size)
    num = np.concatenate([np.zeros(n - num.size), num])
    den = np.concatenate([np.zeros(n - den.size), den])
    _, h = signal.freqz(num, den, worN=np.asarray(freqs, dtype=np.float64), fs=fs)
    return h


def inner_band_mask(
    freqs: ArrayLike, region: int, n_regions: int, fs: float, fraction: float = 0.5
) -> NDArray[np.bool_]:
    """Frequencies in the inner ``fraction`` of region ``region``'s uniform band."""
    f = np.asarray(freqs, dtype=np.float64)
    lo, hi = band_edges(n_regions, fs)[region : region + 2]
    mid, half = 0.5 * (lo + hi), 0.5 * fraction * (hi - lo)
    return (f >= mid - half) & (f <= mid + half)


def relative_model_error(
    model: TransferFunction,
    true: TransferFunction,
    region: int,
    n_regions: int,
    fs: float,
    n_points: int = 256,
    fraction: float = 1.0,
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Relative model error ``|R_hat(f) - R(f)| / |R(f)|`` over (a fraction of) a region's band.

    Returns ``(median, freqs, curve)``.
    """
    lo, hi = band_edges(n_regions, fs)[region : region + 2]
    mid, half = 0.5 * (lo + hi), 0.5 * fraction * (hi - lo)
    f = np.linspace(max(mid - half, 1e-9), min(mid + half, fs / 2), n_points)
    rh = frequency_response(model, f, fs)
    r = frequency_response(true, f, fs)
    curve = np.abs(rh - r) / np.abs(r)
    return float(np.median(curve)), f, curve


def ideal_controller_response(
    primary: TransferFunction,
    sensor: TransferFunction,
    actuator: TransferFunction,
    freqs: ArrayLike,
    fs: float,
) -> NDArray[np.complex128]:
    """Ideal (non-causal) feed-forward ``W(f) = -P(f) / (S_D(f) R(f))`` (cancels ``P vib``)."""
    p = frequency_response(primary, freqs, fs)
    s = frequency_response(sensor, freqs, fs)
    r = frequency_response(actuator, freqs, fs)
    return -p / (s * r)


@dataclass(frozen=True)
class ControllerError:
    """Gain and phase difference of a controller against a reference over some frequencies.

    ``gain_db = 20 log10 |W / W_ref|``, ``phase_deg = angle(W / W_ref)`` in (-180, 180];
    ``max_abs_gain_db`` / ``max_abs_phase_deg`` are their maxima of absolute value.
    """

    freqs: NDArray[np.float64]
    gain_db: NDArray[np.float64]
    phase_deg: NDArray[np.float64]
    max_abs_gain_db: float
    max_abs_phase_deg: float


def controller_error(
    taps: ArrayLike,
    reference: ArrayLike | NDArray[np.complex128],
    region: int,
    n_regions: int,
    fs: float,
    n_points: int = 128,
    fraction: float = 0.5,
    reference_is_response: bool = False,
    freqs: ArrayLike | None = None,
) -> ControllerError:
    """Compare an FIR controller ``W(z) = sum_j taps[j] z^-j`` with a reference.

    The reference is either FIR taps (e.g. the structure optimum ``W_i*``) or, with
    ``reference_is_response=True``, a complex response sampled at ``freqs`` (e.g.
    :func:`ideal_controller_response`). Default frequencies: ``n_points`` over the inner
    ``fraction`` of region ``region``'s band.
    """
    if freqs is None:
        lo, hi = band_edges(n_regions, fs)[region : region + 2]
        mid, half = 0.5 * (lo + hi), 0.5 * fraction * (hi - lo)
        freqs = np.linspace(mid - half, mid + half, n_points)
    f = np.asarray(freqs, dtype=np.float64)
    taps = np.asarray(taps, dtype=np.float64)
    _, w = signal.freqz(taps, [1.0], worN=f, fs=fs)
    if reference_is_response:
        wref = np.asarray(reference, dtype=np.complex128)
        if wref.shape != f.shape:
            raise ValueError("reference response must be sampled at freqs (same shape)")
    else:
        _, wref = signal.freqz(np.asarray(reference, dtype=np.float64), [1.0], worN=f, fs=fs)
    ratio = w / wref
    gain = 20.0 * np.log10(np.abs(ratio))
    phase = np.degrees(np.angle(ratio))
    return ControllerError(
        f, gain, phase, float(np.max(np.abs(gain))), float(np.max(np.abs(phase)))
    )
