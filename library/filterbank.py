"""Cosine-modulated (pseudo-QMF) filter banks, Creusere-Mitra prototype design, and their figures.

Design (Creusere and Mitra 1995; Lee, Gan and Kuo 2009, eq. 2.35). ``N`` uniform bands, filter
length ``L`` (default ``L = 2 K N`` with overlap factor ``K = 4``):

* prototype ``p``: linear-phase equiripple (Parks-McClellan, :func:`scipy.signal.remez`) lowpass of
  ``L`` taps, desired 1 on ``[0, w_p]`` and 0 on ``[w_s, pi]`` with ``w_s = pi/N``, weights 5 (pass)
  and 1 (stop), default grid density 16 (that of MATLAB ``firpm``);
* the pass edge ``w_p`` minimises the power-complementarity error

      J(w_p) = max_{0 <= j < M} | |P(w_j)|^2 + |P(w_{M-j})|^2 - 1 |,
      w_j = 2 pi j / n_fft,  M = floor(n_fft / (2N)),

  i.e. ``max_w | |P(w)|^2 + |P(pi/N - w)|^2 - 1 |`` over ``[0, pi/N)`` sampled on the bins of an
  ``n_fft``-point DFT (``n_fft = 4096`` for ``N <= 64`` and ``L <= 512``). The mirror point
  ``w_M`` equals ``pi/N`` exactly when ``2N`` divides ``n_fft`` and is the nearest bin below it
  otherwise; this is the discretisation of Creusere and Mitra's published routine (Mitra,
  *Digital Signal Processing*, 2001), and the one that reproduces the authors' 3-, 5- and 7-band
  banks (an exact mirror ``pi/N - w`` moves their taps by about 2.5e-4);
* search: ``J`` on the coarse grid ``w_p = j pi / (64 N)``, j = 1..63, then bounded Brent
  minimisation (:func:`scipy.optimize.minimize_scalar`) between the neighbours of the best point;
* modulation ``h_k(n) = 2 p(n) cos((pi/N)(k + 1/2)(n - (L-1)/2) + (-1)^k pi/4)``, k = 0..N-1,
  synthesis ``f_k(n) = h_k(L-1-n)``.

The bank is not scaled: each ``|H_k|`` has unit pass-band gain and, with decimation by ``N``,
analysis followed by synthesis reproduces the input delayed by ``L-1`` samples and scaled by
``1/N`` (multiply both banks by ``sqrt(N)`` for unit gain).

Quality measures (:func:`bank_report`) are defined in :class:`BankReport`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar
from scipy.signal import remez

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

__all__ = [
    "FilterBankError",
    "BankReport",
    "design_prototype",
    "cosine_modulate",
    "cosine_modulated_bank",
    "synthesis_bank",
    "bank_report",
    "band_edges",
    "plot_bank",
]

_SCAN_POINTS = 64  # coarse grid w_p = j pi / (64 N), j = 1..63
_BRENT_XATOL = 1e-12  # rad/sample
_FAILED_DESIGN_COST = 1e6  # objective value given to a pass edge remez cannot design
_MAX_COMPLEMENTARITY_ERROR = 0.1  # J above this (0.4 dB) means the design failed


class FilterBankError(ValueError):
    """A filter bank was requested or given with an invalid argument; the message names it."""


# ----------------------------------------------------------------------------- argument checks


def _check_int(name: str, value: object, minimum: int, hint: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an int, got {type(value).__name__} {value!r}")
    if value < minimum:
        raise FilterBankError(f"{name} must be >= {minimum}{hint}, got {value}")
    return int(value)


def _check_positive(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise FilterBankError(f"{name} must be finite and > 0, got {value}")
    return value


def _check_weights(weights: object) -> tuple[float, float]:
    if not isinstance(weights, Sequence) or isinstance(weights, str) or len(weights) != 2:
        raise FilterBankError(
            f"weights must be a pair (pass-band weight, stop-band weight), got {weights!r}"
        )
    return (
        _check_positive("weights[0] (pass-band weight)", weights[0]),
        _check_positive("weights[1] (stop-band weight)", weights[1]),
    )


def _check_bank(h: ArrayLike, name: str = "h") -> NDArray[np.float64]:
    arr = np.asarray(h)
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 2:
        raise FilterBankError(
            f"{name} must be a 2-D array (n_bands >= 2, n_taps >= 2), one filter per row, "
            f"got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise FilterBankError(f"{name} must contain only finite values")
    return arr


# ----------------------------------------------------------------------------- design


def _objective_fft_size(n_bands: int, n_taps: int) -> int:
    """DFT size of the power-complementarity grid: 4096, larger only for very large banks."""
    need = max(4096, 64 * n_bands, 8 * n_taps)
    return 1 << (need - 1).bit_length()


def _remez_prototype(
    n_bands: int, n_taps: int, pass_edge: float, weights: tuple[float, float]
) -> NDArray[np.float64]:
    """Equiripple lowpass, bands [0, pass_edge] and [pi/N, pi] in rad/sample."""
    return remez(
        n_taps,
        [0.0, pass_edge, math.pi / n_bands, math.pi],
        [1.0, 0.0],
        weight=list(weights),
        fs=2.0 * math.pi,
    )


def _power_complementarity_error(p: NDArray[np.float64], n_bands: int, n_fft: int) -> float:
    """``max_j | |P(w_j)|^2 + |P(w_{M-j})|^2 - 1 |``, j = 0..M-1, ``M = n_fft // (2N)``."""
    power = np.abs(np.fft.rfft(p, n_fft)) ** 2
    m = n_fft // (2 * n_bands)
    j = np.arange(m)
    return float(np.max(np.abs(power[j] + power[m - j] - 1.0)))


def design_prototype(
    n_bands: int, n_taps: int, *, weights: Sequence[float] = (5.0, 1.0)
) -> tuple[NDArray[np.float64], float]:
    """Creusere-Mitra prototype lowpass ``p`` (``n_taps`` taps) and its pass edge ``w_p`` (rad/s.).

    ``p = remez(L, [0, w_p, pi/N, pi], [1, 0], weights)`` with ``w_p`` minimising the
    power-complementarity error ``J(w_p)`` of the module docstring (coarse scan, then Brent).
    Raises :class:`FilterBankError` when no pass edge gives ``J <= 0.1`` (remez fails for very
    long prototypes, above about ``20 N`` taps, with the stop edge fixed at ``pi/N``).
    """
    n_bands = _check_int("n_bands", n_bands, 2)
    n_taps = _check_int("n_taps", n_taps, 2 * n_bands, " (2 * n_bands)")
    w = _check_weights(weights)
    n_fft = _objective_fft_size(n_bands, n_taps)

    def cost(pass_edge: float) -> float:
        try:
            p = _remez_prototype(n_bands, n_taps, pass_edge, w)
        except ValueError:  # remez failed to converge for this pass edge
            return _FAILED_DESIGN_COST
        return _power_complementarity_error(p, n_bands, n_fft)

    step = math.pi / (_SCAN_POINTS * n_bands)
    grid = step * np.arange(1, _SCAN_POINTS)
    costs = np.array([cost(x) for x in grid])
    best = int(np.argmin(costs))
    if costs[best] >= _FAILED_DESIGN_COST:
        raise FilterBankError(
            f"scipy.signal.remez could not design a prototype of n_taps={n_taps} for "
            f"n_bands={n_bands} with stop edge pi/n_bands; use fewer taps (about 2*4*n_bands)"
        )
    lo = grid[best - 1] if best > 0 else 0.5 * grid[0]
    hi = grid[best + 1] if best + 1 < grid.size else 0.5 * (grid[-1] + math.pi / n_bands)
    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": _BRENT_XATOL})
    pass_edge = float(res.x) if res.fun <= costs[best] else float(grid[best])
    error = min(float(res.fun), float(costs[best]))
    if error > _MAX_COMPLEMENTARITY_ERROR:
        raise FilterBankError(
            f"no usable prototype for n_taps={n_taps}, n_bands={n_bands}: the best power-"
            f"complementarity error is {error:.3g} (> {_MAX_COMPLEMENTARITY_ERROR}) because remez "
            f"cannot reach the attenuation so long a filter implies with stop edge pi/n_bands; "
            f"use n_taps <= about 20 * n_bands (the default is 8 * n_bands)"
        )
    return _remez_prototype(n_bands, n_taps, pass_edge, w), pass_edge


def cosine_modulate(p: ArrayLike, n_bands: int) -> NDArray[np.float64]:
    """Analysis bank ``h_k(n) = 2 p(n) cos((pi/N)(k+1/2)(n-(L-1)/2) + (-1)^k pi/4)``, (N, L)."""
    n_bands = _check_int("n_bands", n_bands, 2)
    p = np.asarray(p, dtype=np.float64)
    if p.ndim != 1 or p.size < 2 or not np.all(np.isfinite(p)):
        raise FilterBankError(f"p must be a finite 1-D prototype of >= 2 taps, got shape {p.shape}")
    n = np.arange(p.size)
    k = np.arange(n_bands)[:, None]
    phase = (math.pi / n_bands) * (k + 0.5) * (n - (p.size - 1) / 2.0) + (-1.0) ** k * math.pi / 4
    return 2.0 * p * np.cos(phase)


def cosine_modulated_bank(
    n_bands: int,
    n_taps: int | None = None,
    *,
    overlap_factor: int = 4,
    weights: Sequence[float] = (5.0, 1.0),
) -> NDArray[np.float64]:
    """Creusere-Mitra cosine-modulated analysis bank ``h_k(n)``, shape ``(n_bands, n_taps)``.

    ``h_k(n) = 2 p(n) cos((pi/N)(k + 1/2)(n - (L-1)/2) + (-1)^k pi/4)`` with the prototype ``p``
    of :func:`design_prototype`; ``n_taps`` defaults to ``L = 2 * overlap_factor * n_bands``
    (``overlap_factor`` is used only then). ``weights`` = (pass-band, stop-band) remez weights.
    """
    n_bands = _check_int("n_bands", n_bands, 2)
    overlap_factor = _check_int("overlap_factor", overlap_factor, 1)
    if n_taps is None:
        n_taps = 2 * overlap_factor * n_bands
    n_taps = _check_int("n_taps", n_taps, 2 * n_bands, " (2 * n_bands)")
    p, _ = design_prototype(n_bands, n_taps, weights=weights)
    return cosine_modulate(p, n_bands)


def synthesis_bank(h: ArrayLike) -> NDArray[np.float64]:
    """Synthesis bank of an analysis bank: ``f_k(n) = h_k(L-1-n)`` (time reversal of each row)."""
    return np.ascontiguousarray(_check_bank(h)[:, ::-1])


# ----------------------------------------------------------------------------- analysis


@dataclass(frozen=True)
class BankReport:
    """Quality of an ``N``-band analysis/synthesis pair decimated by ``N``.

    Frequency responses are sampled at ``w_m = 2 pi m / n_fft``, ``n_fft`` the smallest multiple
    of ``N`` that is ``>= 2 n_grid``. Bands are ``[k pi/N, (k+1) pi/N]`` with centre
    ``c_k = (k + 1/2) pi/N``.

    * ``band_attenuation_db[k] = -20 log10(max_{w in S_k} |H_k(w)| / max_{w in [0,pi]} |H_k(w)|)``
      with the stopband ``S_k = {w in [0, pi] : |w - c_k| >= stop_edge}``; ``stop_edge`` is the
      prototype's stop edge (``pi/N`` for this module's design), so ``S_k`` excludes the band and
      one transition region of width ``stop_edge - pi/(2N)`` on each side of it.
      ``stopband_attenuation_db`` is the worst (smallest) of them.
    * distortion ``T_0(w) = (1/N) sum_k F_k(w) H_k(w)``; ``distortion_gain`` is the mean of
      ``|T_0|`` over ``[0, pi]`` (``1/N`` for an unscaled bank) and ``passband_ripple_db`` its
      peak-to-peak variation ``20 log10(max |T_0| / min |T_0|)`` over ``[0, pi]``. For
      ``f_k(n) = h_k(L-1-n)``, ``T_0(w) = e^{-jw(L-1)} (1/N) sum_k |H_k(w)|^2`` (no phase error).
    * aliasing ``T_l(w) = (1/N) sum_k F_k(w) H_k(w - 2 pi l / N)``, l = 1..N-1 (Vaidyanathan,
      *Multirate Systems and Filter Banks*, eq. 5.4.5); ``aliasing_db = 20 log10(max_{l,w}
      |T_l(w)| / distortion_gain)`` over the whole circle.
    """

    n_bands: int
    n_taps: int
    stop_edge: float
    band_attenuation_db: tuple[float, ...]
    stopband_attenuation_db: float
    distortion_gain: float
    passband_ripple_db: float
    aliasing_db: float


def bank_report(
    h: ArrayLike,
    n_grid: int = 8192,
    *,
    f: ArrayLike | None = None,
    stop_edge: float | None = None,
) -> BankReport:
    """Stopband attenuation, distortion ripple and aliasing of analysis ``h`` / synthesis ``f``.

    ``f`` defaults to :func:`synthesis_bank` of ``h``; ``stop_edge`` (rad/sample) defaults to
    ``pi/N``. See :class:`BankReport` for the equations.
    """
    h = _check_bank(h)
    n_bands, n_taps = h.shape
    n_grid = _check_int("n_grid", n_grid, 16)
    f = synthesis_bank(h) if f is None else _check_bank(f, "f")
    if f.shape[0] != n_bands:
        raise FilterBankError(
            f"f must have one row per band of h ({n_bands} rows), got shape {f.shape}"
        )
    stop_edge = math.pi / n_bands if stop_edge is None else _check_positive("stop_edge", stop_edge)

    n_fft = n_bands * math.ceil(2 * n_grid / n_bands)
    hw = np.fft.fft(h, n_fft, axis=1)
    fw = np.fft.fft(f, n_fft, axis=1)
    w = 2.0 * math.pi * np.arange(n_fft) / n_fft
    half = w <= math.pi
    mag = np.abs(hw[:, half])

    attenuation = []
    for k in range(n_bands):
        stop = np.abs(w[half] - (k + 0.5) * math.pi / n_bands) >= stop_edge
        if not np.any(stop):
            raise FilterBankError(
                f"stop_edge={stop_edge} leaves no stopband for band {k}; "
                f"use stop_edge < {(n_bands - 0.5) * math.pi / n_bands:.6g}"
            )
        attenuation.append(float(-20.0 * np.log10(mag[k, stop].max() / mag[k].max())))

    t0 = np.abs(np.sum(fw * hw, axis=0)) / n_bands
    gain = float(t0[half].mean())
    ripple = float(20.0 * np.log10(t0[half].max() / t0[half].min()))
    shift = n_fft // n_bands
    alias = max(
        float(np.abs(np.sum(fw * np.roll(hw, l * shift, axis=1), axis=0)).max()) / n_bands
        for l in range(1, n_bands)
    )
    with np.errstate(divide="ignore"):
        aliasing_db = float(20.0 * np.log10(alias / gain))

    return BankReport(
        n_bands=n_bands,
        n_taps=n_taps,
        stop_edge=stop_edge,
        band_attenuation_db=tuple(attenuation),
        stopband_attenuation_db=min(attenuation),
        distortion_gain=gain,
        passband_ripple_db=ripple,
        aliasing_db=aliasing_db,
    )


def band_edges(n_bands: int, fs: float) -> NDArray[np.float64]:
    """Uniform band edges in Hz, shape ``(n_bands, 2)``: row k is ``[k fs/(2N), (k+1) fs/(2N)]``."""
    n_bands = _check_int("n_bands", n_bands, 1)
    fs = _check_positive("fs", fs)
    k = np.arange(n_bands, dtype=np.float64)
    return np.column_stack((k, k + 1.0)) * (fs / (2.0 * n_bands))


# ----------------------------------------------------------------------------- figure


def plot_bank(
    h: ArrayLike,
    fs: float,
    ax: Axes | None = None,
    *,
    n_grid: int = 4096,
    floor_db: float = -160.0,
) -> Axes:
    """Draw ``20 log10 |H_k(f)|`` against frequency in Hz (0..fs/2), one line per band.

    Uses an existing ``ax`` or a new :class:`matplotlib.figure.Figure` (no pyplot, so it works
    on any backend, Agg included). Values are clipped below at ``floor_db``. Returns the Axes.
    """
    h = _check_bank(h)
    fs = _check_positive("fs", fs)
    n_grid = _check_int("n_grid", n_grid, 16)
    if not math.isfinite(floor_db):
        raise FilterBankError(f"floor_db must be finite, got {floor_db}")
    if ax is None:
        from matplotlib.figure import Figure

        ax = Figure(figsize=(8.5, 4.0), layout="constrained").add_subplot()
    freq = np.arange(n_grid + 1) * (fs / (2.0 * n_grid))
    mag = np.abs(np.fft.rfft(h, 2 * n_grid, axis=1))
    with np.errstate(divide="ignore"):
        db = np.maximum(20.0 * np.log10(mag), floor_db)
    edges = band_edges(h.shape[0], fs)
    for k, (row, (lo, hi)) in enumerate(zip(db, edges, strict=True)):
        ax.plot(freq, row, label=f"band {k}: {lo:.0f}-{hi:.0f} Hz")
    ax.set_xlim(0.0, fs / 2.0)
    ax.set_ylim(floor_db, max(10.0, float(db.max()) + 10.0))
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("|H_k| (dB)")
    ax.set_title(f"cosine-modulated bank, {h.shape[0]} bands x {h.shape[1]} taps")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    return ax
