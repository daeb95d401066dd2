"""Run a FREQ_SEPA experiment end to end: signals, graph, simulation, evaluation, metrics.

:func:`run_experiment` is what ``freqsep run`` calls; its :class:`ExperimentResult` holds the
records, the evaluation and the ``metrics.json`` content (schema in :data:`METRICS_SCHEMA`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .config import RunConfig
from .graphs import frequency_separation
from .graphs.builder import FreqSepGraph
from .library import evaluation, lti
from .library.scenario import make_signals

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
        return self.records["pes"]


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
    events = sim.state("scheduler")["events"]
    res = ExperimentResult(
        config=config,
        built=built,
        signals=sig,
        records=records,
        events=events,
        theta_s=[sim.state(f"ident{i}")["theta"] for i in range(n_reg)],
        theta_q=[sim.state(f"ctrl{i}")["theta"] for i in range(n_reg)],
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
    n = spec.samples
    start = done if 0 <= done < n - 1000 else int(0.75 * n)
    win = slice(start, n)
    res.window = win
    d, e, a = res.signals.d, res.pes, res.signals.a
    total = evaluation.power_reduction_db(d[win], e[win])
    edges = res.built.edges_hz
    per_band = [_band_reduction(d[win], e[win], spec.fs, lo, hi) for lo, hi in edges]

    acts = spec.actuator_names
    models = [lti.as_model(spec.actuators[a_], fs=spec.fs) for a_ in acts]
    ract = res.built.region_actuator
    m = max(n - start, min(n, 400_000))
    seg = slice(n - m, n)
    n_q = spec.regions[0].n_q
    skip = 2 * res.built.filters.shape[1]
    from scipy import signal as sps

    struct_cols = [
        evaluation.lagged_regressors(models[ract[i]].simulate(sps.lfilter(h, [1.0], a[seg])), n_q)
        for i, h in enumerate(res.built.filters)
    ]
    struct_db, struct_w = _ls_bound(struct_cols, d[seg], skip)
    full_cols = [
        evaluation.lagged_regressors(m_.simulate(a[seg]), res.config.fullband_taps) for m_ in models
    ]
    full_db, _ = _ls_bound(full_cols, d[seg], skip)
    res.optimum_taps = struct_w
    regions = []
    for i, r in enumerate(spec.regions):
        lo, hi = edges[i]
        model = res.built.graph.blocks[f"ident{i}"]
        R = models[ract[i]]
        f = np.linspace(max(lo, 1.0), min(hi, spec.fs / 2 * 0.999), 256)
        rh = _model_response(model, res.theta_s[i], f, spec.fs)
        rt = R.freqresp(f)
        model_err = np.abs(rh - rt) / np.abs(rt)
        mid, half = (lo + hi) / 2, (hi - lo) / 4
        fi = np.linspace(mid - half, mid + half, 128)
        w = _fir_response(res.theta_q[i], fi, spec.fs)
        wopt = _fir_response(res.optimum_taps[i], fi, spec.fs)
        ratio = w / wopt
        regions.append(
            {
                "band_hz": [float(lo), float(hi)],
                "actuator": r.actuator,
                "model_error_median": float(np.median(model_err)),
                "controller_error_median": float(np.median(np.abs(w - wopt) / np.abs(wopt))),
                "controller_gain_error_db_max": float(np.max(np.abs(20 * np.log10(np.abs(ratio))))),
                "controller_phase_error_deg_max": float(
                    np.max(np.abs(np.degrees(np.angle(ratio))))
                ),
                "theta_q": [float(x) for x in res.theta_q[i]],
                "theta_q_optimum": [float(x) for x in res.optimum_taps[i]],
                "attenuation_db": float(per_band[i]),
            }
        )
    res.metrics.update(
        {
            "schedule": {**res.metrics["schedule"], "evaluated_from": start},
            "attenuation_db": {"total": float(total), "per_band": [float(x) for x in per_band]},
            "bounds_db": {
                "structure": float(struct_db),
                "fullband_causal": float(full_db),
                "fullband_taps": res.config.fullband_taps,
            },
            "fraction_of_structure_bound": float(total / struct_db) if struct_db > 0 else None,
            "regions": regions,
        }
    )


def _ls_bound(cols: list[np.ndarray], d: np.ndarray, skip: int):
    """min_w ||d + X w||^2 over samples >= skip: (reduction in dB, weights per column block)."""
    X = np.hstack(cols)[skip:]
    w = np.linalg.lstsq(X, -d[skip:], rcond=None)[0]
    e = d[skip:] + X @ w
    sizes = np.cumsum([c.shape[1] for c in cols])[:-1]
    return evaluation.power_reduction_db(d[skip:], e), np.split(w, sizes)


def _band_reduction(before: np.ndarray, after: np.ndarray, fs: float, lo: float, hi: float):
    from scipy import signal

    nper = min(4096, before.size)
    f, pb = signal.welch(before, fs=fs, nperseg=nper)
    _, pa = signal.welch(after, fs=fs, nperseg=nper)
    band = (f >= lo) & (f < hi) if hi < fs / 2 else (f >= lo)
    return 10 * np.log10(np.sum(pb[band]) / np.sum(pa[band]))


def _fir_response(taps: np.ndarray, f: np.ndarray, fs: float) -> np.ndarray:
    z = np.exp(-2j * np.pi * np.asarray(f) / fs)
    return np.polynomial.polynomial.polyval(z, np.asarray(taps, float))


def _model_response(ident, theta: np.ndarray, f: np.ndarray, fs: float) -> np.ndarray:
    b, a = ident.model_ba(theta)
    z = np.exp(-2j * np.pi * np.asarray(f) / fs)
    P = np.polynomial.polynomial
    return P.polyval(z, b) / P.polyval(z, a)
