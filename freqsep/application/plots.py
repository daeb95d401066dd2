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

import gc
import math
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
from matplotlib import cbook, rcParams
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.lines import Line2D
from matplotlib.ticker import FixedLocator, LogFormatterSciNotation, NullLocator
from scipy import signal

from ..library.filterbank import plot_bank
from .experiment import TRACE_BLOCK

COLORS = {"true": "tab:blue", "est": "tab:red", "opt": "tab:blue", "ideal": "0.45"}


def pes_unit(res) -> str:
    """The PES unit of the run (``RunConfig.pes_unit``, default "PES units")."""
    return str(getattr(res.config, "pes_unit", None) or "PES units")


DPI = 110
"""Resolution of the PNG files; the figures are made at it, so text is measured as drawn."""

# -- layout ----------------------------------------------------------------------------------
# Margins are computed, not searched for: a layout engine ("constrained") draws every figure
# once more and measures every tick label several times, which took about half of the time to
# write the figures. Here the texts round the panels (tick labels from the axes' locators and
# formatters, axis labels, titles, legends) are measured once and the panel grid is placed in
# inches with ``subplots_adjust``, so the layout holds for any figure size and any number of
# regions. The axis labels and titles are then placed at the measured positions, which spares
# the draw measuring the tick labels again to place them.

_PT = 1 / 72  # inch per point
_EDGE = 0.06  # blank edge round a figure [in]
_GAP = 0.1  # between the decorations of neighbouring panels [in]
_OFFSET_PAD = 3.0  # [pt] of matplotlib's offset text ("1e-5") above a y axis


@lru_cache(maxsize=8)
def _scratch_renderer(dpi: float) -> RendererAgg:
    return RendererAgg(1, 1, dpi)


@lru_cache(maxsize=4096)
def _metrics(text: str, prop: FontProperties, dpi: float) -> tuple[float, float, float]:
    """(width, height, descent) in pixels of ``text`` in the font ``prop``."""
    return _scratch_renderer(dpi).get_text_width_height_descent(
        text, prop, ismath=cbook.is_math_text(text)
    )


def _line_size(text: str, size, dpi: float) -> tuple[float, float]:
    """(width, height) in inches of one line of ``text`` at ``size`` (points or a name like
    "medium") in the default font, as matplotlib lays it out (at least as high as "lp")."""
    prop = FontProperties(size=size)  # the default family: a key of the cache
    w, h, d = _metrics(text, prop, dpi)
    _, h_lp, d_lp = _metrics("lp", prop, dpi)
    return w / dpi, (max(h - d, h_lp - d_lp) + max(d, d_lp)) / dpi


def _box(r: RendererAgg, artist) -> tuple[float, float]:
    """(width, height) in inches of a text or legend, (0, 0) if there is none."""
    if artist is None or not artist.get_visible():
        return 0.0, 0.0
    if hasattr(artist, "get_text") and not artist.get_text():
        return 0.0, 0.0
    bb = artist.get_window_extent(r)
    return bb.width / r.dpi, bb.height / r.dpi


def _tick_labels(axis, dpi: float) -> tuple[list[tuple[float, float, float]], str]:
    """The tick labels ``axis`` will draw, as (position as a fraction of the axis, width,
    height) in inches, and its offset text (the formatter's, e.g. "1e-5"; "" if none)."""
    lo, hi = sorted(axis.get_view_interval())
    scale = axis.get_transform()
    a, b = scale.transform([lo, hi])
    size = rcParams[f"{axis.axis_name}tick.labelsize"]
    out, offset = [], ""
    for minor, fmt in ((False, axis.get_major_formatter()), (True, axis.get_minor_formatter())):
        locs = np.asarray(axis.get_minorticklocs() if minor else axis.get_majorticklocs())
        if not locs.size or not np.isfinite(b - a) or b == a:
            continue
        labels = fmt.format_ticks(locs)  # all of the locator's, as the draw formats them
        if not minor and hasattr(fmt, "get_offset"):
            offset = fmt.get_offset()
        with np.errstate(all="ignore"):
            frac = (scale.transform(locs.astype(float)) - a) / (b - a)
        for f, text in zip(frac, labels, strict=True):
            if text and np.isfinite(f) and -1e-9 <= f <= 1 + 1e-9:
                out.append((float(f), *_line_size(text, size, dpi)))
    return out, offset


def _fix_ticks(axis) -> None:
    """Fix the ticks of ``axis`` to those its locators put in view now: the draw then makes
    no tick objects for the locators' positions beyond the ends (a third of them)."""
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-9 * (hi - lo)
    for minor in (False, True):
        locator = axis.get_minor_locator() if minor else axis.get_major_locator()
        if isinstance(locator, FixedLocator | NullLocator):
            continue
        locs = np.asarray(locator(), dtype=float)
        fixed = FixedLocator(locs[(locs >= lo - tol) & (locs <= hi + tol)])
        if minor:
            axis.set_minor_locator(fixed)
        else:
            axis.set_major_locator(fixed)


_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


class _LogFormatterText(LogFormatterSciNotation):
    """The labels of :class:`~matplotlib.ticker.LogFormatterSciNotation` (10², 2 × 10⁰) in
    plain text with Unicode superscripts: they look the same and do not start matplotlib's
    mathtext parser (a fifth of a second in a fresh process). Any other label is left as it
    is."""

    def __call__(self, x, pos=None):
        label = super().__call__(x, pos)
        found = re.fullmatch(r"\$\\mathdefault\{(.*)\}\$", label)
        if found is None:
            return label
        text = re.sub(r"\^\{(-?\d+)\}", lambda m: m[1].translate(_SUPERSCRIPT), found[1])
        text = text.replace("\\times", "\u2005×\u2005").replace("-", "\N{MINUS SIGN}")
        return label if any(c in text for c in "\\{}^$") else text


def _text_log_labels(axis) -> None:
    """Plain text labels (:class:`_LogFormatterText`) on a log ``axis`` with the default ones."""
    for minor in (False, True):
        fmt = axis.get_minor_formatter() if minor else axis.get_major_formatter()
        if type(fmt) is not LogFormatterSciNotation:
            continue
        text = _LogFormatterText(
            axis.get_transform().base,
            labelOnlyBase=fmt.labelOnlyBase,
            minor_thresholds=fmt.minor_thresholds,
        )
        if minor:
            axis.set_minor_formatter(text)
        else:
            axis.set_major_formatter(text)


def _wrap(r: RendererAgg, text, width: float) -> None:
    """Break ``text`` (a Text) into lines at spaces until each is at most ``width`` inches."""
    if text is None:
        return
    for _ in range(3):
        if _box(r, text)[0] <= width:
            return
        lines = text.get_text().split("\n")
        k = max(range(len(lines)), key=lambda j: len(lines[j]))
        spaces = [m for m, c in enumerate(lines[k]) if c == " "]
        if not spaces:
            return
        cut = min(spaces, key=lambda m: abs(m - len(lines[k]) / 2))  # nearest the middle
        lines[k : k + 1] = [lines[k][:cut], lines[k][cut + 1 :]]
        text.set_text("\n".join(lines))


def _legend_below(r: RendererAgg, fig: Figure, handles: list, labels: list[str], fontsize):
    """A figure legend under the panels, in one row if it fits in the figure's width, else in
    fewer columns (placed by :func:`_place`)."""
    width = float(fig.get_size_inches()[0]) - 2 * _EDGE
    ncols = len(labels)
    while True:
        leg = fig.legend(
            handles,
            labels,
            loc="lower center",
            ncols=ncols,
            fontsize=fontsize,
            bbox_to_anchor=(0.5, 0.0),
            borderaxespad=0.0,
        )
        if ncols == 1 or _box(r, leg)[0] <= width:
            return leg
        leg.remove()
        ncols = math.ceil(ncols / 2)


def _title(ax, text: str, **kwargs) -> None:
    """``ax.set_title`` at a fixed height (``y=1``; :func:`_place` lifts it above an offset
    text): matplotlib's automatic title placement measures the tick labels once more."""
    ax.set_title(text, y=1.0, **kwargs)


def _place(fig: Figure, axes, *, suptitle=None, below=None, right=None) -> None:
    """Place the panels ``axes`` (rows x columns; only the last row has x tick labels) so that
    every decoration fits: ``suptitle`` (a Text) above them, a figure legend under them
    (``below``: handles, labels and font size) and the legend ``right`` (of the last column,
    anchored outside its upper right corner) on the right.

    The ticks are fixed to those the panels get at their place (fixed locators: the figure is
    for a file, not for zooming); log axes get plain text labels (:class:`_LogFormatterText`).
    The figure gets an Agg canvas: ``savefig`` to PNG at the figure's dpi draws with the
    renderer that measured the texts here, so they are not measured again."""
    axes = np.atleast_2d(np.asarray(axes, dtype=object))
    for ax in axes.flat:
        _text_log_labels(ax.xaxis)
        _text_log_labels(ax.yaxis)
    rows, cols = axes.shape
    W, H = (float(v) for v in fig.get_size_inches())
    r = FigureCanvasAgg(fig).get_renderer()
    dpi = float(fig.dpi)
    _wrap(r, suptitle, W - 2 * _EDGE)
    if below is not None:
        below = _legend_below(r, fig, *below)
    sup_h = _box(r, suptitle)[1]
    below_h = _box(r, below)[1]
    right_w = 0.0
    if right is not None:
        right_w = _box(r, right)[0] + right.borderaxespad * right.prop.get_size_in_points() * _PT
    xtick = (rcParams["xtick.major.size"] + rcParams["xtick.major.pad"]) * _PT
    ytick = (rcParams["ytick.major.size"] + rcParams["ytick.major.pad"]) * _PT
    labelpad, titlepad = rcParams["axes.labelpad"] * _PT, rcParams["axes.titlepad"] * _PT
    ysize = rcParams["ytick.labelsize"]
    for step in range(2):  # the ticks depend on the panel size: measure again once placed
        if step:
            for ax in axes.flat:
                _fix_ticks(ax.xaxis)
                _fix_ticks(ax.yaxis)
        left, over_l, over_r = np.zeros(cols), np.zeros(cols), np.zeros(cols)
        top, bottom = np.zeros(rows), np.zeros(rows)
        ylab, xlab, lift = {}, {}, {}
        for (i, j), ax in np.ndenumerate(axes):
            y_labels, offset = _tick_labels(ax.yaxis, dpi)
            ylab[i, j] = ytick + max(w for _, w, _ in y_labels) if y_labels else 0.0
            ylabel_w = _box(r, ax.yaxis.label)[0]
            left[j] = max(left[j], ylab[i, j] + (labelpad + ylabel_w if ylabel_w else 0.0))
            lift[i, j] = _OFFSET_PAD * _PT + _line_size(offset, ysize, dpi)[1] if offset else 0.0
            title_h = _box(r, ax.title)[1]
            top[i] = max(top[i], lift[i, j] + (title_h + titlepad if title_h else 0.0))
            if i < rows - 1:
                continue
            x_labels, _ = _tick_labels(ax.xaxis, dpi)
            panel_w = ax.get_position().width * W
            for frac, w, _ in x_labels:
                over_l[j] = max(over_l[j], w / 2 - frac * panel_w)
                over_r[j] = max(over_r[j], w / 2 - (1 - frac) * panel_w)
            xlab[i, j] = xtick + max(h for _, _, h in x_labels) if x_labels else 0.0
            xlabel_h = _box(r, ax.xaxis.label)[1]
            bottom[i] = max(bottom[i], xlab[i, j] + (labelpad + xlabel_h if xlabel_h else 0.0))
        lm = _EDGE + max(left[0], over_l[0])
        rm = _EDGE + max(over_r[-1], right_w)
        gap_w = max((over_r[j - 1] + left[j] for j in range(1, cols)), default=0.0) + _GAP
        tm = _EDGE + (sup_h + _GAP if sup_h else 0.0) + top[0]
        gap_h = max((bottom[i - 1] + top[i] for i in range(1, rows)), default=0.0) + _GAP
        bm = _EDGE + (below_h + _GAP if below_h else 0.0) + bottom[-1]
        share = 0.01 if right is not None else 0.0  # the legend is anchored at x = 1.01
        axw = (W - lm - rm - (cols - 1) * gap_w) / (cols + share)
        axh = (H - tm - bm - (rows - 1) * gap_h) / rows
        fig.subplots_adjust(
            left=lm / W,
            right=1 - (rm + share * axw) / W,
            bottom=bm / H,
            top=1 - tm / H,
            wspace=gap_w / axw,
            hspace=gap_h / axh,
        )
    for (i, j), ax in np.ndenumerate(axes):  # where matplotlib would put them, measured
        if ax.get_ylabel():
            ax.yaxis.set_label_coords(-(ylab[i, j] + labelpad) / axw, 0.5)
        if ax.get_xlabel() and (i, j) in xlab:
            ax.xaxis.set_label_coords(0.5, -(xlab[i, j] + labelpad) / axh)
        if lift[i, j]:
            ax.title.set_y(1.0 + lift[i, j] / axh)
    if suptitle is not None:
        suptitle.set_y(1 - _EDGE / H)
    if below is not None:
        below.set_bbox_to_anchor((0.5, _EDGE / H), transform=fig.transFigure)


def _grid(n: int, rows: int = 2) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(max(3.6 * n, 7.5), 6.2), dpi=DPI)
    axes = fig.subplots(rows, n, squeeze=False, sharex="col")
    return fig, axes


def _response(responses: dict | None, system, f: np.ndarray) -> np.ndarray:
    """``system.freqresp(f)``, computed once per system for the figures sharing ``responses``
    (the true models' responses are most of the time of the model and controller figures)."""
    if responses is None:
        return system.freqresp(f)
    key = (id(system), f.size, float(f[0]), float(f[-1]))
    hit = responses.get(key)
    if hit is None or hit[0] is not system:
        hit = responses[key] = (system, system.freqresp(f))
    return hit[1]


def _shade(ax, lo: float, hi: float) -> None:
    ax.axvspan(lo, hi, color="0.9", zorder=0)


def _freqs(fs: float) -> np.ndarray:
    return np.linspace(10.0, fs / 2 * 0.999, 2000)


_MAX_POINTS = 4000
"""Points drawn of a long trajectory (:func:`_envelope`): about ten per pixel of a panel."""


def _envelope(x: np.ndarray, y: np.ndarray, max_points: int = _MAX_POINTS):
    """``(x, y)`` (``x`` increasing) thinned to the smallest and the largest ``y`` of each of
    ``max_points / 2`` equal runs of samples, in their order, with the first and last point:
    the same line at the resolution of a PNG (every peak is kept), at a fraction of the cost of
    drawing all the samples. Returned unchanged if short or not all finite."""
    n = y.size
    k = -(-n // (max_points // 2))  # samples per run
    if n <= max_points or k < 2 or not np.all(np.isfinite(y)):
        return x, y
    runs = y[: n // k * k].reshape(-1, k)
    start = np.arange(runs.shape[0]) * k
    keep = np.concatenate(
        [[0, n - 1], start + runs.argmin(axis=1), start + runs.argmax(axis=1)]
        + [np.arange(n // k * k, n)]
    )
    keep = np.unique(keep)
    return x[keep], y[keep]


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
    fig = Figure(figsize=(9.5, 4.4), dpi=DPI)
    ax = fig.subplots()
    plot_bank(res.built.filters, spec.fs, ax=ax)
    for i, line in enumerate(ax.get_lines()[: len(spec.regions)]):
        line.set_label(_region_title(res, i).replace(": ", ", "))
    leg = ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", title="H_i")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|H_i| [dB]")
    _title(
        ax,
        f"Region analysis filters H_i ({res.built.filters.shape[1]} taps, "
        f"{len(spec.regions)} regions)",
    )
    _place(fig, ax, right=leg)
    return fig


def models_figure(res, responses: dict | None = None) -> Figure:
    """|R| and angle R of the true actuator path and of each region's R_hat_i (paper Fig. 6).

    ``responses``: true models' frequency responses shared with other figures (a dict)."""
    spec = res.config.spec
    unit = pes_unit(res)
    f = _freqs(spec.fs)
    n = len(spec.regions)
    fig, ax = _grid(n)
    responses = {} if responses is None else responses
    for i, r in enumerate(spec.regions):
        lo, hi = res.built.edges_hz[i]
        rt = _response(responses, spec.actuators[r.actuator], f)
        b, a = res.built.identifier(i).model_ba(res.theta_s[i])
        _, rh = signal.freqz(b, a, worN=f, fs=spec.fs)
        for row, fn in ((0, _db), (1, _phase)):
            axx = ax[row, i]
            _shade(axx, lo, hi)
            axx.plot(f, fn(rt), color=COLORS["true"], lw=1.2)
            axx.plot(f, fn(rh), color=COLORS["est"], lw=1.0)
            axx.grid(alpha=0.3)
        _title(ax[0, i], _region_title(res, i), fontsize=10)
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
    labels = ["true R of the region's actuator (named in the panel title)", "identified R_hat_i"]
    sup = fig.suptitle("Identified region models R_hat_i against the true R (shaded: region band)")
    _place(fig, ax, suptitle=sup, below=(handles, labels, 9))
    return fig


def controllers_figure(res, responses: dict | None = None) -> Figure:
    """W_i against the structure optimum W_i* and the ideal -P/(S_D R) (paper Fig. 7).

    ``responses``: true models' frequency responses shared with other figures (a dict)."""
    spec = res.config.spec
    f = _freqs(spec.fs)
    z = np.exp(-2j * np.pi * f / spec.fs)
    poly = np.polynomial.polynomial.polyval
    n = len(spec.regions)
    fig, ax = _grid(n)
    responses = {} if responses is None else responses
    P, S = _response(responses, spec.P, f), _response(responses, spec.S_D, f)
    styles = {
        "ideal": (COLORS["ideal"], "--", "ideal -P/(S_D R)"),
        "opt": (COLORS["opt"], "-", "structure optimum W_i* (least squares, true models)"),
        "est": (COLORS["est"], "-", "adaptive W_i (end of run)"),
    }
    for i, r in enumerate(spec.regions):
        lo, hi = res.built.edges_hz[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            ideal = -P / (S * _response(responses, spec.actuators[r.actuator], f))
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
        _title(ax[0, i], _region_title(res, i), fontsize=10)
        if not np.any(res.theta_q[i]):
            _note_zero(ax[0, i], f"W_{i} still zero:\nits controller phase not reached")
        ax[0, i].set_ylabel(f"|W| [dB re 1 {r.actuator} unit per accel. unit]", fontsize=8)
        ax[1, i].set_ylabel("phase [deg]")
        ax[1, i].set_yticks([-180, -90, 0, 90, 180])
        ax[1, i].set_xlabel("frequency [Hz]")
    keys = ["ideal", "opt", "est"] if res.optimum_taps else ["ideal", "est"]
    handles = [Line2D([], [], color=styles[k][0], ls=styles[k][1]) for k in keys]
    sup = fig.suptitle(
        "Feed-forward controllers W_i against the optimum and the ideal (shaded: region band)"
    )
    _place(fig, ax, suptitle=sup, below=(handles, [styles[k][2] for k in keys], 9))
    return fig


def spectra_figure(res) -> Figure:
    """PES power spectral density without and with feed-forward (evaluation window)."""
    spec = res.config.spec
    unit = pes_unit(res)
    fig = Figure(figsize=(9, 4.8), dpi=DPI)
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
    _title(ax, title)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"PSD [dB re 1 {unit}^2/Hz]")
    ax.grid(alpha=0.3, which="both")
    leg = ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    _place(fig, ax, right=leg)
    return fig


def trace_figure(res) -> Figure:
    """PES RMS over blocks of samples, with the region switches and the supervisors' reverts
    marked."""
    spec = res.config.spec
    unit = pes_unit(res)
    block = TRACE_BLOCK
    rms_d, rms_e = res.trace["without"], res.trace["with"]
    t = (np.arange(rms_d.size) + 0.5) * block / spec.fs
    fig = Figure(figsize=(10, 4.6), dpi=DPI)
    ax = fig.subplots()
    ax.plot(t, rms_d, color="tab:blue", lw=0.9, label="without feed-forward (d)")
    ax.plot(t, rms_e, color="tab:red", lw=0.9, label="with FREQ_SEPA (e)")
    positive = np.concatenate([rms_d, rms_e])
    positive = positive[np.isfinite(positive) & (positive > 0)]
    if positive.size:
        ax.set_yscale("log")
        ax.set_ylim(positive.min() / 1.5, positive.max() * 3.0)  # room for the labels on top
    n_reg = len(spec.regions)
    frozen = []
    for i, (start, stop) in enumerate(res.events):
        if start >= 0:
            ax.axvline(start / spec.fs, color="0.5", ls=":", lw=0.8)
        if stop >= 0:
            frozen.append(
                (stop / spec.fs, *((f"R{i}", "frozen") if i < n_reg else ("joint phase", "done")))
            )
            ax.axvline(stop / spec.fs, color="k", ls="--", lw=0.8)
    reverts = [
        (i, k)
        for i, r in enumerate(res.metrics.get("supervisor", {}).get("regions", []))
        for k in r.get("revert_samples", [])
    ]
    for _, k in reverts:
        ax.axvline(k / spec.fs, color="tab:orange", ls="-", lw=0.8, alpha=0.8)
    if res.window.stop:
        ax.axvspan(res.window.start / spec.fs, res.window.stop / spec.fs, color="0.93", zorder=0)
    ax.set_xlim(0, max(t[-1] + 0.5 * block / spec.fs, 1e-9) if t.size else 1.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"PES RMS [{unit}] per {block:,} samples")
    done = res.metrics.get("schedule", {}).get("done_at", 0)
    status = "" if done is None or done >= 0 else " (the schedule did not finish within the run)"
    _title(
        ax,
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
    leg = ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    ax.grid(alpha=0.3, which="both")
    _place(fig, ax, right=leg)
    _line_labels(ax, frozen, fontsize=7, color="k")
    _line_labels(ax, [(k / spec.fs, f"R{i}", "reverted") for i, k in reverts], 6, "tab:orange")
    if len(res.events) > n_reg and res.events[n_reg][0] >= 0:
        k = res.events[n_reg][0] / spec.fs
        ax.axvline(k, color="tab:green", ls="-.", lw=0.9)
        _line_labels(ax, [(k, "joint phase", "starts")], 7, "tab:green")
    return fig


def _line_labels(ax, marks: list[tuple[float, str, str]], fontsize: float, color) -> None:
    """Label vertical lines at the top of ``ax`` (placed), reading downwards: ``marks`` are
    (x, subject, verb), e.g. (2.4, "R0", "frozen"). Lines closer than a label's height share
    one label ("R0, R1 frozen"; "R2, R3 (2x) reverted"), right of the last of them, so that no
    two labels overlap."""
    x0, x1 = ax.get_xlim()
    width = ax.get_position().width * float(ax.figure.get_size_inches()[0])
    near = 1.3 * fontsize * _PT / width * abs(x1 - x0)  # a label's height along x
    groups: list[list[tuple[float, str, str]]] = []
    for mark in sorted(marks):
        if groups and mark[0] - groups[-1][-1][0] < near:
            groups[-1].append(mark)
        else:
            groups.append([mark])
    top = ax.get_ylim()[1]
    for group in groups:
        verbs: dict[str, dict[str, int]] = {}
        for _, subject, verb in group:
            counts = verbs.setdefault(verb, {})
            counts[subject] = counts.get(subject, 0) + 1
        text = ", ".join(
            ", ".join(
                s + (f" ({counts[s]}x)" if counts[s] > 1 else "")
                for s in sorted(counts, key=lambda s: (len(s), s))  # R2 before R10
            )
            + f" {verb}"
            for verb, counts in verbs.items()
        )
        x = group[-1][0]  # right of the group's last line: no line crosses the label
        ax.text(x, top, f" {text}", fontsize=fontsize, va="top", rotation=90, color=color)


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
    fig = Figure(figsize=(max(3.6 * n, 7.5), 3.9), dpi=DPI)
    axes = fig.subplots(1, n, squeeze=False)[0]
    n_q = spec.regions[0].n_q
    for i, r in enumerate(spec.regions):
        ax = axes[i]
        th = np.asarray(res.records[res.built.names.probe(f"theta_q{i}")])
        th = th.reshape(th.shape[0], -1)
        t = np.arange(th.shape[0]) * res.built.record_every / spec.fs
        for j in range(th.shape[1]):
            ax.plot(*_envelope(t, th[:, j]), lw=0.9, color=f"C{j % 10}")
        start, stop = (int(k) // res.built.record_every for k in res.events[i])
        ax.set_ylim(*_tap_limits(th, start, stop))
        if not np.any(th):
            _note_zero(ax, f"W_{i} still zero:\nits controller phase not reached")
        for start, stop in res.events[i : i + 1]:
            for k, ls in ((start, ":"), (stop, "--")):
                if k >= 0:
                    ax.axvline(k / spec.fs, color="0.4", ls=ls, lw=0.8)
        _title(ax, f"W_{i} taps: region {i} ({r.actuator})", fontsize=10)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"tap value [{r.actuator} unit per accel. unit]", fontsize=8)
        ax.grid(alpha=0.3)
    handles = [Line2D([], [], color=f"C{j % 10}", lw=1.2) for j in range(n_q)]
    handles += [Line2D([], [], color="0.4", ls=":"), Line2D([], [], color="0.4", ls="--")]
    labels = [f"tap {j}" for j in range(n_q)] + ["controller phase starts", "region frozen"]
    sup = fig.suptitle(
        "Controller taps theta_Q,i over the run (y-limits: the last 90 % of each adaptation, "
        "after its start-up transient)"
    )
    _place(fig, axes[None, :], suptitle=sup, below=(handles, labels, 8))
    return fig


FIGURES = {
    "bank.png": bank_figure,
    "models.png": models_figure,
    "controllers.png": controllers_figure,
    "pes_spectra.png": spectra_figure,
    "pes_trace.png": trace_figure,
    "coefficients.png": coefficients_figure,
}


def save_all(res, out_dir: str | Path, dpi: int = DPI) -> list[Path]:
    """Write every figure of :data:`FIGURES` into ``out_dir``; return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    responses: dict = {}  # the true models' responses, shared by the figures
    # The figures make many short-lived objects; the cyclic garbage collector's full passes
    # would rescan everything the run left in memory (a quarter of a second each): objects
    # older than the figures are frozen (left out of those passes) while they are made.
    freeze = gc.get_freeze_count() == 0
    if freeze:
        gc.freeze()
    try:
        for name, make in FIGURES.items():
            fig = make(res, responses) if make in (models_figure, controllers_figure) else make(res)
            path = out / name
            # zlib level 3 instead of 6: a third less time to encode, files ~5 % larger
            fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": 3})
            paths.append(path)
    finally:
        if freeze:
            gc.unfreeze()
    return paths
