"""Run a FREQ_SEPA experiment end to end: signals, graph, simulation, evaluation, metrics.

:func:`run_experiment` is what ``freqsep run`` calls; its :class:`ExperimentResult` holds the
records, the evaluation and the ``metrics.json`` content (schema in :data:`METRICS_SCHEMA`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..library import evaluation, lti
from ..library.scenario import make_signals
from .builder import FreqSepGraph, frequency_separation
from .config import RunConfig

METRICS_SCHEMA = {
    "name": "run name (config 'name')",
    "drive": "where the models came from",
    "fs": "sample rate [Hz]",
    "samples": "samples simulated",
    "samples_per_second": "simulation throughput (compilation and evaluation excluded)",
    "compile_seconds": "graph build + kernel compilation (or cache load)",
    "schedule": {
        "done_at": "sample at which the last region froze (-1: not finished)",
        "events": "per region [controller phase start, freeze] sample indices",
        "evaluated_from": "first sample of the evaluation window",
    },
    "attenuation_db": {
        "total": "PES power reduction over the evaluation window, dB (positive = less power)",
        "per_band": "the same per region band (Welch PSD integrated over the band)",
    },
    "bounds_db": {
        "structure": "LS optimum of the configured structure (n_q-tap W_i on H_i a)",
        "fullband_causal": "LS optimum of a causal full-band FIR on a per actuator",
        "fullband_taps": "taps per actuator of that FIR",
    },
    "fraction_of_structure_bound": "attenuation_db.total / bounds_db.structure",
    "regions": [
        {
            "band_hz": "[lo, hi]",
            "actuator": "actuator name",
            "model_error_median": "median over the band of |R_hat_i - R| / |R|",
            "controller_error_median": "median over the inner half of the band of "
            "|W_i - W_i*| / |W_i*| (W_i* the structure optimum)",
            "controller_gain_error_db_max": "max |20 log10 |W_i / W_i*|| over the inner half",
            "controller_phase_error_deg_max": "max |angle(W_i / W_i*)| over the inner half",
            "theta_q": "final W_i taps",
            "theta_q_optimum": "taps of W_i* (the structure optimum)",
            "attenuation_db": "the region band's PES power reduction, dB",
        }
    ],
}


@dataclass
class ExperimentResult:
    """Everything a run produced (arrays are full-length NumPy arrays)."""

    config: RunConfig
    built: FreqSepGraph
    signals: Any
    records: dict[str, np.ndarray]
    events: np.ndarray
    theta_s: list[np.ndarray]
    theta_q: list[np.ndarray]
    metrics: dict[str, Any] = field(default_factory=dict)
    optimum_taps: list[np.ndarray] = field(default_factory=list)
    window: slice = field(default_factory=lambda: slice(0, 0))

    @property
    def pes(self) -> np.ndarray:
        return self.records[self.built.names.probe("pes")]


def run_experiment(
    config: RunConfig, *, progress: bool = False, evaluate: bool = True
) -> ExperimentResult:
    """Simulate ``config`` and (by default) evaluate it against the true models."""
    spec = config.spec
    n = int(spec.samples)
    t0 = time.perf_counter()
    sig = make_signals(spec.vibration, spec.P, spec.S_D, n, spec.fs, spec.seed)
    built = frequency_separation(spec, sig.a, sig.d)
    sim = built.graph.compile()
    sim.run(0)  # compile (or load from the cache) outside the timed run
    compile_s = time.perf_counter() - t0
    records = sim.run(n, progress=progress)
    rate = n / max(sim.last_run_seconds, 1e-12)
    n_reg = len(spec.regions)
    names = built.names
    events = sim.state(names.scheduler)["events"]
    res = ExperimentResult(
        config=config,
        built=built,
        signals=sig,
        records=records,
        events=events,
        theta_s=[sim.state(names.identifier(i))["theta"] for i in range(n_reg)],
        theta_q=[sim.state(names.controller(i))["theta"] for i in range(n_reg)],
    )
    done = int(events[:, 1].max()) if np.all(events[:, 1] >= 0) else -1
    res.metrics = {
        "name": spec.name,
        "drive": config.source,
        "fs": spec.fs,
        "samples": n,
        "samples_per_second": rate,
        "compile_seconds": compile_s,
        "schedule": {"done_at": done, "events": events.tolist()},
    }
    if evaluate:
        _evaluate(res, done)
    return res


def _evaluate(res: ExperimentResult, done: int) -> None:
    spec = res.config.spec
    built = res.built
    acts = spec.actuator_names
    ev = evaluation.evaluate_run(
        a=res.signals.a,
        d=res.signals.d,
        e=res.pes,
        fs=spec.fs,
        bank=built.filters,
        bands=built.edges_hz,
        region_actuator=built.region_actuator,
        actuators=[lti.as_model(spec.actuators[a_], fs=spec.fs) for a_ in acts],
        n_taps=spec.regions[0].n_q,
        done_at=done,
        region_models=[
            built.identifier(i).model_ba(res.theta_s[i]) for i in range(len(spec.regions))
        ],
        controller_taps=res.theta_q,
        settings=res.config.evaluation,
    )
    res.window = ev.window
    res.optimum_taps = ev.structure.weights
    regions = []
    for i, (r, rev) in enumerate(zip(spec.regions, ev.regions, strict=True)):
        regions.append(
            {
                "band_hz": [float(x) for x in rev.band_hz],
                "actuator": r.actuator,
                "model_error_median": rev.model_error_median,
                "controller_error_median": rev.controller.median_relative,
                "controller_gain_error_db_max": rev.controller.max_abs_gain_db,
                "controller_phase_error_deg_max": rev.controller.max_abs_phase_deg,
                "theta_q": [float(x) for x in res.theta_q[i]],
                "theta_q_optimum": [float(x) for x in ev.structure.weights[i]],
                "attenuation_db": rev.attenuation_db,
            }
        )
    struct_db = ev.structure.reduction_db
    res.metrics.update(
        {
            "schedule": {**res.metrics["schedule"], "evaluated_from": ev.window.start},
            "attenuation_db": {"total": float(ev.total_db), "per_band": ev.per_band_db},
            "bounds_db": {
                "structure": float(struct_db),
                "fullband_causal": float(ev.fullband.reduction_db),
                "fullband_taps": res.config.evaluation.fullband_taps,
            },
            "fraction_of_structure_bound": float(ev.total_db / struct_db)
            if struct_db > 0
            else None,
            "regions": regions,
        }
    )
