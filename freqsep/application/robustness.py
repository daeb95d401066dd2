"""The robustness study of FREQ_SEPA: vibration it was not tuned on, on two drives, several seeds.

Each case is a vibration (a ``[vibration]`` table) run on a drive (the authors' ``Model.mat`` or
the built-in benchmark drive) with the drive's own region layout, and judged against the
targets of the robustness issue:

* no run stops;
* no band that holds at least :data:`BAND_SHARE` of the uncontrolled PES power ends more than
  :data:`BAND_LOSS_DB` worse than no control, or, where the structure's own least-squares
  optimum loses in that band, more than :data:`BAND_LOSS_DB` below the optimum's figure there;
* a stationary case reaches :data:`STATIONARY_FRACTION` of its structure bound (dB); a drifting
  case reaches :data:`DRIFT_FRACTION` of the bound over the last quarter of the run, on that
  quarter.

Every figure comes from the run's saved signals (``save_signals``: ``a``, ``d``, ``e``) and an
independent least-squares optimum computed on them
(:func:`freqsep.library.evaluation.structure_optimum`), so any case can be re-checked from its
``signals.npz``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

BAND_SHARE = 0.05
"""Bands holding less than this share of the uncontrolled PES power are not judged."""
BAND_LOSS_DB = 0.5
"""How much worse than no control (or than the optimum's own figure) a judged band may end."""
STATIONARY_FRACTION = 0.8
"""Share of the structure bound (dB) a stationary case must reach."""
DRIFT_FRACTION = 0.7
"""Share of the last quarter's structure bound a drifting case must reach on that quarter."""

PAPER_MODELS = "../shared/data/aafc/Model.mat"
"""Where the authors' models are, relative to the project root (never copied into it)."""

BUILTIN_LEVEL_DB = 20 * math.log10(30.0)
"""The built-in drive's vibration level (30 rad/s^2 RMS) in dB, the level its spectra use."""


def _peaks(freqs, qs, levels, offset=0.0):
    return [
        {"type": "peak", "frequency_hz": f, "q": q, "level_db": lv + offset}
        for f, q, lv in zip(freqs, qs, levels, strict=True)
    ]


def _vibration(case: str, offset_db: float) -> dict[str, Any]:
    """The ``[vibration]`` table of ``case``, its levels shifted by ``offset_db``."""
    if case == "fan":
        comps = _peaks(
            [1200.0, 3100.0, 5500.0, 9400.0, 16500.0],
            [8.0, 40.0, 5.0, 25.0, 50.0],
            [0.0, -6.0, -12.0, -20.0, -3.0],
            offset_db,
        )
        return {"kind": "spectrum", "components": comps, "shared_source": False}
    if case == "broadband":
        return {"kind": "spectrum", "components": [_band(500.0, 8000.0, 4, offset_db)]}
    if case == "boundary":
        comps = _peaks([5220.0, 10440.0, 15000.0], [20.0] * 3, [0.0] * 3, offset_db)
        return {"kind": "spectrum", "components": comps}
    if case == "drift":
        comps = [
            _drift(7000.0, 7700.0, 20.0, offset_db),
            *_peaks([13000.0], [20.0], [0.0], offset_db),
        ]
        return {"kind": "spectrum", "components": comps, "shared_source": False}
    if case == "apart":
        comps = [
            _drift(2000.0, 2300.0, 15.0, offset_db),
            _drift(17000.0, 15000.0, 30.0, offset_db - 4.0),
        ]
        return {"kind": "spectrum", "components": comps, "shared_source": False}
    if case.startswith("level"):  # level0.1, level10, and the held-out level0.03, level30
        scale = float(case[len("level") :])
        paper = [2000.0, 7000.0, 13000.0, 18000.0]
        comps = _peaks(paper, [20.0] * 4, [0.0] * 4, offset_db + 20 * math.log10(scale))
        return {"kind": "spectrum", "components": comps}
    if case in HELD_OUT:
        return _held_out(case, offset_db)
    known = ", ".join([*CASES, *HELD_OUT])
    raise ValueError(f"unknown robustness case {case!r}; known: {known}")


def _drift(start, end, q, level):
    return {"type": "drift", "start_hz": start, "end_hz": end, "q": q, "level_db": level}


def _band(lo, hi, order, level):
    return {"type": "band", "lo_hz": lo, "hi_hz": hi, "order": order, "level_db": level}


def _held_out(case: str, off: float) -> dict[str, Any]:
    """The ``[vibration]`` table of a held-out case (:data:`HELD_OUT`)."""
    independent = {"kind": "spectrum", "shared_source": False}
    if case == "six_peaks":
        comps = _peaks(
            [800.0, 2600.0, 4300.0, 7900.0, 12100.0, 19500.0],
            [5.0, 30.0, 12.0, 50.0, 8.0, 20.0],
            [-4.0, 0.0, -15.0, -8.0, -20.0, -10.0],
            off,
        )
        return {**independent, "components": comps}
    if case == "four_peaks":
        comps = _peaks(
            [1500.0, 6100.0, 11000.0, 14200.0], [45.0, 6.0, 15.0, 35.0], [0, -10, -5, -18], off
        )
        return {**independent, "components": comps}
    if case == "wideband":
        return {"kind": "spectrum", "components": [_band(200.0, 15000.0, 2, off)]}
    if case == "lowband":
        return {"kind": "spectrum", "components": [_band(100.0, 2500.0, 4, off)]}
    if case == "mixed":
        comps = [
            _band(1000.0, 6000.0, 2, off - 6.0),
            *_peaks([3300, 16000], [25, 15], [0, -3], off),
        ]
        return {**independent, "components": comps}
    if case == "drift_down":
        comps = [_drift(12000.0, 10600.0, 25.0, off), *_peaks([3000.0], [20.0], [-3.0], off)]
        return {**independent, "components": comps}
    if case == "cross":
        comps = [_drift(9500.0, 11500.0, 20.0, off), *_peaks([2500.0], [15.0], [-6.0], off)]
        return {**independent, "components": comps}
    if case == "narrow_q":
        comps = _peaks([3000.0, 11000.0, 16800.0], [100.0, 80.0, 60.0], [0.0, -3.0, -8.0], off)
        return {**independent, "components": comps}
    if case == "edges":
        return {**independent, "components": _peaks([900.0, 19800.0], [10, 20], [0, -2], off)}
    if case == "two_peaks":
        return {**independent, "components": _peaks([1800.0, 14000.0], [12, 25], [0, -2], off)}
    raise ValueError(f"no held-out vibration table for {case!r}")


CASES = {
    "fan": "fan-like peaks 1.2/3.1/5.5/9.4/16.5 kHz, Q 5-50, levels over 20 dB",
    "broadband": "band-limited noise 0.5-8 kHz",
    "boundary": "peaks on the region boundaries 5.22 and 10.44 kHz, and 15 kHz",
    "drift": "a 7 kHz peak drifting to 7.7 kHz (10 %) over the run, and 13 kHz",
    "apart": "two peaks drifting apart, 2.0 to 2.3 kHz (15 %) and 17 to 15 kHz (12 %), "
    "leaving the bands between them without vibration",
    "level0.1": "the paper's peaks at 0.1 x its level",
    "level10": "the paper's peaks at 10 x its level",
}
"""The study's vibration cases."""

HELD_OUT = {
    "six_peaks": "six peaks 0.8-19.5 kHz, Q 5-50, levels over 20 dB",
    "four_peaks": "four peaks 1.5-14.2 kHz, Q 6-45, levels over 18 dB",
    "wideband": "band-limited noise 0.2-15 kHz (order 2)",
    "lowband": "band-limited noise 0.1-2.5 kHz (order 4)",
    "mixed": "band-limited noise 1-6 kHz, and peaks at 3.3 and 16 kHz",
    "drift_down": "a 12 kHz peak drifting down to 10.6 kHz, and 3 kHz",
    "cross": "a peak drifting across the VCM/MA boundary, 9.5 to 11.5 kHz, and 2.5 kHz",
    "narrow_q": "peaks at 3, 11 and 16.8 kHz with Q 60-100",
    "edges": "peaks at 0.9 and 19.8 kHz",
    "two_peaks": "peaks at 1.8 and 14 kHz only",
    "level0.03": "the paper's peaks at 0.03 x its level",
    "level30": "the paper's peaks at 30 x its level",
}
"""Held-out cases: spectra the study's cases and the configs were not tuned on, for checking
a change on vibration it did not see (``study.py --held-out``, seeds 5 and 6 by default)."""

DRIFTING = frozenset({"drift", "apart", "drift_down", "cross"})

ROBUST_DEFAULT = {
    "schedule.mode": "tracking",
    "regions.excitation": "auto",
    "schedule.listen": 20_000,
}
"""The study's settings on top of each drive's config: the tracking schedule, the automatic
excitation and its listening phase (``examples/paper.toml`` has none: Algorithm 1 verbatim)."""

DRIVES = ("paper", "builtin")


def case_table(
    case: str,
    drive: str,
    seed: int = 0,
    *,
    root: Path | str = ".",
    samples: int | None = None,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The config table of ``case`` on ``drive`` (``"paper"``: the authors' models and
    ``examples/paper.toml``'s regions; ``"builtin"``: the built-in run)."""
    from .config import BUILTIN

    root = Path(root)
    if drive == "paper":
        import tomllib

        table = tomllib.loads((root / "examples" / "paper.toml").read_text())
        table["models"]["path"] = str((root / PAPER_MODELS).resolve())
        offset = 0.0
    elif drive == "builtin":
        table = copy.deepcopy(BUILTIN)
        offset = BUILTIN_LEVEL_DB
    else:
        raise ValueError(f"unknown drive {drive!r}; known: {', '.join(DRIVES)}")
    table["name"] = f"{case}-{drive}-{seed}"
    table["seed"] = int(seed)
    table["vibration"] = _vibration(case, offset)
    if samples is not None:
        table["samples"] = int(samples)
    table.pop("record_every", None)
    for key, value in (overrides or {}).items():
        node = table
        *parents, last = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return table


@dataclass
class CaseResult:
    """One run of the study, judged (see the module docstring)."""

    case: str
    drive: str
    seed: int
    stopped: str | None = None
    total_db: float = float("nan")
    bound_db: float = float("nan")
    quarter_db: float = float("nan")
    quarter_bound_db: float = float("nan")
    per_band_db: list[float] = field(default_factory=list)
    optimum_band_db: list[float] = field(default_factory=list)
    band_share: list[float] = field(default_factory=list)
    supervisor_events: int = 0
    model_error_online: list[float | None] = field(default_factory=list)
    poorly_identified: list[int] = field(default_factory=list)

    @property
    def drifting(self) -> bool:
        return self.case in DRIFTING

    @property
    def fraction(self) -> float:
        if self.drifting:
            return self.quarter_db / self.quarter_bound_db
        return self.total_db / self.bound_db

    @property
    def worst_band_margin_db(self) -> float:
        """min over judged bands of (band figure - allowed floor); < 0 fails."""
        worst = float("inf")
        for att, opt, share in zip(
            self.per_band_db, self.optimum_band_db, self.band_share, strict=True
        ):
            if share >= BAND_SHARE:
                floor = min(0.0, opt) - BAND_LOSS_DB
                worst = min(worst, att - floor)
        return worst

    def failures(self) -> list[str]:
        """The targets this run misses (empty: it meets them all)."""
        if self.stopped is not None:
            return [f"stopped: {self.stopped}"]
        out = []
        if self.worst_band_margin_db < 0:
            out.append(f"a band {-self.worst_band_margin_db:.2f} dB below its floor")
        target = DRIFT_FRACTION if self.drifting else STATIONARY_FRACTION
        if not self.fraction >= target:
            out.append(f"{100 * self.fraction:.0f} % of the bound (target {100 * target:.0f} %)")
        return out


def _band_powers(x, fs, edges, nperseg):
    from ..library.evaluation import band_powers

    return band_powers(x, fs, edges, nperseg)


def judge(case: str, drive: str, seed: int, spec: Any, signals: Any, metrics: dict) -> CaseResult:
    """Judge one finished run from its saved signals (``a``, ``d``, ``e``, ``eval_start``)."""
    from ..library.evaluation import power_reduction_db, structure_optimum
    from .builder import region_filters

    H, edges = region_filters(spec)
    ract = list(spec.region_actuator_index())
    acts = [spec.actuators[a] for a in spec.actuator_names]
    a, d, e = (np.asarray(signals[k], dtype=float) for k in ("a", "d", "e"))
    start = int(np.asarray(signals["eval_start"]).reshape(-1)[0])
    n = a.size
    n_q = spec.regions[0].n_q
    skip = 2000
    nper = 4096
    res = CaseResult(case, drive, seed)
    opt = structure_optimum(a, d, H, ract, acts, n_q, skip=start, fs=spec.fs)
    res.total_db = power_reduction_db(d[start:], e[start:])
    res.bound_db = opt.reduction_db
    pd = _band_powers(d[start:], spec.fs, edges, nper)
    pe = _band_powers(e[start:], spec.fs, edges, nper)
    po = _band_powers(opt.residual, spec.fs, edges, nper)
    res.per_band_db = [float(x) for x in 10 * np.log10(pd / pe)]
    res.optimum_band_db = [float(x) for x in 10 * np.log10(pd / po)]
    res.band_share = [float(x) for x in pd / pd.sum()]
    q0 = max(3 * n // 4, skip)
    res.quarter_db = power_reduction_db(d[q0:], e[q0:])
    res.quarter_bound_db = structure_optimum(
        a, d, H, ract, acts, n_q, skip=q0, fs=spec.fs
    ).reduction_db
    sup = metrics.get("supervisor") or {}
    res.supervisor_events = int(sup.get("events", 0) or 0)
    regions = sup.get("regions") or []
    res.model_error_online = [r.get("model_error_online") for r in regions]
    res.poorly_identified = [i for i, r in enumerate(regions) if r.get("poorly_identified")]
    return res


def run_case(
    case: str,
    drive: str,
    seed: int = 0,
    *,
    root: Path | str = ".",
    samples: int | None = None,
    overrides: dict[str, Any] | None = None,
) -> CaseResult:
    """Run one case and judge it; a run that stops is a result (``stopped``), not an error."""
    from ..graphs.errors import NonFiniteError
    from .api import run
    from .config import from_table

    table = case_table(case, drive, seed, root=root, samples=samples, overrides=overrides)
    cfg = from_table(table, base=Path(root) / "examples", source=f"<robustness {case}>")
    try:
        result = run(cfg, save_signals=True)
    except NonFiniteError as exc:
        return CaseResult(case, drive, seed, stopped=str(exc).splitlines()[0])
    out = judge(case, drive, seed, cfg.spec, result.signals, result.metrics)
    del result
    return out


def study(
    cases: Iterable[str] = tuple(CASES),
    drives: Iterable[str] = DRIVES,
    seeds: Iterable[int] = range(5),
    *,
    root: Path | str = ".",
    samples: int | None = None,
    overrides: dict[str, Any] | None = None,
    report: Any = None,
) -> list[CaseResult]:
    """Run every (case, drive, seed); ``report(result)`` is called after each."""
    out = []
    for case in cases:
        for drive in drives:
            for seed in seeds:
                r = run_case(case, drive, seed, root=root, samples=samples, overrides=overrides)
                out.append(r)
                if report is not None:
                    report(r)
    return out


HEADER = (
    f"{'case':<10} {'drive':<8} {'seed':>4} {'total':>7} {'bound':>7} {'frac':>5} "
    f"{'worst band':>10} {'sup':>4}  verdict"
)


def row(r: CaseResult) -> str:
    """One line of the study's table."""
    if r.stopped is not None:
        return f"{r.case:<10} {r.drive:<8} {r.seed:>4} STOPPED: {r.stopped}"
    fails = r.failures()
    verdict = "ok" if not fails else "FAIL: " + "; ".join(fails)
    total, bound = (r.quarter_db, r.quarter_bound_db) if r.drifting else (r.total_db, r.bound_db)
    return (
        f"{r.case:<10} {r.drive:<8} {r.seed:>4} {total:7.2f} {bound:7.2f} "
        f"{100 * r.fraction:4.0f}% {r.worst_band_margin_db:+10.2f} {r.supervisor_events:>4}  "
        f"{verdict}"
    )


def summary(results: Sequence[CaseResult]) -> str:
    """The count of runs meeting every target."""
    ok = sum(not r.failures() for r in results)
    poor = sum(len(r.poorly_identified) for r in results)
    worst = max(
        (e for r in results for e in r.model_error_online if e is not None), default=float("nan")
    )
    return (
        f"{ok} of {len(results)} runs meet every target; {poor} regions poorly identified "
        f"(largest online model error {worst:.2f})"
    )
