"""The paper's loop: the FREQ_SEPA block graph against the hand-fused kernel, same signals."""

from __future__ import annotations

import statistics
import time

import numpy as np

from .. import application
from ..library import lti
from . import handfused_paper as hp

FS = 41_760.0


def synthetic_paths(fs: float = FS):
    """Low-order stand-ins with the paper's structure (b0 = 0 actuator paths), for machines
    without the authors' Model.mat."""

    def resonant(f_hz, zeta, gain, delay):
        w = 2 * np.pi * f_hz / fs
        r = np.exp(-zeta * w)
        den = np.array([1.0, -2 * r * np.cos(w), r * r])
        num = np.concatenate([np.zeros(delay), [gain * (1 - r) ** 2 * 4]])
        n = max(num.size, den.size)
        return lti.DiscreteTF(np.pad(num, (0, n - num.size)), np.pad(den, (0, n - den.size)), fs)

    acts = {"vcm": resonant(3000, 0.3, 1.0, 1), "ma": resonant(15000, 0.2, 0.2, 1)}
    return acts, resonant(5000, 0.05, 1.0, 3), resonant(8000, 0.2, 1.0, 1)


def find_models(path: str | None = None):
    """The authors' models (``Model.mat``) if found, else :func:`synthetic_paths`.

    Looks at ``path``, ``$FREQSEP_MODEL_MAT``, then ``../shared/data/aafc/Model.mat`` from the
    working directory and from the repository root. Returns (actuators, P, S_D, source).
    """
    import os
    from pathlib import Path

    from ..library import drives

    here = Path(__file__).resolve().parents[1]
    candidates = [
        path,
        os.environ.get("FREQSEP_MODEL_MAT"),
        Path.cwd().parent / "shared/data/aafc/Model.mat",
        here.parent / "shared/data/aafc/Model.mat",
    ]
    for c in candidates:
        if c and Path(c).exists():
            drv = drives.from_mat(c)
            return {a: drv.R(a) for a in drv.actuators}, drv.P, drv.S_D, str(c)
    acts, P, S = synthetic_paths()
    return acts, P, S, "synthetic stand-in models (no Model.mat found)"


def paper_signals(P, S, n: int, seed: int = 0):
    """The NOTES scenario (:mod:`freqsep.library.scenario`) and a unit excitation sequence."""
    from ..library.scenario import VibrationScenario, make_signals

    sig = make_signals(VibrationScenario(), P, S, n, FS, seed)
    return sig.a, sig.d, np.random.default_rng(seed + 1).standard_normal(n)


def paper_spec(cfg: hp.PaperLoopConfig, actuators, P, S_D) -> application.FreqSepSpec:
    """The FreqSepSpec whose graph computes what the hand-fused kernel does with ``cfg``
    (regions 0-1 on "vcm", 2-3 on "ma")."""
    regions = [
        application.RegionSpec(actuator=act, excitation=g)
        for act, g in zip(["vcm", "vcm", "ma", "ma"], cfg.exc_gain, strict=True)
    ]
    sched = application.ScheduleSpec(
        warmup=cfg.warmup,
        min_dwell=cfg.min_dwell,
        max_dwell=cfg.max_dwell,
        check_every=cfg.check_every,
        listen=0,  # the hand-fused kernel is Algorithm 1 verbatim: no listening phase,
        supervisor_window=0,  # no supervisors
        poor_model_error=0.0,  # no identification check
    )
    return application.FreqSepSpec(
        fs=FS, actuators=actuators, P=P, S_D=S_D, regions=regions, schedule=sched
    )


def _paper_case(n: int, models=None):
    """What both loop benchmarks run: the models, their signals, the schedule and the spec
    of Algorithm 1 (``acts, source, (a, d, w), cfg, spec``)."""
    acts, P, S, source = models or find_models()
    signals = paper_signals(P, S, n)
    cfg = hp.PaperLoopConfig(warmup=20_000, min_dwell=20_000, max_dwell=60_000, check_every=5_000)
    return acts, source, signals, cfg, paper_spec(cfg, acts, P, S)


def bench_paper_loop(n: int = 400_000, repeats: int = 3, models=None) -> dict:
    acts, source, (a, d, w), cfg, spec = _paper_case(n, models)
    fg = application.frequency_separation(spec, a, d, excitation=w)
    t0 = time.perf_counter()
    sim = fg.graph.compile()
    sim.run(0)
    compile_s = time.perf_counter() - t0
    plants = []
    for k in ("vcm", "ma"):
        b, a_ = acts[k].num, acts[k].den
        b = np.pad(b, (0, max(a_.size - b.size, 0)))
        plants.append((np.trim_zeros(b, "f"), a_))

    def run_graph():
        sim.reset()
        return sim.run(n)[fg.names.probe("pes")]

    def run_fused():
        return hp.run_paper_loop(a, d, w, fg.filters, plants, [0, 0, 1, 1], cfg).e

    e_graph = run_graph()
    e_fused = run_fused()
    tg, tf = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        run_graph()
        tg.append(time.perf_counter() - t)
        t = time.perf_counter()
        run_fused()
        tf.append(time.perf_counter() - t)
    g, f = statistics.median(tg), statistics.median(tf)
    return {
        "case": "paper",
        "n": n,
        "graph_us": g / n * 1e6,
        "fused_us": f / n * 1e6,
        "ratio": g / f,
        "max_abs_diff": float(np.max(np.abs(e_graph - e_fused))),
        "graph_samples_per_s": n / g,
        "fused_samples_per_s": n / f,
        "compile_s": compile_s,
        "models": source,
    }


def bench_robust_loop(n: int = 1_000_000, repeats: int = 7, models=None) -> dict:
    """The robust default (tracking schedule, automatic excitation, the regions' supervisors and
    identification checks, a listening phase) against today's Algorithm 1 graph
    (:func:`paper_spec`, no supervisors, no check),
    both as graphs on the same signals, timed interleaved in this process (medians). The
    regions are done within the first third of the default ``n``: the rest is the joint
    tracking's joint phase (``joint_share``, the share of the samples in it).

    ``ratio`` is the median of the repeats' own ratios (each repeat times both graphs one
    after the other): on a shared machine whose speed drifts by tens of percent within a
    minute, that is steadier than the ratio of the two medians (``ratio_of_medians``)."""
    import dataclasses

    _, source, (a, d, w), _, base = _paper_case(n, models)
    robust = dataclasses.replace(
        base,
        regions=[dataclasses.replace(r, excitation="auto") for r in base.regions],
        schedule=dataclasses.replace(
            base.schedule,
            mode="tracking",
            listen=application.ScheduleSpec().listen,
            supervisor_window=application.ScheduleSpec().supervisor_window,
            poor_model_error=application.ScheduleSpec().poor_model_error,
        ),
    )
    sims = []
    for spec in (base, robust):
        fg = application.frequency_separation(spec, a, d, excitation=w)
        sim = fg.graph.compile()
        sim.run(0)
        sims.append(sim)
    times: list[list[float]] = [[], []]
    for _ in range(repeats + 1):
        for j, sim in enumerate(sims):
            sim.reset()
            t = time.perf_counter()
            sim.run(n)
            times[j].append(time.perf_counter() - t)
    tb, tr = (statistics.median(x[1:]) for x in times)  # the first run warms the caches
    paired = statistics.median(r / b for b, r in zip(times[0][1:], times[1][1:], strict=True))
    events = sims[1].state("scheduler")["events"]
    joint_start = int(events[-1, 0]) if robust.schedule.joint_tracking else -1
    return {
        "case": "robust",
        "n": n,
        "joint_share": (n - joint_start) / n if joint_start >= 0 else 0.0,
        "algorithm1_us": tb / n * 1e6,
        "robust_us": tr / n * 1e6,
        "ratio": paired,
        "ratio_of_medians": tr / tb,
        "models": source,
    }
