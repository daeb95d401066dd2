"""Figures of a FREQ_SEPA run (matplotlib, Agg; no pyplot state is used).

Each function takes an :class:`~freqsep.application.ExperimentResult` (or the parts it needs) and
returns a :class:`matplotlib.figure.Figure`; :func:`save_all` writes them as PNG files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy import signal

from ..library.filterbank import plot_bank
from .experiment import TRACE_BLOCK

COLORS = {"true": "tab:blue", "est": "tab:red", "opt": "tab:blue", "ideal": "0.5"}


def _grid(n: int, rows: int = 2) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(3.6 * n, 5.6), layout="constrained")
    axes = fig.subplots(rows, n, squeeze=False, sharex="col")
    return fig, axes


def _shade(ax, lo: float, hi: float) -> None:
    ax.axvspan(lo, hi, color="0.9", zorder=0)


def _freqs(fs: float) -> np.ndarray:
    return np.linspace(10.0, fs / 2 * 0.999, 2000)


def bank_figure(res) -> Figure:
    fig = Figure(figsize=(8, 4.2), layout="constrained")
    ax = fig.subplots()
    plot_bank(res.built.filters, res.config.spec.fs, ax=ax)
    ax.set_title(f"Region analysis filters H_i ({res.built.filters.shape[1]} taps)")
    return fig


def models_figure(res) -> Figure:
    """|R| and angle R of the true actuator path and of each region's R_hat_i (paper Fig. 6)."""
    spec = res.config.spec
    f = _freqs(spec.fs)
    n = len(spec.regions)
    fig, ax = _grid(n)
    for i, r in enumerate(spec.regions):
        lo, hi = res.built.edges_hz[i]
        R = spec.actuators[r.actuator]
        rt = R.freqresp(f)
        b, a = res.built.identifier(i).model_ba(res.theta_s[i])
        _, rh = signal.freqz(b, a, worN=f, fs=spec.fs)
        for row, fn, unit in (
            (0, lambda h: 20 * np.log10(np.abs(h)), "dB"),
            (1, lambda h: np.degrees(np.angle(h)), "deg"),
        ):
            axx = ax[row, i]
            _shade(axx, lo, hi)
            axx.plot(f, fn(rt), color=COLORS["true"], lw=1.2, label=f"R ({r.actuator})")
            axx.plot(f, fn(rh), color=COLORS["est"], lw=1.0, label=f"R_hat_{i}")
            axx.set_ylabel(unit)
            axx.grid(alpha=0.3)
        ax[0, i].set_title(f"region {i}: {lo / 1e3:.2f}-{hi / 1e3:.2f} kHz")
        rng = 20 * np.log10(np.abs(rt))
        ax[0, i].set_ylim(rng.min() - 10, rng.max() + 10)
        ax[1, i].set_xlabel("Hz")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Identified region models R_hat_i against the true R (shaded: region band)")
    return fig


def controllers_figure(res) -> Figure:
    """W_i against the structure optimum W_i* and the ideal -P/(S_D R) (paper Fig. 7)."""
    spec = res.config.spec
    f = _freqs(spec.fs)
    z = np.exp(-2j * np.pi * f / spec.fs)
    poly = np.polynomial.polynomial.polyval
    n = len(spec.regions)
    fig, ax = _grid(n)
    P, S = spec.P.freqresp(f), spec.S_D.freqresp(f)
    for i, r in enumerate(spec.regions):
        lo, hi = res.built.edges_hz[i]
        ideal = -P / (S * spec.actuators[r.actuator].freqresp(f))
        w = poly(z, res.theta_q[i])
        curves = [(ideal, COLORS["ideal"], "--", "ideal -P/(S_D R)")]
        if res.optimum_taps:
            curves.append((poly(z, res.optimum_taps[i]), COLORS["opt"], "-", "optimum W_i*"))
        curves.append((w, COLORS["est"], "-", f"adaptive W_{i}"))
        for h, c, ls, lab in curves:
            with np.errstate(divide="ignore"):
                db = 20 * np.log10(np.abs(h))
            ax[0, i].plot(f, db, color=c, ls=ls, lw=1.1, label=lab)
            ax[1, i].plot(f, np.degrees(np.angle(h)), color=c, ls=ls, lw=1.0)
        for row in (0, 1):
            _shade(ax[row, i], lo, hi)
            ax[row, i].grid(alpha=0.3)
            ax[row, i].set_xlim(max(lo - (hi - lo), 0), min(hi + (hi - lo), spec.fs / 2))
        inband = (f >= lo) & (f <= hi)
        with np.errstate(divide="ignore"):
            mags = 20 * np.log10(np.abs(np.concatenate([c[0][inband] for c in curves[1:]])))
        mags = mags[np.isfinite(mags)]  # a W_i still at zero (schedule not reached) has none
        if mags.size:
            ax[0, i].set_ylim(mags.min() - 15, mags.max() + 15)
        ax[0, i].set_title(f"region {i} ({r.actuator})")
        ax[0, i].set_ylabel("dB")
        ax[1, i].set_ylabel("deg")
        ax[1, i].set_xlabel("Hz")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Feed-forward controllers W_i (shaded: region band)")
    return fig


def spectra_figure(res) -> Figure:
    """PES power spectral density without and with feed-forward (evaluation window)."""
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    f = res.spectra["f"]
    for key, lab, c in (
        ("without", "without feed-forward", "tab:blue"),
        ("with", "with FREQ_SEPA", "tab:red"),
    ):
        ax.semilogx(f[1:], 10 * np.log10(res.spectra[key][1:]), color=c, lw=1.0, label=lab)
    for lo, _ in res.built.edges_hz[1:]:
        ax.axvline(lo, color="0.6", lw=0.8, ls=":")
    att = res.metrics.get("attenuation_db", {}).get("total")
    title = "PES spectrum" + (f": {att:.2f} dB less power" if att is not None else "")
    ax.set_title(title)
    ax.set_xlabel("Hz")
    ax.set_ylabel("PSD [dB re unit^2/Hz]")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return fig


def trace_figure(res) -> Figure:
    """PES RMS over blocks of samples, with the region switches marked."""
    spec = res.config.spec
    block = TRACE_BLOCK
    rms_d, rms_e = res.trace["without"], res.trace["with"]
    t = (np.arange(rms_d.size) + 0.5) * block / spec.fs
    fig = Figure(figsize=(9, 4.2), layout="constrained")
    ax = fig.subplots()
    ax.plot(t, rms_d, color="tab:blue", lw=0.9, label="without feed-forward")
    ax.plot(t, rms_e, color="tab:red", lw=0.9, label="with FREQ_SEPA")
    n_reg = len(spec.regions)
    for i, (start, stop) in enumerate(res.events):
        if start >= 0:
            ax.axvline(start / spec.fs, color="0.5", ls=":", lw=0.8)
        if stop >= 0:
            label = f" R{i} frozen" if i < n_reg else " joint phase done"
            ax.axvline(stop / spec.fs, color="k", ls="--", lw=0.8)
            ax.text(stop / spec.fs, ax.get_ylim()[1], label, fontsize=7, va="top")
    ax.set_yscale("log")
    ax.set_xlabel("s")
    ax.set_ylabel(f"PES RMS over {block} samples")
    ax.set_title("PES trace (dotted: controller phase starts, dashed: region frozen)")
    ax.legend(loc="lower left")
    ax.grid(alpha=0.3)
    return fig


def coefficients_figure(res) -> Figure:
    """Trajectories of every region's W_i taps."""
    spec = res.config.spec
    n = len(spec.regions)
    fig = Figure(figsize=(3.6 * n, 3.4), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for i in range(n):
        th = res.records[res.built.names.probe(f"theta_q{i}")]
        t = np.arange(th.shape[0]) * spec.record_every / spec.fs
        axes[i].plot(t, th, lw=0.9)
        axes[i].set_title(f"theta_Q{i}")
        axes[i].set_xlabel("s")
        axes[i].grid(alpha=0.3)
    return fig


FIGURES = {
    "bank.png": bank_figure,
    "models.png": models_figure,
    "controllers.png": controllers_figure,
    "pes_spectra.png": spectra_figure,
    "pes_trace.png": trace_figure,
    "coefficients.png": coefficients_figure,
}


def save_all(res, out_dir: str | Path, dpi: int = 110) -> list[Path]:
    """Write every figure of :data:`FIGURES` into ``out_dir``; return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, make in FIGURES.items():
        fig = make(res)
        path = out / name
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths
