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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from . import lti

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
]

Band = tuple[float, float]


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
    start = done_at if 0 <= done_at < n - st.schedule_margin else int(st.fallback_start * n)
    return slice(start, n)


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
    powers sum to the Welch estimate of the total power.
    """
    x = _as_signal(x, "x")
    edges = _uniform(bands, fs) if isinstance(bands, (int, np.integer)) else list(bands)
    f, pxx = signal.welch(x, fs=fs, window="hann", nperseg=min(nperseg, x.size))
    df = f[1] - f[0]
    out = np.empty(len(edges))
    for j, (lo, hi) in enumerate(edges):
        sel = (f >= lo) & (f < hi) if hi < fs / 2 else (f >= lo)
        out[j] = np.sum(pxx[sel]) * df
    return out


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
    case); ``residual`` is the PES ``d + X w`` with the optimum applied, from sample ``skip``
    on; ``reduction_db`` is ``10 log10(mean(d^2) / mean(residual^2))`` over those samples.
    """

    weights: list[NDArray[np.float64]]
    residual: NDArray[np.float64]
    reduction_db: float


def _solve(columns: list[NDArray[np.float64]], d: NDArray[np.float64], skip: int) -> LSResult:
    x = np.hstack(columns)[skip:]
    w = np.linalg.lstsq(x, -d[skip:], rcond=None)[0]
    residual = d[skip:] + x @ w
    sizes = np.cumsum([c.shape[1] for c in columns])[:-1]
    return LSResult(np.split(w, sizes), residual, power_reduction_db(d[skip:], residual))


def _pair(a: ArrayLike, d: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    a = _as_signal(a, "a")
    d = _as_signal(d, "d")
    if a.size != d.size:
        raise ValueError(f"a and d must have the same length, got {a.size} and {d.size}")
    return a, d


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
    ``k >= skip`` (use ``skip`` to drop the filters' start-up).

    bank: (n_regions, L) FIR analysis filters ``H_i``; region_actuator[i]: index into actuators.
    """
    a, d = _pair(a, d)
    bank = np.atleast_2d(np.asarray(bank, dtype=np.float64))
    if len(region_actuator) != bank.shape[0]:
        raise ValueError(
            f"region_actuator needs one entry per bank row ({bank.shape[0]}), "
            f"got {len(region_actuator)}"
        )
    models = [_model(m, fs) for m in actuators]
    cols = []
    for i, act in enumerate(region_actuator):
        if not 0 <= act < len(models):
            raise ValueError(f"region_actuator[{i}] = {act} is not an index into actuators")
        cols.append(
            lagged_regressors(models[act].simulate(signal.lfilter(bank[i], [1.0], a)), n_taps)
        )
    return _solve(cols, d, skip)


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
    cols = [lagged_regressors(_model(m, fs).simulate(a), n_taps) for m in actuators]
    return _solve(cols, d, skip)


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
    return ControllerError(
        f,
        float(np.median(np.abs(w - wref) / np.abs(wref))),
        float(np.max(np.abs(20 * np.log10(np.abs(ratio))))),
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
    """What :func:`evaluate_run` measured."""

    window: slice
    total_db: float
    per_band_db: list[float]
    structure: LSResult
    fullband: LSResult
    regions: list[RegionEvaluation] = field(default_factory=list)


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
) -> RunEvaluation:
    """Evaluate a run: PES ``e`` against ``d`` (no feed-forward), bounds from the true models.

    * window: :func:`evaluation_window` of the schedule's end ``done_at``;
    * ``total_db``: :func:`power_reduction_db` over the window; ``per_band_db``: the same per
      region band (:func:`band_reduction_db`);
    * ``structure`` / ``fullband``: the LS optima (:func:`structure_optimum` with ``n_taps``
      taps per region; :func:`fullband_fir_optimum` with ``settings.fullband_taps``) over the
      window, or the last ``bound_min_samples`` if the window is shorter, skipping
      ``startup_filters`` bank lengths;
    * per region: :func:`model_error` of ``region_models[i]`` (``(b, a)`` of R_hat_i) against
      its actuator's R, and :func:`controller_error` of ``controller_taps[i]`` against the
      structure optimum's W_i*.
    """
    st = settings or EvaluationSettings()
    a = _as_signal(a, "a")
    d = _as_signal(d, "d")
    e = _as_signal(e, "e")
    n = d.size
    bank = np.atleast_2d(np.asarray(bank, dtype=np.float64))
    models = [_model(m, fs) for m in actuators]
    win = evaluation_window(n, done_at, st)
    total = power_reduction_db(d[win], e[win])
    per_band = band_reduction_db(d[win], e[win], fs, list(bands), st.welch_nperseg)
    m = max(n - win.start, min(n, st.bound_min_samples))
    seg = slice(n - m, n)
    skip = st.startup_filters * bank.shape[1]
    struct = structure_optimum(a[seg], d[seg], bank, region_actuator, models, n_taps, skip)
    full = fullband_fir_optimum(a[seg], d[seg], models, st.fullband_taps, skip)
    regions = []
    for i, band in enumerate(bands):
        R = models[region_actuator[i]]
        med, _, _ = model_error(region_models[i], R, band, fs, st.model_points)
        ce = controller_error(
            controller_taps[i], struct.weights[i], band, fs, st.controller_points, st.inner_fraction
        )
        regions.append(RegionEvaluation(tuple(band), float(per_band[i]), med, ce))
    return RunEvaluation(win, total, [float(x) for x in per_band], struct, full, regions)
