"""Figures and numbers of a :class:`~freqsep.library.drives.Drive` (used by ``freqsep drive``).

:func:`loop_report` returns a JSON-serialisable dict. For every drive: the magnitude of each path
at 100 Hz, 1, 5, 10 and 20 kHz (those below Nyquist), its peak and the largest pole radius. For a
drive with a baseline loop (the benchmark): the gain crossovers of ``L`` with their phase margins
``PM = 180 deg + angle L`` (wrapped to (-180, 180]), the phase crossovers (``angle L = 180 deg``)
with their gain margins ``GM = -20 log10 |L|``, the peak of ``|S|`` and its frequency, ``|S|`` at
100 Hz and 1 kHz, and the closed-loop poles' largest radius (stable iff < 1).

Crossovers are found on 6,000 log-spaced frequencies from 10 Hz to Nyquist and refined with
Brent's method; the peak of ``|S|`` is refined by a bounded scalar search around the best grid
point.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from freqsep.library.drives.drive import Drive

__all__ = ["loop_report", "plot_drive", "margins", "benchmark_case_table"]

_REPORT_FREQS = (100.0, 1000.0, 5000.0, 10000.0, 20000.0)


def _grid(fs: float, n: int = 6000) -> np.ndarray:
    return np.logspace(1.0, np.log10(0.5 * fs * (1 - 1e-9)), n)


def _wrap_deg(x: float) -> float:
    y = (x + 180.0) % 360.0 - 180.0
    return 180.0 if y == -180.0 else y


def margins(L_of_f, fs: float, n: int = 6000) -> dict[str, Any]:
    """Gain and phase crossovers of the loop gain ``L_of_f(f_hz)`` between 10 Hz and ``fs/2``.

    Returns ``gain_crossovers`` as ``[(f_Hz, PM_deg), ...]`` and ``phase_crossovers`` as
    ``[(f_Hz, GM_dB), ...]`` in increasing frequency.
    """
    f = _grid(fs, n)
    L = L_of_f(f)
    logmag = np.log(np.abs(L))
    gain = []
    for i in np.flatnonzero(np.sign(logmag[:-1]) != np.sign(logmag[1:])):
        fc = brentq(
            lambda x: float(np.log(np.abs(L_of_f(np.array([x]))[0]))), f[i], f[i + 1], xtol=1e-9
        )
        pm = _wrap_deg(180.0 + np.degrees(np.angle(L_of_f(np.array([fc]))[0])))
        gain.append((float(fc), float(pm)))
    phase = []
    im = L.imag
    for i in np.flatnonzero(np.sign(im[:-1]) != np.sign(im[1:])):
        fp = brentq(lambda x: float(L_of_f(np.array([x]))[0].imag), f[i], f[i + 1], xtol=1e-9)
        Lp = L_of_f(np.array([fp]))[0]
        if Lp.real < 0:
            phase.append((float(fp), float(-20.0 * np.log10(abs(Lp)))))
    return {"gain_crossovers": gain, "phase_crossovers": phase}


def _peak(fun, fs: float, n: int = 6000) -> tuple[float, float]:
    """(f, |fun(f)|) at the maximum of ``|fun|`` over the log grid, refined."""
    f = _grid(fs, n)
    mag = np.abs(fun(f))
    i = int(np.argmax(mag))
    lo, hi = f[max(i - 1, 0)], f[min(i + 1, f.size - 1)]
    res = minimize_scalar(
        lambda x: -float(np.abs(fun(np.array([x]))[0])),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-6 * f[i]},
    )
    if -res.fun >= mag[i]:
        return float(res.x), float(-res.fun)
    return float(f[i]), float(mag[i])


def _db(x: complex) -> float:
    return float(20.0 * np.log10(abs(x)))


def _path_figures(drive: Drive) -> dict[str, Any]:
    out = {}
    freqs = [f for f in _REPORT_FREQS if f < drive.fs / 2]
    for key, model in drive.paths.items():
        h = model.freqresp(np.array(freqs))
        fpk, mpk = _peak(model.freqresp, drive.fs, 3000)
        poles = model.poles()
        out[key] = {
            "magnitude_dB": {f"{f:g} Hz": _db(v) for f, v in zip(freqs, h, strict=True)},
            "peak_dB": _db(mpk),
            "peak_f_Hz": fpk,
            "max_abs_pole": float(np.max(np.abs(poles))) if poles.size else 0.0,
        }
    return out


def loop_report(drive: Drive) -> dict[str, Any]:
    """Numbers of ``drive``: path figures, and loop margins when ``drive.loop`` is known."""
    rep: dict[str, Any] = {
        "name": drive.name,
        "fs_Hz": drive.fs,
        "actuators": list(drive.actuators),
        "paths": _path_figures(drive),
    }
    if drive.loop is not None:
        rep["loop"] = _loop_figures(drive.loop, drive.fs)
    return rep


def _loop_figures(loop, fs: float) -> dict[str, Any]:
    m = margins(loop.open_loop, fs)
    fpk, spk = _peak(loop.sensitivity, fs)
    poles = loop.closed_loop_poles()
    gc = m["gain_crossovers"]
    return {
        "case": getattr(loop, "case", None),
        "first_gain_crossover_Hz": gc[0][0] if gc else None,
        "phase_margin_deg": gc[0][1] if gc else None,
        "gain_crossovers_Hz_PM_deg": gc,
        "phase_crossovers_Hz_GM_dB": m["phase_crossovers"],
        "peak_S_dB": _db(spk),
        "peak_S_f_Hz": fpk,
        "S_dB_at_100Hz": _db(loop.sensitivity(np.array([100.0]))[0]),
        "S_dB_at_1kHz": _db(loop.sensitivity(np.array([1000.0]))[0]),
        "closed_loop_max_abs_pole": float(np.max(np.abs(poles))),
        "stable": bool(np.max(np.abs(poles)) < 1.0),
    }


def _bode(fig, f, responses: dict[str, np.ndarray], title: str) -> None:
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    for label, h in responses.items():
        ax_m.semilogx(f, 20 * np.log10(np.abs(h)), label=label)
        ax_p.semilogx(f, np.degrees(np.angle(h)), label=label)
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_p.set_yticks([-180, -90, 0, 90, 180])
    ax_m.set_title(title)
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    if len(responses) > 1:
        ax_m.legend(loc="best", fontsize=8)


def plot_drive(drive: Drive, out_dir: str | Path) -> list[Path]:
    """Write PNG figures of ``drive`` into ``out_dir`` and return their paths.

    One Bode plot per path (``<name>_<path>.png``, characters other than letters, digits,
    ``_.-`` replaced by ``_``) and, when the
    baseline loop is known, ``<name>_sensitivity.png`` (``|S|`` and ``|L|``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", drive.name)
    f = _grid(drive.fs, 2000)
    written = []
    for key, model in drive.paths.items():
        fig = Figure(figsize=(7, 5), layout="constrained")
        FigureCanvasAgg(fig)
        _bode(fig, f, {key: model.freqresp(f)}, f"{drive.name}: {key}")
        p = out / f"{stem}_{key.replace(':', '_')}.png"
        fig.savefig(p, dpi=100)
        written.append(p)
    if drive.loop is not None:
        fig = Figure(figsize=(7, 4.2), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        ax.semilogx(f, 20 * np.log10(np.abs(drive.loop.sensitivity(f))), label="|S|")
        ax.semilogx(f, 20 * np.log10(np.abs(drive.loop.open_loop(f))), label="|L|", alpha=0.6)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("magnitude [dB]")
        ax.set_ylim(-60, 40)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="best")
        ax.set_title(f"{drive.name}: baseline sensitivity")
        p = out / f"{stem}_sensitivity.png"
        fig.savefig(p, dpi=100)
        written.append(p)
    return written


def benchmark_case_table(three_sigma: bool = False) -> list[dict[str, Any]]:
    """Margins of the nine benchmark cases (and the simulated 3-sigma if ``three_sigma``).

    One dict per case with ``case``, ``temperature``, ``pzt_gain``, ``first_gain_crossover_Hz``,
    ``phase_margin_deg``, ``min_gain_margin_dB`` (smallest positive GM), ``peak_S_dB``,
    ``peak_S_f_Hz``, ``closed_loop_max_abs_pole``, ``stable`` and, if asked (about 0.6 s per
    case), ``three_sigma_percent`` (``3 std(yc) / Tp * 100`` over 1 s at ``Tsc``) and
    ``max_abs_ycp_nm``.
    """
    from freqsep.library.drives import atsumi

    rows = []
    for case in atsumi.CASES:
        lp = _loop_figures(atsumi.benchmark_loop(case), atsumi.FS)
        temperature, *_, pzt_gain = atsumi.data.CASES[case]
        gms = [gm for _, gm in lp["phase_crossovers_Hz_GM_dB"] if gm > 0]
        row = {
            "case": case,
            "temperature": temperature,
            "pzt_gain": pzt_gain,
            "first_gain_crossover_Hz": lp["first_gain_crossover_Hz"],
            "phase_margin_deg": lp["phase_margin_deg"],
            "min_gain_margin_dB": min(gms) if gms else None,
            "peak_S_dB": lp["peak_S_dB"],
            "peak_S_f_Hz": lp["peak_S_f_Hz"],
            "closed_loop_max_abs_pole": lp["closed_loop_max_abs_pole"],
            "stable": lp["stable"],
        }
        if three_sigma:
            res = atsumi.simulate_baseline(case)
            row["three_sigma_percent"] = res.three_sigma_percent
            row["three_sigma_percent_at_ts"] = res.three_sigma_percent_at_ts
            row["max_abs_ycp_nm"] = res.max_abs_ycp_nm
        rows.append(row)
    return rows
