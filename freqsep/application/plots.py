"""Figures of a FREQ_SEPA run (matplotlib, Agg; no pyplot state is used).

Each function takes an :class:`~freqsep.application.ExperimentResult` (or the parts it needs) and
returns a :class:`matplotlib.figure.Figure`; :func:`save_all` writes them as PNG files.

Every figure has a title, axis labels with units and a legend that names what each line is in
every panel. The PES is in the run's ``pes_unit`` (``RunConfig.pes_unit``: nm for the built-in
drive, the models' own unit otherwise, "PES units" when unknown); commands are in actuator
units. Axis limits come from finite values only, so a short run (a schedule that did not finish,
controllers still at zero) draws the same figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from scipy import signal

from ..library.filterbank import plot_bank
from .experiment import TRACE_BLOCK

COLORS = {"true": "tab:blue", "est": "tab:red", "opt": "tab:blue", "ideal": "0.45"}


def pes_unit(res) -> str:
    """The PES unit of the run (``RunConfig.pes_unit``, default "PES units")."""
    return str(getattr(res.config, "pes_unit", None) or "PES units")


def _grid(n: int, rows: int = 2) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(max(3.6 * n, 7.5), 6.2), layout="constrained")
    axes = fig.subplots(rows, n, squeeze=False, sharex="col")
    return fig, axes


def _shade(ax, lo: float, hi: float) -> None:
    ax.axvspan(lo, hi, color="0.9", zorder=0)


def _freqs(fs: float) -> np.ndarray:
    return np.linspace(10.0, fs / 2 * 0.999, 2000)


def _db(h: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return 20 * np.log10(np.abs(h))


def _finite_limits(values, pad: float, fallback: tuple[float, float]) -> tuple[float, float]:
    """(min - pad, max + pad) over the finite values, or ``fallback`` if there are none."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v)]
    if not v.size:
        return fallback
    lo, hi = float(v.min()), float(v.max())
    return lo - pad, hi + pad


def _region_title(res, i: int) -> str:
    lo, hi = res.built.edges_hz[i]
    act = res.config.spec.regions[i].actuator
    return f"region {i} ({act}): {lo / 1e3:.2f}-{hi / 1e3:.2f} kHz"


def _legend_below(fig: Figure, handles: list, labels: list[str]) -> None:
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=9)


def _phase(h: np.ndarray) -> np.ndarray:
    """Phase in degrees; NaN (no line) where the response is zero."""
    return np.where(np.abs(h) > 0, np.degrees(np.angle(h)), np.nan)


def _note_zero(ax, text: str) -> None:
    ax.text(
        0.5,
        0.5,
        text,
        ha="center",
        va="center",
        fontsize=8,
        color="tab:red",
        transform=ax.transAxes,
        bbox={"facecolor": "white", "alpha": 0.8, "lw": 0},
    )


def bank_figure(res) -> Figure:
    """|H_i| of every region's analysis filter, with its band shaded in the legend's colour."""
    spec = res.config.spec
    fig = Figure(figsize=(9.5, 4.4), layout="constrained")
    ax = fig.subplots()
    plot_bank(res.built.filters, spec.fs, ax=ax)
    for i, line in enumerate(ax.get_lines()[: len(spec.regions)]):
        line.set_label(_region_title(res, i).replace(": ", ", "))
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", title="H_i")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|H_i| [dB]")
    ax.set_title(
        f"Region analysis filters H_i ({res.built.filters.shape[1]} taps, "
        f"{len(spec.regions)} regions)"
    )
    return fig


def models_figure(res) -> Figure:
    """|R| and angle R of the true actuator path and of each region's R_hat_i (paper Fig. 6)."""
    spec = res.config.spec
    unit = pes_unit(res)
    f = _freqs(spec.fs)
    n = len(spec.regions)
    fig, ax = _grid(n)
    for i, r in enumerate(spec.regions):
        lo, hi = res.built.edges_hz[i]
        rt = spec.actuators[r.actuator].freqresp(f)
        b, a = res.built.identifier(i).model_ba(res.theta_s[i])
        _, rh = signal.freqz(b, a, worN=f, fs=spec.fs)
        for row, fn in ((0, _db), (1, _phase)):
            axx = ax[row, i]
            _shade(axx, lo, hi)
            axx.plot(f, fn(rt), color=COLORS["true"], lw=1.2)
            axx.plot(f, fn(rh), color=COLORS["est"], lw=1.0)
            axx.grid(alpha=0.3)
        ax[0, i].set_title(_region_title(res, i), fontsize=10)
        ax[0, i].set_ylim(*_finite_limits(_db(rt), 10.0, (-60.0, 20.0)))
        if not np.any(np.abs(rh) > 0):
            _note_zero(ax[0, i], f"R_hat_{i} still zero:\nregion {i} not identified yet")
        ax[0, i].set_ylabel(f"|R| [dB re 1 {unit} per {r.actuator} unit]", fontsize=8)
        ax[1, i].set_ylabel("phase [deg]")
        ax[1, i].set_yticks([-180, -90, 0, 90, 180])
        ax[1, i].set_xlabel("frequency [Hz]")
    handles = [
        Line2D([], [], color=COLORS["true"], lw=1.2),
        Line2D([], [], color=COLORS["est"], lw=1.0),
    ]
    _legend_below(
        fig,
        handles,
        ["true R of the region's actuator (named in the panel title)", "identified R_hat_i"],
    )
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
    styles = {
        "ideal": (COLORS["ideal"], "--", "ideal -P/(S_D R)"),
        "opt": (COLORS["opt"], "-", "structure optimum W_i* (least squares, true models)"),
        "est": (COLORS["est"], "-", "adaptive W_i (end of run)"),
    }
    for i, r in enumerate(spec.regions):
        lo, hi = res.built.edges_hz[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            ideal = -P / (S * spec.actuators[r.actuator].freqresp(f))
        curves = [("ideal", ideal)]
        if res.optimum_taps:
            curves.append(("opt", poly(z, res.optimum_taps[i])))
        curves.append(("est", poly(z, res.theta_q[i])))
        for key, h in curves:
            c, ls, _ = styles[key]
            ax[0, i].plot(f, _db(h), color=c, ls=ls, lw=1.1)
            ax[1, i].plot(f, _phase(h), color=c, ls=ls, lw=1.0)
        for row in (0, 1):
            _shade(ax[row, i], lo, hi)
            ax[row, i].grid(alpha=0.3)
            ax[row, i].set_xlim(max(lo - (hi - lo), 0), min(hi + (hi - lo), spec.fs / 2))
        inband = (f >= lo) & (f <= hi)
        mags = np.concatenate([_db(h[inband]) for _, h in curves])
        ax[0, i].set_ylim(*_finite_limits(mags, 15.0, (-60.0, 20.0)))
        ax[0, i].set_title(_region_title(res, i), fontsize=10)
        if not np.any(res.theta_q[i]):
            _note_zero(ax[0, i], f"W_{i} still zero:\nits controller phase not reached")
        ax[0, i].set_ylabel(f"|W| [dB re 1 {r.actuator} unit per accel. unit]", fontsize=8)
        ax[1, i].set_ylabel("phase [deg]")
        ax[1, i].set_yticks([-180, -90, 0, 90, 180])
        ax[1, i].set_xlabel("frequency [Hz]")
    keys = ["ideal", "opt", "est"] if res.optimum_taps else ["ideal", "est"]
    handles = [Line2D([], [], color=styles[k][0], ls=styles[k][1]) for k in keys]
    _legend_below(fig, handles, [styles[k][2] for k in keys])
    fig.suptitle(
        "Feed-forward controllers W_i against the optimum and the ideal (shaded: region band)"
    )
    return fig


def spectra_figure(res) -> Figure:
    """PES power spectral density without and with feed-forward (evaluation window)."""
    spec = res.config.spec
    unit = pes_unit(res)
    fig = Figure(figsize=(9, 4.8), layout="constrained")
    ax = fig.subplots()
    f = res.spectra.get("f")
    start = res.window.start if res.window.stop else None
    if f is None or len(f) < 2:
        ax.text(0.5, 0.5, "not evaluated (no spectra)", ha="center", transform=ax.transAxes)
    else:
        for key, lab, c in (
            ("without", "without feed-forward (d)", "tab:blue"),
            ("with", "with FREQ_SEPA (e)", "tab:red"),
        ):
            with np.errstate(divide="ignore"):
                ax.semilogx(f[1:], 10 * np.log10(res.spectra[key][1:]), color=c, lw=1.0, label=lab)
        ax.set_xlim(f[1], spec.fs / 2)
    for i, (lo, _) in enumerate(res.built.edges_hz):
        if lo > 0:
            ax.axvline(lo, color="0.6", lw=0.8, ls=":", label="region edges" if i == 1 else None)
    att = (res.metrics.get("attenuation_db") or {}).get("total")
    title = "PES power spectral density"
    if att is not None and np.isfinite(att):
        title += f", PES power reduction with FREQ_SEPA: {att:+.2f} dB"
    if start is not None:
        title += f"\n(evaluation window: samples {start:,}-{res.window.stop:,})"
    ax.set_title(title)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"PSD [dB re 1 {unit}^2/Hz]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    return fig


def trace_figure(res) -> Figure:
    """PES RMS over blocks of samples, with the region switches and the supervisors' reverts
    marked."""
    spec = res.config.spec
    unit = pes_unit(res)
    block = TRACE_BLOCK
    rms_d, rms_e = res.trace["without"], res.trace["with"]
    t = (np.arange(rms_d.size) + 0.5) * block / spec.fs
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    ax = fig.subplots()
    ax.plot(t, rms_d, color="tab:blue", lw=0.9, label="without feed-forward (d)")
    ax.plot(t, rms_e, color="tab:red", lw=0.9, label="with FREQ_SEPA (e)")
    positive = np.concatenate([rms_d, rms_e])
    positive = positive[np.isfinite(positive) & (positive > 0)]
    if positive.size:
        ax.set_yscale("log")
        ax.set_ylim(positive.min() / 1.5, positive.max() * 3.0)  # room for the labels on top
    n_reg = len(spec.regions)
    top = ax.get_ylim()[1]
    for i, (start, stop) in enumerate(res.events):
        if start >= 0:
            ax.axvline(start / spec.fs, color="0.5", ls=":", lw=0.8)
        if stop >= 0:
            label = f" R{i} frozen" if i < n_reg else " joint phase done"
            ax.axvline(stop / spec.fs, color="k", ls="--", lw=0.8)
            ax.text(stop / spec.fs, top, label, fontsize=7, va="top", rotation=90)
    reverts = [
        (i, k)
        for i, r in enumerate(res.metrics.get("supervisor", {}).get("regions", []))
        for k in r.get("revert_samples", [])
    ]
    for i, k in reverts:
        ax.axvline(k / spec.fs, color="tab:orange", ls="-", lw=0.8, alpha=0.8)
        ax.text(
            k / spec.fs,
            top,
            f" R{i} reverted",
            fontsize=6,
            va="top",
            rotation=90,
            color="tab:orange",
        )
    if res.window.stop:
        ax.axvspan(res.window.start / spec.fs, res.window.stop / spec.fs, color="0.93", zorder=0)
    ax.set_xlim(0, max(t[-1] + 0.5 * block / spec.fs, 1e-9) if t.size else 1.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"PES RMS [{unit}] per {block:,} samples")
    done = res.metrics.get("schedule", {}).get("done_at", 0)
    status = "" if done is None or done >= 0 else " (the schedule did not finish within the run)"
    ax.set_title(
        f"PES over the run{status}\nshaded: the evaluation window; labels: regions frozen",
        fontsize=10,
    )
    handles, labels = ax.get_legend_handles_labels()
    handles += [
        Line2D([], [], color="0.5", ls=":", lw=0.8),
        Line2D([], [], color="k", ls="--", lw=0.8),
    ]
    labels += ["controller phase starts", "region frozen"]
    if reverts:
        handles.append(Line2D([], [], color="tab:orange", lw=0.8))
        labels.append("supervisor reverted W_i")
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    ax.grid(alpha=0.3, which="both")
    return fig


def _tap_limits(th: np.ndarray, start: int, stop: int) -> tuple[float, float]:
    """y-limits of a tap trajectory: the last 90 % of its adaptation (record indices ``start``,
    where the controller phase began, to ``stop``, where it froze, or the end), then the frozen
    rest; 0.5-99.5 percentiles, padded. The start-up transient (the first 10 % of the
    adaptation) is left out so that it does not flatten the rest."""
    start = max(int(start), 0)
    stop = int(stop) if stop > start else th.shape[0]
    seg = th[start + (stop - start) // 10 :]
    seg = seg[np.all(np.isfinite(seg), axis=1)] if seg.size else seg
    if not seg.size or not np.any(seg):
        return -1.0, 1.0
    lo, hi = (float(x) for x in np.percentile(seg, [0.5, 99.5]))
    pad = max(0.1 * (hi - lo), 1e-3 * max(abs(lo), abs(hi)), 1e-9)
    return lo - pad, hi + pad


def coefficients_figure(res) -> Figure:
    """Trajectories of every region's W_i taps; y-limits from the last 90 % of each."""
    spec = res.config.spec
    n = len(spec.regions)
    fig = Figure(figsize=(max(3.6 * n, 7.5), 3.9), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    n_q = spec.regions[0].n_q
    for i, r in enumerate(spec.regions):
        ax = axes[i]
        th = np.asarray(res.records[res.built.names.probe(f"theta_q{i}")])
        th = th.reshape(th.shape[0], -1)
        t = np.arange(th.shape[0]) * res.built.record_every / spec.fs
        for j in range(th.shape[1]):
            ax.plot(t, th[:, j], lw=0.9, color=f"C{j % 10}")
        start, stop = (int(k) // res.built.record_every for k in res.events[i])
        ax.set_ylim(*_tap_limits(th, start, stop))
        if not np.any(th):
            _note_zero(ax, f"W_{i} still zero:\nits controller phase not reached")
        for start, stop in res.events[i : i + 1]:
            for k, ls in ((start, ":"), (stop, "--")):
                if k >= 0:
                    ax.axvline(k / spec.fs, color="0.4", ls=ls, lw=0.8)
        ax.set_title(f"W_{i} taps: region {i} ({r.actuator})", fontsize=10)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"tap value [{r.actuator} unit per accel. unit]", fontsize=8)
        ax.grid(alpha=0.3)
    handles = [Line2D([], [], color=f"C{j % 10}", lw=1.2) for j in range(n_q)]
    handles += [Line2D([], [], color="0.4", ls=":"), Line2D([], [], color="0.4", ls="--")]
    labels = [f"tap {j}" for j in range(n_q)] + ["controller phase starts", "region frozen"]
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8)
    fig.suptitle(
        "Controller taps theta_Q,i over the run (y-limits: the last 90 % of each adaptation, "
        "after its start-up transient)"
    )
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
