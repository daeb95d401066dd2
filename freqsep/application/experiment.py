"""Run a FREQ_SEPA experiment end to end: signals, graph, simulation, evaluation, metrics.

:func:`run_experiment` is what ``freqsep run`` calls; its :class:`ExperimentResult` holds the
records, the evaluation and the ``metrics.json`` content (schema in :data:`METRICS_SCHEMA`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..graphs.errors import NonFiniteError
from ..graphs.simulation import progress_printer
from ..library import evaluation, lti
from ..library.scenario import signal_stream
from .builder import FreqSepGraph, Names, frequency_separation
from .config import RunConfig

METRICS_SCHEMA = {
    "name": "run name (config 'name')",
    "drive": "where the models came from",
    "fs": "sample rate [Hz]",
    "samples": "samples simulated",
    "samples_per_second": "simulation throughput (samples / simulation_seconds)",
    "kernels": "'inlined' into the loop or 'called' from it (the compile mode, see --inline)",
    "build_seconds": "building the graph (bank design, models as blocks), alone",
    "compile_seconds": "kernel compilation (or loading it from the cache), alone",
    "signal_seconds": "generating the scenario's signals, alone",
    "simulation_seconds": "the compiled loop, alone",
    "evaluation_seconds": "streaming statistics, bounds and errors, alone",
    "figure_seconds": "writing the figures (0 with --no-figures)",
    "supervisor": {
        "events": "reverts of W_i by the regions' supervisors, all regions",
        "regions": [
            {
                "reverts": "reverts of this region's W_i",
                "revert_samples": "samples of the first reverts (at most 32)",
                "switched_off": "the region's control was switched off (too many reverts)",
                "rejected_model_samples": "samples on which the filtered reference rejected the "
                "identified model (a pole at or outside its max_pole_radius)",
                "model_error_online": "the identification check's in-band model error at the "
                "end of the region's identification: median |R_hat_i - G_i| / |G_i| against the "
                "cross-correlation model G_i (null: not evaluated)",
                "poorly_identified": "model_error_online above schedule.poor_model_error: the "
                "region's controller was not adapted through R_hat_i (null: not checked, "
                "schedule.poor_model_error = 0 or an excitation that is not white)",
                "model_noise_ratio": "the same check's noise ratio of G_i, sqrt(T) noise / "
                "median |G_i| over the band (the error G_i's own noise puts on its response, "
                "relative to it; null: not evaluated)",
                "model_significant": "model_noise_ratio at most the check's noise_max: a joint "
                "phase filters through G_i (false: it left the region out; null: not checked)",
            }
        ],
    },
    "pes_peak": {
        "without": "max |d| over the evaluation window (PES without feed-forward)",
        "with": "max |e| over the evaluation window",
    },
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


class BlockRMS:
    """RMS of consecutive blocks of ``block`` samples, accumulated chunk by chunk."""

    def __init__(self, block: int) -> None:
        self.block = int(block)
        self._sums: list[float] = []
        self._acc = 0.0
        self._fill = 0

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=float)
        i = 0
        if self._fill:
            take = min(self.block - self._fill, x.size)
            self._acc += float(np.dot(x[:take], x[:take]))
            self._fill += take
            i = take
            if self._fill == self.block:
                self._sums.append(self._acc)
                self._acc, self._fill = 0.0, 0
        m = (x.size - i) // self.block
        if m:
            blocks = x[i : i + m * self.block].reshape(m, self.block)
            self._sums.extend(np.einsum("ij,ij->i", blocks, blocks).tolist())
            i += m * self.block
        if i < x.size:
            rest = x[i:]
            self._acc += float(np.dot(rest, rest))
            self._fill += rest.size

    def values(self) -> np.ndarray:
        return np.sqrt(np.asarray(self._sums) / self.block)


@dataclass
class ExperimentResult:
    """What a run produced. Whole-run signals are not kept (memory stays flat in the number of
    samples): ``records`` holds the decimated probes (coefficients, region), ``spectra`` the
    Welch PSDs of d and e over the evaluation window, ``trace`` the PES RMS per block of
    ``TRACE_BLOCK`` samples without and with feed-forward."""

    config: RunConfig
    built: FreqSepGraph
    records: dict[str, np.ndarray]
    events: np.ndarray
    theta_s: list[np.ndarray]
    theta_q: list[np.ndarray]
    metrics: dict[str, Any] = field(default_factory=dict)
    optimum_taps: list[np.ndarray] = field(default_factory=list)
    window: slice = field(default_factory=lambda: slice(0, 0))
    spectra: dict[str, np.ndarray] = field(default_factory=dict)
    trace: dict[str, np.ndarray] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    simulation: Any = field(default=None, repr=False)
    """The run's compiled :class:`~freqsep.graphs.simulation.Simulation` (streamed inputs
    ``a`` and ``d``), e.g. to time it again."""


TRACE_BLOCK = 2000
"""Samples per point of the PES trace (``ExperimentResult.trace``)."""

CHUNK = 262_144
"""Samples per streamed chunk: signals, simulation and evaluation advance chunk by chunk."""


def scenario_stream(spec: Any):
    """The run's signal stream (:func:`~freqsep.library.scenario.signal_stream`), prepared.

    The whole-run normalisations (each vibration component's std, then the PES noise's from
    ``std(P vib)``) take one streaming pass each, combining per-chunk statistics (Chan, Golub
    and LeVeque; ``exact_std=False``): within a few 1e-16 of ``np.std`` of the whole signal,
    where the bit-exact two-pass form would generate the vibration five times instead of three
    (1.6 of the paper config's 1.85 s of signals went to these passes)."""
    stream = signal_stream(
        spec.vibration, spec.P, spec.S_D, int(spec.samples), spec.fs, spec.seed, exact_std=False
    )
    stream.prepare()
    return stream


AUTO_INLINE_SAMPLES = 10_000_000
"""Runs at least this long compile the inlined loop when it is not cached yet (see
:func:`choose_inline`)."""


def choose_inline(graph: Any, n_samples: int, inline: bool | None = None) -> bool:
    """The compile mode of a run of ``n_samples``: ``inline`` if given, else ``FREQSEP_INLINE``
    if set, else automatic.

    Automatic: the inlined loop (the fastest: about 1.2x the hand-fused kernel) when it is
    compiled in the cache already, or when the run has at least :data:`AUTO_INLINE_SAMPLES`
    samples; otherwise the kernels are called. Measured on the 2-core machine, from an empty
    cache: the paper graph compiles in 20 s with called kernels against 58 s inlined, and its
    called loop is about 1.6-1.8x slower (builtin: 3.9 against 2.1 s for 2e6 samples), so the
    inlined compile pays for itself within one run only from about 2e7-4e7 samples; the
    threshold is lower because a compiled inlined loop serves every later run of its structure.
    """
    import os

    from ..graphs.compiler import INLINE_ENV, default_inline

    if inline is not None:
        return bool(inline)
    if os.environ.get(INLINE_ENV, "").strip():
        return default_inline()
    if graph.compiled_in_cache(True):
        return True
    return n_samples >= AUTO_INLINE_SAMPLES


def run_experiment(
    config: RunConfig,
    *,
    progress: bool = False,
    evaluate: bool = True,
    on_phase: Any = None,
    chunk: int = CHUNK,
    save_signals: str | Path | None = None,
    inline: bool | None = None,
) -> ExperimentResult:
    """Simulate ``config`` and (by default) evaluate it against the true models.

    ``inline``: the graph's compile mode (``True`` inlined, ``False`` called, ``None``
    automatic: :func:`choose_inline`; see :func:`freqsep.graphs.compiler.compile_plan`).

    ``save_signals``: path of a ``signals.npz`` to write (see :data:`SAVED_SIGNALS`), chunk
    by chunk, so memory stays flat; ``None`` (default) saves nothing.

    The run streams: each chunk of the scenario's signals is generated, simulated and
    evaluated before the next, so memory does not grow with ``spec.samples``. ``on_phase``
    (optional) is called with ``"signals"``, ``"compile"``, ``"simulation"``, ``"evaluation"``
    as each starts.
    """
    spec = config.spec
    n = int(spec.samples)
    phase = on_phase or (lambda name: None)
    timings = dict.fromkeys(("build", "compile", "signal", "simulation", "evaluation"), 0.0)
    phase("signals")
    t0 = time.perf_counter()
    stream = scenario_stream(spec)
    timings["signal"] += time.perf_counter() - t0

    phase("compile")
    t0 = time.perf_counter()
    built = frequency_separation(spec)
    timings["build"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    inline = choose_inline(built.graph, n, inline)
    sim = built.graph.compile(inline=inline)
    sim.run(0)  # compile (or load from the cache) outside the timed run
    timings["compile"] = time.perf_counter() - t0

    names = built.names
    n_reg = len(spec.regions)
    acts = spec.actuator_names
    evaluator = None
    if evaluate:
        evaluator = evaluation.RunEvaluator(
            fs=spec.fs,
            bank=built.filters,
            bands=built.edges_hz,
            region_actuator=built.region_actuator,
            actuators=[lti.as_model(spec.actuators[a_], fs=spec.fs) for a_ in acts],
            n_taps=spec.regions[0].n_q,
            n=n,
            settings=config.evaluation,
        )
    rms_d, rms_e = BlockRMS(TRACE_BLOCK), BlockRMS(TRACE_BLOCK)
    peaks = _WindowPeaks(int(config.evaluation.fallback_start * n))
    pes = names.probe("pes")
    kept: dict[str, list[np.ndarray]] = {}
    done = -1
    report = progress_printer(n) if progress else None
    saver = None if save_signals is None else _SignalSaver(save_signals, n, acts, names)
    phase("simulation")
    k = 0
    while k < n:
        m = min(chunk, n - k)
        t0 = time.perf_counter()
        sig = stream.next(m)
        t1 = time.perf_counter()
        try:
            rec = sim.run(m, inputs={"a": sig.a, "d": sig.d})
        except NonFiniteError as exc:
            raise _explained(exc, built, sim) from None
        t2 = time.perf_counter()
        if done < 0:
            done = _schedule_done(
                sim.state(names.scheduler)["events"],
                len(spec.regions),
                spec.schedule.joint_tracking,
            )
        e = rec[pes]
        if saver is not None:
            saver.update(sig, rec)
        rms_d.update(sig.d)
        rms_e.update(e)
        peaks.update(k, sig.d, e, done)
        if evaluator is not None:
            evaluator.update(sig.a, sig.d, e, done_at=done)
        for key, val in rec.items():
            if built.graph.blocks[key].decimation > 1:
                kept.setdefault(key, []).append(val)
        t3 = time.perf_counter()
        timings["signal"] += t1 - t0
        timings["simulation"] += t2 - t1
        timings["evaluation"] += t3 - t2
        k += m
        if report:
            report(k, n)
    if report:
        sys.stderr.write("\n")
    if saver is not None:
        start = evaluation.evaluation_window(n, done, config.evaluation).start
        saver.close(fs=spec.fs, eval_start=start)
    events = sim.state(names.scheduler)["events"]
    res = ExperimentResult(
        config=config,
        built=built,
        records={key: np.concatenate(v) for key, v in kept.items()},
        events=events,
        theta_s=[sim.state(names.identifier(i))["theta"] for i in range(n_reg)],
        theta_q=[sim.state(names.controller(i))["theta"] for i in range(n_reg)],
        trace={"without": rms_d.values(), "with": rms_e.values()},
        timings=timings,
        simulation=sim,
    )
    res.metrics = {
        "name": spec.name,
        "drive": config.source,
        "fs": spec.fs,
        "samples": n,
        "samples_per_second": n / max(timings["simulation"], 1e-12),
        "kernels": "inlined" if inline else "called",
        "schedule": {"done_at": done, "events": events.tolist()},
        "supervisor": supervisor_report(sim, n_reg),
    }
    if evaluator is not None:
        start = evaluation.evaluation_window(n, done, config.evaluation).start
        res.metrics["pes_peak"] = peaks.result(start)
    if evaluator is not None:
        phase("evaluation")
        t0 = time.perf_counter()
        _evaluate(res, evaluator, done)
        timings["evaluation"] += time.perf_counter() - t0
    for key, v in timings.items():
        res.metrics[f"{key}_seconds"] = v
    res.metrics["figure_seconds"] = 0.0  # the command line times its figures
    return res


def supervisor_report(sim, n_reg: int) -> dict[str, Any]:
    """The supervisors' reverts and the filtered references' rejected models, per region."""
    per_region = []
    for i in range(n_reg):
        ctrl = sim.state(Names.controller(i))
        xref = sim.state(Names.reference(i))
        entry: dict[str, Any] = {"reverts": 0, "revert_samples": [], "switched_off": False}
        if "sup_events" in ctrl:
            log = ctrl["sup_log"]
            entry = {
                "reverts": int(ctrl["sup_events"][0]),
                "revert_samples": [int(x) for x in log[log >= 0]],
                "switched_off": bool(ctrl["sup_open"][0] < 0),
            }
        if "sup_probes" in ctrl:
            plog = ctrl["sup_probe_log"]
            entry["probes"] = int(ctrl["sup_probes"][0])
            entry["probe_samples"] = [int(x) for x in plog[plog >= 0]]
        if "rejected" in xref:
            entry["rejected_model_samples"] = int(xref["rejected"][0])
        entry["model_error_online"], entry["poorly_identified"] = None, None  # not checked
        entry["model_noise_ratio"], entry["model_significant"] = None, None
        if Names.check(i) in sim.blocks:
            check = sim.state(Names.check(i))
            checked = int(check["checks"][0]) > 0
            entry["model_error_online"] = float(check["error"][0]) if checked else None
            entry["poorly_identified"] = bool(check["poor"][0] == 1)
            entry["model_noise_ratio"] = float(check["noise_ratio"][0]) if checked else None
            entry["model_significant"] = bool(check["noisy"][0] == 0)
        per_region.append(entry)
    out = {
        "events": sum(r["reverts"] for r in per_region),
        "probes": sum(r.get("probes", 0) for r in per_region),
        "regions": per_region,
    }
    if "plant_watch" not in sim.blocks:
        return out
    watch = sim.state("plant_watch")
    n = int(watch["probes"][0])
    log = watch["log"][: min(n, watch["log"].size)]
    out["plant_watch"] = {
        "probes": n,
        "resets": int(watch["resets"][0]),
        "probe_samples": [int(abs(x)) for x in log],
        "reset_samples": [int(-x) for x in log if x < 0],
    }
    return out


def _explained(exc: NonFiniteError, built: FreqSepGraph, sim) -> NonFiniteError:
    """The stop said in the terms of the algorithm: the region, the block and the cause."""
    i = built.region_of(exc.block or "")
    if i is None:
        return exc
    theta = sim.state(built.names.identifier(i))["theta"]
    b, a = built.identifier(i).model_ba(theta)
    poles = np.roots(a) if np.all(np.isfinite(a)) and a.size > 1 else np.array([])
    if not np.all(np.isfinite(theta)):
        cause = "its identified model is not finite (the identifier diverged)"
    elif poles.size and np.max(np.abs(poles)) >= 1.0:
        p = poles[np.argmax(np.abs(poles))]
        cause = (
            f"identified model unstable (pole at z = {p.real:.3g}{p.imag:+.3g}j, "
            f"|z| = {abs(p):.4g})"
        )
    else:
        cause = "the adaptation diverged"
    return NonFiniteError(
        f"region {i}: {cause}; block '{exc.block}' output '{exc.port}' became NaN or Inf at "
        f"sample {exc.sample}",
        block=exc.block,
        port=exc.port,
        sample=exc.sample,
    )


SAVED_SIGNALS = {
    "a": "accelerometer signal (the simulation's input)",
    "d": "PES without feed-forward (the simulation's input)",
    "e": "PES with feed-forward (probe 'probe:pes')",
    "u_<actuator>": "command of each actuator, excitation included (probe 'probe:u:<actuator>')",
    "fs": "sample rate [Hz] (scalar)",
    "eval_start": "first sample of the evaluation window (scalar; the window is [eval_start, end))",
}
"""Arrays of ``signals.npz`` (``run_experiment(..., save_signals=PATH)``)."""


class _SignalSaver:
    """``signals.npz`` written chunk by chunk (:class:`~freqsep.library.signals_io.NpzWriter`)."""

    def __init__(self, path: str | Path, n: int, acts, names) -> None:
        from ..library.signals_io import NpzWriter

        self.probes = {"e": names.probe("pes")} | {
            f"u_{act}": names.probe(f"u:{act}") for act in acts
        }
        self.writer = NpzWriter(Path(path), dict.fromkeys(("a", "d", *self.probes), n))
        self.closed = False

    def update(self, sig, rec: dict[str, np.ndarray]) -> None:
        self.writer.write("a", sig.a)
        self.writer.write("d", sig.d)
        for key, probe in self.probes.items():
            self.writer.write(key, rec[probe])

    def close(self, *, fs: float, eval_start: int) -> Path:
        self.writer.scalar("fs", np.float64(fs))
        self.writer.scalar("eval_start", np.int64(eval_start))
        self.closed = True
        return self.writer.close()

    def __del__(self) -> None:  # a run that stopped early leaves no parts behind
        if not getattr(self, "closed", True):
            self.writer.abort()


class _WindowPeaks:
    """max |d| and max |e| from the schedule's end and from the fallback window start (the
    two places the evaluation window can start, see :func:`~freqsep.library.evaluation.
    evaluation_window`)."""

    def __init__(self, fallback: int) -> None:
        self.fallback = fallback
        self.peaks: dict[int, list[float]] = {}

    def update(self, k0: int, d: np.ndarray, e: np.ndarray, done: int) -> None:
        for start in {self.fallback, done} - {-1}:
            i = max(start - k0, 0)
            if i < d.size:
                p = self.peaks.setdefault(start, [0.0, 0.0])
                p[0] = max(p[0], float(np.max(np.abs(d[i:]))))
                p[1] = max(p[1], float(np.max(np.abs(e[i:]))))

    def result(self, start: int) -> dict[str, float]:
        without, with_ = self.peaks.get(start, [float("nan"), float("nan")])
        return {"without": without, "with": with_}


def _schedule_done(events: np.ndarray, n_regions: int, joint_tracking: bool) -> int:
    """The sample at which the schedule was done (-1: not yet): the last region froze, and an
    optional joint phase ended; the joint tracking's phase lasts to the end of the run, so
    there the regions' last freeze (the joint phase's start)."""
    rows = events[:n_regions] if joint_tracking else events
    return int(rows[:, 1].max()) if np.all(rows[:, 1] >= 0) else -1


def _evaluate(res: ExperimentResult, evaluator, done: int) -> None:
    spec = res.config.spec
    built = res.built
    ev = evaluator.result(
        done_at=done,
        region_models=[
            built.identifier(i).model_ba(res.theta_s[i]) for i in range(len(spec.regions))
        ],
        controller_taps=res.theta_q,
    )
    res.spectra = {"f": ev.spectra[0], "without": ev.spectra[1], "with": ev.spectra[2]}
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
