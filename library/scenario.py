"""Vibration scenario of the NOTES bounds: peaked vibration into P and S_D, plus PES noise.

Construction (the one that reproduces every number of NOTES "What is achievable on the paper's
models (measured)" to 0.1-0.2 dB, except the 16-tap structure bound, about 0.5 dB high)::

    w(k)   white Gaussian, unit variance                       (ONE source for all peaks)
    c_p    = B_p w,  B_p(z) = scipy.signal.iirpeak(f_p, Q, fs)  (biquad band-pass, unit peak gain)
    vib    = sum_p c_p / std(c_p)                               (equal power at the vibration)
    a      = S_D vib                                            (accelerometer)
    v_b    = P vib                                              (PES without feed-forward)
    n      = noise_fraction * std(v_b) * w_n,  w_n white, unit variance, independent of w
    d      = v_b + n                                            (measured PES, no feed-forward)

The peak components share one white source, so they are coherent: between two peaks their
band-pass skirts (phase +90 degrees below a resonance, -90 degrees above) partly cancel. With
independent sources per peak (``shared_source=False``) the skirts add in power instead and the
4-tap structure bound drops by about 1 dB (4.4-4.5 dB) and bands 2-3 improve instead of
worsening, which does not match the NOTES.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

__all__ = [
    "ScenarioError",
    "VibrationScenario",
    "BenchmarkScenario",
    "ScenarioSignals",
    "make_signals",
]


class ScenarioError(ValueError):
    """A scenario or one of its inputs is invalid; the message names the parameter."""


@dataclass(frozen=True)
class VibrationScenario:
    """Parameters of the peaked-vibration scenario (see the module docstring for the equations).

    Attributes
    ----------
    peaks_hz:
        Centre frequencies ``f_p`` [Hz] of the band-pass peak filters, each in ``(0, fs/2)``.
    q:
        Quality factor of every peak filter, as :func:`scipy.signal.iirpeak` defines it
        (``Q = f_p / (-3 dB bandwidth)``).
    noise_fraction:
        Measurement-noise level as a ratio of STANDARD DEVIATIONS:
        ``std(n) = noise_fraction * std(v_b)`` (0.01 means noise power 1e-4 of the PES power,
        i.e. -40 dB). White Gaussian, independent of the vibration.
    shared_source:
        True (the NOTES construction): every peak filters the same white source ``w``. False:
        each peak filters its own independent white source.
    """

    peaks_hz: tuple[float, ...] = (2000.0, 7000.0, 13000.0, 18000.0)
    q: float = 20.0
    noise_fraction: float = 0.01
    shared_source: bool = True

    def __post_init__(self) -> None:
        peaks = tuple(self.peaks_hz)
        if len(peaks) == 0:
            raise ScenarioError("peaks_hz must hold at least one frequency [Hz]")
        for f in peaks:
            if isinstance(f, bool) or not isinstance(f, numbers.Real) or not math.isfinite(f):
                raise ScenarioError(f"peaks_hz must hold finite frequencies in Hz, got {f!r}")
            if f <= 0.0:
                raise ScenarioError(f"peaks_hz must be > 0 Hz, got {f}")
        object.__setattr__(self, "peaks_hz", tuple(float(f) for f in peaks))
        if not (isinstance(self.q, numbers.Real) and math.isfinite(self.q) and self.q > 0.0):
            raise ScenarioError(f"q must be a finite quality factor > 0, got {self.q!r}")
        nf = self.noise_fraction
        if not (isinstance(nf, numbers.Real) and math.isfinite(nf) and nf >= 0.0):
            raise ScenarioError(f"noise_fraction must be a finite std ratio >= 0, got {nf!r}")


@dataclass(frozen=True)
class ScenarioSignals:
    """Signals of one scenario realisation, all float64 arrays of shape ``(n,)``.

    ``vib`` vibration, ``a = S_D vib`` accelerometer, ``v_b = P vib`` PES caused by the
    vibration, ``n`` measurement noise, ``d = v_b + n`` PES without feed-forward.
    """

    vib: NDArray[np.float64]
    a: NDArray[np.float64]
    v_b: NDArray[np.float64]
    n: NDArray[np.float64]
    d: NDArray[np.float64]


def _as_filter(model: Any, name: str) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    """``u -> model u`` for objects with ``.simulate(u)`` or ``(b, a)`` lfilter pairs."""
    if hasattr(model, "simulate") and callable(model.simulate):
        return lambda u: np.asarray(model.simulate(u), dtype=np.float64).reshape(-1)
    try:
        b, a = model
        b = np.atleast_1d(np.asarray(b, dtype=np.float64))
        a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"{name} must have a .simulate(u) method or be a (b, a) pair of coefficient arrays "
            f"in ascending powers of z^-1 (scipy.signal.lfilter convention), got {model!r:.80}"
        ) from exc
    if b.ndim != 1 or a.ndim != 1 or a.size == 0 or a[0] == 0.0:
        raise ScenarioError(f"{name}: b and a must be 1-D coefficient arrays with a[0] != 0")
    return lambda u: signal.lfilter(b, a, u)


@dataclass(frozen=True)
class BenchmarkScenario:
    """Vibration and noise of the built-in drive (:func:`freqsep.library.drives.benchmark`).

    ``vib``: :func:`~freqsep.library.drives.vibration.default_vibration`, Gaussian noise
    band-passed to ``band_hz`` and scaled to ``vib_rms`` [rad/s^2]. ``n``: the PES of the
    benchmark's own disturbances (RRO, fan-induced vibration, rotational vibration at the VCM
    input; not seen by the accelerometer) for ``case``, feed-forward off: the benchmark's 1 s
    steady-state window (exactly 120 revolutions, so the RRO stays in phase), repeated as needed.
    Both are multiplied by ``pes_scale`` (1e9: PES in nm, matching a drive scaled the same way).
    """

    vib_rms: float = 30.0
    band_hz: tuple[float, float] = (300.0, 12_000.0)
    case: int = 2
    benchmark_noise: bool = True
    pes_scale: float = 1e9

    def __post_init__(self) -> None:
        if not (isinstance(self.vib_rms, numbers.Real) and self.vib_rms >= 0):
            raise ScenarioError(f"vib_rms must be a level >= 0 rad/s^2, got {self.vib_rms!r}")
        if len(self.band_hz) != 2 or not 0 < self.band_hz[0] < self.band_hz[1]:
            raise ScenarioError(f"band_hz must be [lo, hi] with 0 < lo < hi, got {self.band_hz!r}")


def _benchmark_signals(sc: BenchmarkScenario, P: Any, S_D: Any, n: int, fs: float, seed: int):
    from .drives import benchmark_pes_noise
    from .drives.vibration import default_vibration

    vib = default_vibration(n, fs, seed=seed, rms=sc.vib_rms, band_hz=tuple(sc.band_hz))
    acc = np.asarray(_as_filter(S_D, "S_D")(vib), dtype=np.float64)
    v_b = np.asarray(_as_filter(P, "P")(vib), dtype=np.float64)
    if sc.benchmark_noise:
        period = int(round(fs))  # 1 s = 120 revolutions of 420 sectors at 7200 rpm
        base = benchmark_pes_noise(sc.case)[-period:] * sc.pes_scale
        noise = np.resize(base, n)
    else:
        noise = np.zeros(n)
    return ScenarioSignals(vib=vib, a=acc, v_b=v_b, n=noise, d=v_b + noise)


def make_signals(
    scenario: VibrationScenario | BenchmarkScenario, P: Any, S_D: Any, n: int, fs: float, seed: int
) -> ScenarioSignals:
    """Draw one realisation of ``scenario`` of ``n`` samples at ``fs`` [Hz].

    ``vib = sum_p c_p / std(c_p)`` with ``c_p = iirpeak(f_p, Q, fs)`` applied to the white source
    (shared or per peak), ``a = S_D vib``, ``v_b = P vib``,
    ``n = noise_fraction * std(v_b) * w_n``, ``d = v_b + n``; filters start from zero state.

    P, S_D: shaker-to-PES and shaker-to-accelerometer models, either objects with a
    ``.simulate(u)`` method (e.g. :mod:`freqsep.library.lti` models) or ``(b, a)`` tuples in
    :func:`scipy.signal.lfilter` convention. ``seed`` seeds :func:`numpy.random.default_rng`;
    the draws are, in order, the vibration source(s) then the measurement noise.
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 2:
        raise ScenarioError(f"n must be an int number of samples >= 2, got {n!r}")
    if (
        isinstance(fs, bool)
        or not isinstance(fs, numbers.Real)
        or not (math.isfinite(fs) and fs > 0.0)
    ):
        raise ScenarioError(f"fs must be a finite sample rate > 0 Hz, got {fs!r}")
    for f in getattr(scenario, "peaks_hz", ()):
        if f >= fs / 2.0:
            raise ScenarioError(
                f"peaks_hz entry {f} Hz is not below the Nyquist rate fs/2 = {fs / 2}"
            )
    n = int(n)
    fs = float(fs)
    if isinstance(scenario, BenchmarkScenario):
        return _benchmark_signals(scenario, P, S_D, n, fs, seed)
    p_filter = _as_filter(P, "P")
    s_filter = _as_filter(S_D, "S_D")
    rng = np.random.default_rng(seed)

    vib = np.zeros(n)
    source = rng.standard_normal(n) if scenario.shared_source else None
    for f0 in scenario.peaks_hz:
        b, a = signal.iirpeak(f0, scenario.q, fs=fs)
        x = source if source is not None else rng.standard_normal(n)
        c = signal.lfilter(b, a, x)
        vib += c / np.std(c)

    acc = s_filter(vib)
    v_b = p_filter(vib)
    if acc.shape != (n,) or v_b.shape != (n,):
        raise ScenarioError(
            f"P and S_D must return one output sample per input sample, got shapes "
            f"{v_b.shape} and {acc.shape} for n = {n}"
        )
    noise = scenario.noise_fraction * np.std(v_b) * rng.standard_normal(n)
    return ScenarioSignals(
        vib=vib,
        a=np.ascontiguousarray(acc, dtype=np.float64),
        v_b=np.ascontiguousarray(v_b, dtype=np.float64),
        n=noise,
        d=v_b + noise,
    )
