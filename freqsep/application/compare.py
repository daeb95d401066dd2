"""``freqsep compare``: FREQ_SEPA against full-band adaptive feed-forward on the same signals.

:func:`compare` draws the config's vibration scenario ONCE (the accelerometer ``a`` and the
PES without feed-forward ``d``, exactly as ``freqsep run`` draws them: the scenario's
:func:`~freqsep.library.scenario.signal_stream` from the drive's P and S_D, the run's length,
sample rate and seed) and runs every requested algorithm on these identical arrays:

* ``"freqsep"``: FREQ_SEPA with the config's own settings, through
  :func:`freqsep.application.api.run` (the arrays given as its ``signals``; the builder does
  not read the scenario, so this is the run ``freqsep run`` makes);
* ``"fxrls_oracle"``, ``"fxrls"``, ``"fxlms"``: the full-band baselines of
  :func:`freqsep.application.baselines.fullband_graph` on the same ``a``, ``d``, the drive's
  actuator paths R and sample rate, ``n_taps = 64`` taps per actuator unless the config's
  ``[compare]`` table says otherwise (:data:`COMPARE_KEYS`).

Signal model (the project's)::

    e(k) = d(k) + sum_act (R_act u_act)(k)

Figures, per algorithm (see :func:`compare` for the JSON):

* evaluation window ``[s, n)`` with ``s = int(fallback_start n)`` (``evaluation.
  fallback_start``, default 0.75: the last quarter of the run), the same for every algorithm
  (it does not depend on any algorithm's schedule);
* ``attenuation_db.total = 10 log10(sum_{k in window} d(k)^2 / sum_{k in window} e(k)^2)``
  (:func:`~freqsep.library.evaluation.power_reduction_db`); ``per_band``: the same per region
  band of the config (the band edges ``freqsep run`` reports) from Welch band powers,
  :func:`~freqsep.library.evaluation.band_reduction_db` with ``evaluation.welch_nperseg``;
* ``bounds_db`` (the signals', not the algorithm's): least-squares optima over the window rows
  (the filters run from sample 0, so their start-up lies before the window), from the TRUE
  models: ``structure`` the FREQ_SEPA structure's (``n_q``-tap W_i on ``H_i a``,
  :func:`~freqsep.library.evaluation.structure_optimum`), ``fullband_causal_16`` / ``_64`` a
  causal full-band FIR of 16 / 64 taps per actuator on ``a``
  (:func:`~freqsep.library.evaluation.fullband_fir_optimum`), computed by streaming
  (:class:`~freqsep.library.evaluation.RunEvaluator`);
* ``ns_per_sample``: wall time of the compiled loop alone divided by ``n``, in nanoseconds,
  measured in this process after the graph was compiled (or loaded from the cache); with
  ``repeats = R > 1`` the median of R runs, the R - 1 after the first interleaved across the
  algorithms (each round in the opposite order of the one before), so that a machine whose
  speed drifts biases no algorithm;
* ``adapted_parameters``: FREQ_SEPA ``sum_i (len(theta_s,i) + len(theta_q,i))`` =
  ``sum_i (n_a + n_b + n_m + n_q)``, plus ``N reference_taps`` with a joint phase (its
  cross-correlation models G_i, the joint tracking's too); full band ``n_act n_taps``
  controller taps, plus ``n_act (model_taps - model_delay)`` adapted model taps with online
  modelling
  (:func:`fullband_parameters`);
* ``converge_samples``: :func:`converge_samples` of the running attenuation
  :func:`running_attenuation_db` (sliding window of :data:`CONVERGE_WINDOW` samples,
  tolerance :data:`CONVERGE_TOL_DB`).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import blocks
from ..graphs.errors import NonFiniteError
from ..library import evaluation, lti
from ..library.evaluation import (
    CONVERGE_TOL_DB,
    CONVERGE_WINDOW,
    converge_samples,
    running_attenuation_db,
)
from .config import ALGORITHMS as RUN_ALGORITHMS
from .config import (
    BUILTIN,
    ConfigError,
    RunConfig,
    _flag,
    _number,
    _unknown,
    _whole,
    apply_overrides,
    from_table,
    read_toml,
)
from .delayless import DEFAULT_DWELL as DELAYLESS_DWELL
from .delayless import DEFAULT_EVERY as DELAYLESS_EVERY
from .delayless import DEFAULT_LAM as DELAYLESS_LAM
from .delayless import DEFAULT_LEAK as DELAYLESS_LEAK
from .delayless import DEFAULT_MU as DELAYLESS_MU
from .delayless import DEFAULT_P0 as DELAYLESS_P0
from .delayless import DEFAULT_RECHECK as DELAYLESS_RECHECK
from .delayless import DEFAULT_WATCH as DELAYLESS_WATCH
from .delayless import UPDATES as DELAYLESS_UPDATES
from .experiment import scenario_stream

__all__ = [
    "ALGORITHMS",
    "COMPARE_KEYS",
    "CONVERGE_TOL_DB",
    "CONVERGE_WINDOW",
    "DEFAULT_TAPS",
    "CompareError",
    "compare",
    "compare_table",
    "converge_samples",
    "draw_signals",
    "fullband_parameters",
    "load_compare_config",
    "parse_algorithms",
    "running_attenuation_db",
]

ALGORITHMS = RUN_ALGORITHMS
"""The algorithms :func:`compare` runs (default: all, in this order)."""

FULLBAND = ("fxrls_oracle", "fxrls", "fxlms")
"""The full-band baselines (:func:`~freqsep.application.baselines.fullband_graph`)."""

DEFAULT_TAPS = 64
"""Controller taps per actuator of the full-band baselines (``[compare] n_taps``)."""

BOUND_TAPS = (16, 64)
"""Taps per actuator of the two full-band causal FIR bounds (``bounds_db.fullband_causal_<L>``)."""

_MODEL_TAPS = 64  # fullband_graph's defaults, for the parameter count
_MODEL_DELAY = 1

COMPARE_KEYS = {
    "algorithms": "algorithms to run (list of names; default all: "
    + ", ".join(ALGORITHMS)
    + "); --algorithms overrides it",
    "repeats": "timed runs per algorithm, ns_per_sample their median (default 1); "
    "--repeats overrides it",
    "n_taps": f"controller taps per actuator of the full-band baselines (default {DEFAULT_TAPS})",
    "lam": "forgetting factor of the full-band FxRLS, in (0, 1] (default 1)",
    "p0": "initial RLS covariance of the full-band FxRLS (default 1e3 oracle, 1 online)",
    "trace_max": "bound on the trace of the full-band FxRLS covariance (default 1e6)",
    "mu": "NLMS step of the full-band FxLMS, in (0, 2) (default 0.01)",
    "delta": "NLMS regularisation of the full-band FxLMS (default 1e-12)",
    "model_taps": "FIR taps of the online models of R (fxrls, fxlms; default 64)",
    "model_mu": "NLMS step of the online models, in (0, 2): one number or a table per "
    "actuator (default 1e-3)",
    "model_delay": "leading taps of the online models fixed at 0 (default 1)",
    "excitation": "std of the white excitation of online modelling, actuator units: one "
    "number or a table per actuator (default 1)",
    "modified": "modified filtered-x update (default: true oracle, false online)",
    "clean_error": "online: remove the excitation's estimated share from the controller's "
    "error (default true)",
    "start": "first sample the full-band controller adapts (default 0 oracle, "
    "2 model_taps / model_mu online)",
    "delayless_update": "delayless: how the region parts adapt, 'rls' (filtered-x RLS in "
    "each region's band basis, the default) or 'nlms'",
    "delayless_lam": "delayless RLS: forgetting factor per update, in (0, 1] "
    f"(default {DELAYLESS_LAM})",
    "delayless_p0": f"delayless RLS: initial covariance in units of the inverse regressor power "
    f"(default {DELAYLESS_P0:g})",
    "delayless_every": f"delayless RLS: samples between two updates (default {DELAYLESS_EVERY})",
    "delayless_mu": f"delayless NLMS: step of the region parts, in (0, 2) (default {DELAYLESS_MU})",
    "delayless_leak": f"delayless NLMS: leak per unit step, >= 0 (default {DELAYLESS_LEAK})",
    "delayless_dwell": "delayless: samples of control before the next region's identification "
    f"(default {DELAYLESS_DWELL:,})",
    "delayless_watch": "delayless: the parts take FREQ_SEPA's band watch, probes and PlantWatch "
    f"(default {str(DELAYLESS_WATCH).lower()})",
    "delayless_recheck": "delayless, with the watch: good supervision windows after which a "
    f"part's supervisor probes anyway, 0 for never (default {DELAYLESS_RECHECK})",
}
"""Keys of a config's ``[compare]`` table (the full-band options are
:func:`~freqsep.application.baselines.fullband_graph`'s keyword arguments)."""

_WHOLE = {
    "repeats": 1,
    "n_taps": 1,
    "model_taps": 1,
    "model_delay": 0,
    "start": 0,
    "delayless_dwell": 1,
    "delayless_every": 1,
    "delayless_recheck": 0,
}
_POSITIVE = {"p0", "trace_max", "delta", "delayless_p0"}
_OPEN_TWO = {"mu", "delayless_mu"}
_DELAYLESS_KEYS = {
    k: k.removeprefix("delayless_") for k in COMPARE_KEYS if k.startswith("delayless_")
}
_PER_ACTUATOR = {"model_mu": "step", "excitation": "level"}
_FLAGS = {"modified", "clean_error", "delayless_watch"}


class CompareError(ConfigError):
    """A mistake in a comparison's options (algorithm names, ``[compare]`` keys)."""


# -- options ---------------------------------------------------------------------------------


def parse_algorithms(value: str | Sequence[str] | None, key: str = "--algorithms") -> tuple:
    """Algorithm names from ``"a,b"`` or a list, checked against :data:`ALGORITHMS` (order
    kept, duplicates dropped); ``None`` gives all of them."""
    if value is None:
        return ALGORITHMS
    if isinstance(value, str):
        names = [x.strip() for x in value.split(",")]
    elif isinstance(value, (list, tuple)) and all(isinstance(x, str) for x in value):
        names = [x.strip() for x in value]
    else:
        raise CompareError(f"{key}: a list of algorithm names, got {value!r}")
    names = [x for x in names if x]
    if not names:
        raise CompareError(f"{key}: no algorithm given; valid: {', '.join(ALGORITHMS)}")
    for name in names:
        if name not in ALGORITHMS:
            raise CompareError(f"{key}: unknown algorithm {name!r}; valid: {', '.join(ALGORITHMS)}")
    return tuple(dict.fromkeys(names))


def _compare_options(t: Any, actuators: Sequence[str], where: str) -> dict[str, Any]:
    """``[compare]`` checked: ``{"algorithms": tuple | None, <fullband_graph kwargs>}``."""
    _unknown(t, set(COMPARE_KEYS), where, "compare.")
    out: dict[str, Any] = {"algorithms": None}
    for key, value in t.items():
        name = f"compare.{key}"
        if key == "algorithms":
            out[key] = parse_algorithms(value, name)
        elif key in _WHOLE:
            out[key] = _whole(value, name, where, _WHOLE[key])
        elif key in _FLAGS:
            out[key] = _flag(value, name, where)
        elif key in _PER_ACTUATOR:
            out[key] = _per_actuator(value, name, actuators, where, key == "model_mu")
        elif key == "delayless_update":
            if value not in DELAYLESS_UPDATES:
                raise CompareError(
                    f"{where}: {name} must be one of "
                    f"{', '.join(map(repr, DELAYLESS_UPDATES))}, got {value!r}"
                )
            out[key] = value
        else:
            v = float(_number(value, name, where))
            if key in ("lam", "delayless_lam") and not 0 < v <= 1:
                raise CompareError(f"{where}: {name} must be in (0, 1], got {value!r}")
            if key in _OPEN_TWO and not 0 < v < 2:
                raise CompareError(f"{where}: {name} must be in (0, 2), got {value!r}")
            if key in _POSITIVE and not v > 0:
                raise CompareError(f"{where}: {name} must be > 0, got {value!r}")
            out[key] = v
    if out.get("model_delay", _MODEL_DELAY) >= out.get("model_taps", _MODEL_TAPS):
        raise CompareError(
            f"{where}: compare.model_delay must be below compare.model_taps, got "
            f"{out.get('model_delay', _MODEL_DELAY)} >= {out.get('model_taps', _MODEL_TAPS)}"
        )
    return out


def _per_actuator(
    value: Any, name: str, actuators: Sequence[str], where: str, step: bool
) -> float | dict[str, float]:
    def one(v: Any, key: str) -> float:
        x = float(_number(v, key, where))
        if step and not 0 < x < 2:
            raise CompareError(f"{where}: {key} must be in (0, 2), got {v!r}")
        if not step and x < 0:
            raise CompareError(f"{where}: {key} must be >= 0, got {v!r}")
        return x

    if isinstance(value, dict):
        unknown = sorted(set(value) - set(actuators))
        if unknown:
            raise CompareError(
                f"{where}: {name}.{unknown[0]}: unknown actuator; the drive has: "
                f"{', '.join(actuators)}"
            )
        missing = [a for a in actuators if a not in value]
        if missing:
            raise CompareError(f"{where}: {name}: no value for actuator {missing[0]!r}")
        return {a: one(value[a], f"{name}.{a}") for a in actuators}
    return one(value, name)


def load_compare_config(
    config: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> tuple[RunConfig, dict[str, Any]]:
    """A config file (``None``: the built-in run) as ``(RunConfig, [compare] options)``.

    The ``[compare]`` table (:data:`COMPARE_KEYS`) is taken out before the rest is read as
    ``freqsep run`` reads it; ``overrides`` are dotted keys as ``--set`` gives them
    (``compare.n_taps`` included). Mistakes raise :class:`~freqsep.application.config.
    ConfigError` naming the file and the key.
    """
    import copy

    if config is None:
        table, base, source = copy.deepcopy(BUILTIN), Path.cwd(), "<built-in>"
    else:
        path = Path(config)
        table = read_toml(path, "configuration file")[1]
        base, source = path.parent, str(path)
    table = apply_overrides(dict(table), overrides)
    compare_t = table.pop("compare", {})
    cfg = from_table(table, base=base, source=source)
    options = _compare_options(compare_t, list(cfg.spec.actuator_names), source)
    return cfg, options


def _resolve_config(config: Any, overrides: Mapping[str, Any]) -> tuple[RunConfig, dict]:
    """``config`` (a path, ``None``, a RunConfig or a FreqSepSpec) with ``overrides``."""
    from .api import _config

    if config is None or isinstance(config, (str, Path)):
        return load_compare_config(config, overrides)
    cfg = _config(config)
    extra = sorted(set(overrides) - {"samples", "seed"})
    if extra:
        raise CompareError(
            f"override {extra[0]!r}: only samples and seed apply to a RunConfig or FreqSepSpec "
            "(give a config path to override other keys)"
        )
    if overrides:
        top = {
            k: _whole(v, k, cfg.source, 1 if k == "samples" else 0) for k, v in overrides.items()
        }
        cfg = dataclasses.replace(cfg, spec=cfg.spec.with_(**top))
    return cfg, {"algorithms": None}


# -- measures --------------------------------------------------------------------------------


def fullband_parameters(
    algorithm: str,
    n_act: int,
    n_taps: int = DEFAULT_TAPS,
    model_taps: int = _MODEL_TAPS,
    model_delay: int = _MODEL_DELAY,
) -> int:
    """Adapted parameters of a full-band baseline: ``n_act n_taps`` controller taps, plus
    ``n_act (model_taps - model_delay)`` adapted model taps with online modelling
    (``"fxrls"``, ``"fxlms"``; the first ``model_delay`` taps are fixed at 0)."""
    if algorithm not in FULLBAND:
        raise CompareError(f"algorithm {algorithm!r} is not one of {', '.join(FULLBAND)}")
    online = algorithm != "fxrls_oracle"
    return n_act * n_taps + (n_act * (model_taps - model_delay) if online else 0)


# -- the comparison --------------------------------------------------------------------------


def draw_signals(cfg: RunConfig, chunk: int = 262_144) -> tuple[np.ndarray, np.ndarray]:
    """``a`` and ``d`` of the config's scenario, the arrays :func:`compare` runs every
    algorithm on, as :func:`~freqsep.application.experiment.
    run_experiment` draws them (the same stream, prepared, read in the same chunks)."""
    spec = cfg.spec
    n = int(spec.samples)
    stream = scenario_stream(spec)
    a, d = np.empty(n), np.empty(n)
    k = 0
    while k < n:
        m = min(chunk, n - k)
        sig = stream.next(m)
        a[k : k + m], d[k : k + m] = sig.a, sig.d
        k += m
    return a, d


def _bounds(cfg: RunConfig, a: np.ndarray, d: np.ndarray, start: int) -> dict[str, float]:
    """``bounds_db`` over the rows ``[start, n)`` (see the module docstring)."""
    from .builder import region_filters

    spec = cfg.spec
    bank, edges = region_filters(spec)
    skip = cfg.evaluation.startup_filters * bank.shape[1]
    settings = dataclasses.replace(
        cfg.evaluation,
        bound_min_samples=1,  # the window itself, however short
        startup_filters=0 if start >= skip else cfg.evaluation.startup_filters,
    )
    models = [lti.as_model(spec.actuators[x], fs=spec.fs) for x in spec.actuator_names]
    n_reg = len(spec.regions)
    out: dict[str, float] = {}
    for taps in BOUND_TAPS:
        ev = evaluation.RunEvaluator(
            fs=spec.fs,
            bank=bank,
            bands=edges,
            region_actuator=spec.region_actuator_index(),
            actuators=models,
            n_taps=spec.regions[0].n_q,
            n=d.size,
            settings=dataclasses.replace(settings, fullband_taps=taps),
        )
        for k in range(0, d.size, 262_144):
            s = slice(k, k + 262_144)
            ev.update(a[s], d[s], d[s], -1)
        with np.errstate(divide="ignore", invalid="ignore"):  # errors against zero taps
            res = ev.result(-1, [(np.zeros(2), np.ones(1))] * n_reg, [np.zeros(1)] * n_reg)
        if res.window.start != start:  # pragma: no cover - the windows are one convention
            raise RuntimeError(f"bound window {res.window.start} != {start}")
        out.setdefault("structure", float(res.structure.reduction_db))
        out[f"fullband_causal_{taps}"] = float(res.fullband.reduction_db)
    return out


def _timed_run(graph, n: int, algorithm: str):
    """``(simulation, records, seconds)``: ``graph`` compiled (or loaded from the cache) and
    then run for ``n`` samples, the run alone timed; a stop names the algorithm."""
    sim = graph.compile()
    sim.run(0)
    t0 = time.perf_counter()
    try:
        rec = sim.run(n)
    except NonFiniteError as exc:
        raise NonFiniteError(
            f"{algorithm}: {exc}", block=exc.block, port=exc.port, sample=exc.sample
        ) from None
    return sim, rec, time.perf_counter() - t0


def _run_delayless(
    cfg: RunConfig, a: np.ndarray, d: np.ndarray, options: Mapping[str, Any]
) -> tuple[np.ndarray, dict]:
    from .builder import frequency_separation
    from .delayless import delayless_spec

    kw = {_DELAYLESS_KEYS[k]: v for k, v in options.items() if k in _DELAYLESS_KEYS}
    spec = delayless_spec(cfg.spec, taps=int(options.get("n_taps", DEFAULT_TAPS)), **kw)
    built = frequency_separation(spec, a, d)
    sim, rec, seconds = _timed_run(built.graph, a.size, "delayless")
    parts = [built.graph.blocks[built.names.controller(i)] for i in range(len(spec.regions))]
    info = {
        "ns_per_sample": 1e9 * seconds / a.size,
        # the identifiers' parameters, and per region part its basis coefficients (RLS) or
        # its taps (NLMS)
        "adapted_parameters": int(
            sum(x.n_a + x.n_b + x.n_m for x in spec.regions)
            + sum(
                c.state["coef"].size
                if isinstance(c, blocks.DelaylessRegionFxRLS)
                else c.state["theta"].size
                for c in parts
            )
        ),
        "sim": sim,
        "built": built,
        "schedule_end": int(
            spec.schedule.listen
            + len(spec.regions) * (spec.schedule.warmup + spec.schedule.max_dwell)
        ),
    }
    return np.asarray(rec[built.names.probe("pes")], dtype=np.float64), info


def _repeat_timings(sims: Mapping[str, Any], names: Sequence[str], n: int, rounds: int):
    """``{name: [ns per sample of each round]}``: every simulation ``(sim, inputs)`` reset and
    run for ``n`` samples once per round (``inputs`` streamed in, or ``None``), the rounds in
    alternating order of ``names``."""
    ns: dict[str, list[float]] = {name: [] for name in names}
    for r in range(rounds):
        for name in names if r % 2 == 0 else names[::-1]:
            sim, inputs = sims[name]
            sim.reset()
            t0 = time.perf_counter()
            sim.run(n, inputs=inputs)
            ns[name].append(1e9 * (time.perf_counter() - t0) / n)
    return ns


def _run_freqsep(cfg: RunConfig, a: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, dict]:
    from .api import run

    res = run(cfg, signals={"a": a, "d": d, "fs": cfg.spec.fs}, save_signals=True)
    e = np.array(res.signals["e"], dtype=np.float64)
    exp = res.experiment
    n = int(res.metrics["samples"])
    info = {
        "ns_per_sample": 1e9 * float(res.metrics["simulation_seconds"]) / n,
        "sim": exp.simulation,
        "inputs": {"a": a, "d": d},
        "adapted_parameters": int(
            sum(np.size(t) for t in exp.theta_s)
            + sum(np.size(t) for t in exp.theta_q)
            + _joint_model_taps(cfg.spec, n)
        ),
    }
    return e, info


def _joint_model_taps(spec, n: int) -> int:
    """The joint phase's cross-correlation FIR models (``reference_taps`` per region), if any."""
    s = spec.schedule
    return len(spec.regions) * s.reference_taps if s.joint_samples(n) > 0 else 0


P0_ORACLE = 30.0
"""Default ``p0`` of the oracle FxRLS: ``P0_ORACLE / x_power`` (see :func:`_scales`)."""

P0_ONLINE = 0.03
"""Default ``p0`` of the online FxRLS: ``P0_ONLINE / x_power``."""

EXCITATION_SHARE = 0.1
"""Default excitation std of online modelling: ``EXCITATION_SHARE std(d) / ||r_act||_2``."""

_SCALE_SAMPLES = 1 << 17


def _scales(cfg: RunConfig, a: np.ndarray, d: np.ndarray) -> dict[str, Any]:
    """The drive's scales that set the full-band defaults not given in ``[compare]``.

    With ``x_act = R_act a`` (the filtered references) and ``r_act`` the impulse response of
    ``R_act`` (4096 samples), over the first ``min(n, 2^17)`` samples::

        x_power      = mean_act var(x_act)
        p0           = P0_ORACLE / x_power (oracle), P0_ONLINE / x_power (online FxRLS)
        excitation_act = EXCITATION_SHARE std(d) / ||r_act||_2

    so that ``p0 var(x)`` and the excitation's share of the PES (``std(R_act v_act) / std(d)``
    = 0.1 for white ``v_act``) do not depend on the drive's units; on the paper's models
    these are about :func:`~freqsep.application.baselines.fullband_graph`'s own defaults
    (``p0`` 1e3 / 1, ``excitation`` 1), which the built-in drive (PES in nm, commands in
    1e-7 / 1e-8 input units, ``var(x)`` 5000 times larger) would not tolerate. A calibration
    from the true models: it sets levels, the algorithms still learn R themselves.
    """
    spec = cfg.spec
    m = min(a.size, _SCALE_SAMPLES)
    imp = np.zeros(4096)
    imp[0] = 1.0
    powers, levels = [], {}
    sd = float(np.std(d[:m]))
    for act in spec.actuator_names:
        model = lti.as_model(spec.actuators[act], fs=spec.fs)
        powers.append(float(np.var(model.simulate(a[:m]))))
        norm = float(np.linalg.norm(model.simulate(imp)))
        levels[act] = EXCITATION_SHARE * sd / norm if norm > 0 else 1.0
    x_power = float(np.mean(powers))
    return {"x_power": x_power if x_power > 0 else 1.0, "excitation": levels}


def _run_fullband(
    cfg: RunConfig, algorithm: str, a: np.ndarray, d: np.ndarray, options: Mapping[str, Any]
) -> tuple[np.ndarray, dict]:
    from .baselines import fullband_graph

    spec = cfg.spec
    acts = {x: spec.actuators[x] for x in spec.actuator_names}
    kw = {
        k: v
        for k, v in options.items()
        if k not in ("algorithms", "repeats") and k not in _DELAYLESS_KEYS
    }
    kw.setdefault("n_taps", DEFAULT_TAPS)
    online = algorithm != "fxrls_oracle"
    scale = _scales(cfg, a, d)
    if "p0" not in kw and algorithm != "fxlms":
        kw["p0"] = (P0_ONLINE if online else P0_ORACLE) / scale["x_power"]
    if "excitation" not in kw and online:
        kw["excitation"] = scale["excitation"]
    fg = fullband_graph(
        acts, a, d, algorithm=algorithm, fs=spec.fs, seed=spec.seed, record_every=1000, **kw
    )
    sim, rec, seconds = _timed_run(fg.graph, a.size, algorithm)
    info = {
        "ns_per_sample": 1e9 * seconds / a.size,
        "sim": sim,
        "adapted_parameters": fullband_parameters(
            algorithm,
            len(acts),
            kw["n_taps"],
            kw.get("model_taps", _MODEL_TAPS),
            kw.get("model_delay", _MODEL_DELAY),
        ),
    }
    return np.asarray(rec[fg.pes], dtype=np.float64), info


def compare(
    config: Any = None,
    algorithms: str | Sequence[str] | None = None,
    out: str | Path | None = None,
    samples: int | None = None,
    *,
    seed: int | None = None,
    options: Mapping[str, Any] | None = None,
    overrides: Mapping[str, Any] | None = None,
    figure: bool = True,
    say: Callable[[str], Any] | None = None,
    chunk: int = 262_144,
    repeats: int | None = None,
) -> dict[str, Any]:
    """Run ``algorithms`` (names of :data:`ALGORITHMS`, a list or ``"a,b"``; default the
    config's ``[compare] algorithms`` or all) on one draw of ``config``'s signals.

    ``config``: a TOML path or ``None`` (the built-in run), read with its ``[compare]`` table
    (:func:`load_compare_config`), or a :class:`~freqsep.application.config.RunConfig` /
    :class:`~freqsep.application.spec.FreqSepSpec` (then no ``[compare]`` table). ``samples``,
    ``seed``, ``overrides`` (dotted keys): as ``freqsep run``'s ``--samples``, ``--seed`` and
    ``--set``; ``options``: full-band options over the ``[compare]`` table's
    (:data:`COMPARE_KEYS`). ``out``: a folder to write ``compare.json`` (and, with ``figure``,
    ``compare.png``) to; ``None`` writes nothing. ``say``: called with progress lines.
    ``repeats``: timed runs per algorithm for ``ns_per_sample`` (the median; default the
    ``[compare]`` table's ``repeats``, else 1).

    Returns (and writes) ``{"algorithms": {name: {"attenuation_db": {"total", "per_band"},
    "bounds_db": {"structure", "fullband_causal_16", "fullband_causal_64"}, "ns_per_sample",
    "adapted_parameters", "converge_samples"}}}``; the definitions are in the module
    docstring. The evaluation window is ``[int(fallback_start n), n)``: the last quarter of
    the run by default, the same for every algorithm.
    """
    say = say or (lambda text: None)
    if repeats is not None and (
        isinstance(repeats, bool) or not isinstance(repeats, (int, np.integer)) or repeats < 1
    ):
        raise ConfigError(f"compare: repeats must be a whole number >= 1, got {repeats!r}")
    ov = dict(overrides or {})
    if samples is not None:
        ov["samples"] = samples
    if seed is not None:
        ov["seed"] = seed
    cfg, opts = _resolve_config(config, ov)
    names = parse_algorithms(algorithms if algorithms is not None else opts["algorithms"])
    if options:
        given = dict(options)
        checked = _compare_options(
            {k: v for k, v in given.items()}, list(cfg.spec.actuator_names), "options"
        )
        opts.update({k: v for k, v in checked.items() if k in given})
    repeats = int(opts.get("repeats", 1)) if repeats is None else int(repeats)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
    spec = cfg.spec
    n, fs = int(spec.samples), float(spec.fs)
    say(
        f"freqsep compare: {spec.name} ({cfg.source}), {n:,} samples at {fs:g} Hz, "
        f"{', '.join(names)}"
    )
    say("preparing the signals ...")
    a, d = draw_signals(cfg, chunk)
    start = evaluation.evaluation_window(n, -1, cfg.evaluation).start
    w = slice(start, n)
    say("computing the least-squares bounds ...")
    bounds = _bounds(cfg, a, d, start)
    from .builder import region_filters

    edges = region_filters(spec)[1]
    nperseg = cfg.evaluation.welch_nperseg
    rows: dict[str, dict[str, Any]] = {}
    curves: dict[str, Any] = {}
    timed: dict[str, Any] = {}
    for name in names:
        say(f"running {name} (compiling or loading it first) ...")
        if name == "freqsep":
            e, info = _run_freqsep(cfg, a, d)
        elif name == "delayless":
            e, info = _run_delayless(cfg, a, d, opts)
            if info["schedule_end"] > start:
                say(
                    f"delayless: warning: its schedule (identification and start-up of every "
                    f"region) ends at sample {info['schedule_end']:,}, after the evaluation "
                    f"window starts ({start:,}): its figures include the identification"
                )
        else:
            e, info = _run_fullband(cfg, name, a, d, opts)
        if repeats > 1:  # kept (with their records) only to be timed again
            timed[name] = (info["sim"], info.get("inputs"))
        k, r = running_attenuation_db(d, e, CONVERGE_WINDOW)
        with np.errstate(divide="ignore", invalid="ignore"):
            per_band = evaluation.band_reduction_db(d[w], e[w], fs, edges, nperseg)
            total = evaluation.power_reduction_db(d[w], e[w])
        rows[name] = {
            "attenuation_db": {"total": float(total), "per_band": [float(x) for x in per_band]},
            "bounds_db": dict(bounds),
            "ns_per_sample": float(info["ns_per_sample"]),
            "adapted_parameters": int(info["adapted_parameters"]),
            "converge_samples": converge_samples(k, r, CONVERGE_TOL_DB),
        }
        step = max(1, k.size // 4000)
        acc = evaluation.WelchAccumulator(fs, nperseg)
        acc.update(e[w])
        curves[name] = (k[::step], r[::step], acc.psd())
    if repeats > 1:
        say(f"timing: {repeats - 1} more runs of each algorithm, interleaved ...")
        for name, ns in _repeat_timings(timed, names, n, repeats - 1).items():
            runs = [rows[name]["ns_per_sample"], *ns]
            rows[name]["ns_per_sample"] = float(np.median(runs))
            say(f"  {name}: " + " / ".join(f"{x:,.0f}" for x in runs) + " ns/sample")
    result = {"algorithms": rows}
    if out is not None:
        from .files import write_atomic

        text = json.dumps(result, indent=2, allow_nan=False) + "\n"
        write_atomic(out / "compare.json", text)
        if figure:
            acc = evaluation.WelchAccumulator(fs, nperseg)
            acc.update(d[w])
            fig = compare_figure(
                curves, acc.psd(), fs, (start, n), bounds, _unit(cfg), spec.name, edges
            )
            fig.savefig(out / "compare.png", dpi=110)
    return result


def _unit(cfg: RunConfig) -> str:
    return str(getattr(cfg, "pes_unit", None) or "PES units")


COLORS = {
    "freqsep": "tab:red",
    "fxrls_oracle": "tab:green",
    "fxrls": "tab:purple",
    "fxlms": "tab:orange",
    "delayless": "tab:cyan",
}


def compare_figure(
    curves: Mapping[str, Any],
    uncontrolled_psd: tuple[np.ndarray, np.ndarray],
    fs: float,
    window: tuple[int, int],
    bounds: Mapping[str, float],
    unit: str,
    name: str,
    edges: Sequence[tuple[float, float]] = (),
):
    """The comparison figure (matplotlib, Agg; no pyplot state): top, the running
    attenuation (:func:`running_attenuation_db`) of every algorithm against time, with the
    bounds and the evaluation window; bottom, the Welch PSD of each algorithm's PES over the
    window and of the uncontrolled PES ``d``. ``curves[name] = (k, r, (f, S_ee))``."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 8), layout="constrained")
    ax_t, ax_f = fig.subplots(2, 1)
    lo, hi = window
    ax_t.axvspan(lo / fs, hi / fs, color="0.93", zorder=0, label="evaluation window")
    ys = []
    for alg, (k, r, _) in curves.items():
        ax_t.plot(k / fs, r, lw=0.9, color=COLORS.get(alg), label=alg)
        ys.append(r)
    for key, ls in (("structure", ":"), ("fullband_causal_64", "--")):
        if key in bounds and np.isfinite(bounds[key]):
            ax_t.axhline(bounds[key], color="0.35", ls=ls, lw=0.9, label=f"{key} bound")
            ys.append(np.array([bounds[key]]))
    v = np.concatenate([np.ravel(y) for y in ys]) if ys else np.zeros(1)
    v = v[np.isfinite(v)]
    if v.size:
        ax_t.set_ylim(max(float(v.min()), float(np.percentile(v, 1)) - 3.0) - 1.0, v.max() + 1.5)
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel(f"PES power reduction [dB]\n(sliding {CONVERGE_WINDOW:,} samples)")
    ax_t.set_title(f"{name}: running attenuation (positive = less PES power)")
    ax_t.grid(alpha=0.3)
    ax_t.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    f, s_dd = uncontrolled_psd
    with np.errstate(divide="ignore"):
        ax_f.semilogx(f[1:], 10 * np.log10(s_dd[1:]), color="tab:blue", lw=1.0, label="no control")
        for alg, (_, _, (fe, s_ee)) in curves.items():
            ax_f.semilogx(fe[1:], 10 * np.log10(s_ee[1:]), lw=0.9, color=COLORS.get(alg), label=alg)
    for i, (b_lo, _) in enumerate(edges):
        if b_lo > 0:
            ax_f.axvline(
                b_lo, color="0.6", lw=0.8, ls=":", label="region edges" if i == 1 else None
            )
    if f.size > 1:
        ax_f.set_xlim(f[1], fs / 2)
    ax_f.set_xlabel("frequency [Hz]")
    ax_f.set_ylabel(f"PSD [dB re 1 {unit}^2/Hz]")
    ax_f.set_title(f"PES power spectral density (Welch), evaluation window: samples {lo:,}-{hi:,}")
    ax_f.grid(alpha=0.3, which="both")
    ax_f.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    return fig


def compare_table(result: Mapping[str, Any], fs: float | None = None) -> str:
    """The comparison as a text table, one row per algorithm, bounds on the first line."""
    rows = result["algorithms"]
    if not rows:
        return "  (no algorithms)"
    b = next(iter(rows.values()))["bounds_db"]
    lines = [
        f"  bounds: structure {b['structure']:+.2f} dB, full-band causal FIR "
        f"16 taps {b['fullband_causal_16']:+.2f} dB, 64 taps {b['fullband_causal_64']:+.2f} dB"
    ]
    head = (
        f"  {'algorithm':<13} {'total':>8}  {'per band [dB]':<30} {'ns/sample':>10} "
        f"{'params':>7} {'converged at':>14}"
    )
    lines += [head, "  " + "-" * (len(head) - 2)]
    for name, r in rows.items():
        att = r["attenuation_db"]
        bands = " ".join(f"{x:+.2f}" for x in att["per_band"])
        conv = f"{r['converge_samples']:,}"
        if fs:
            conv += f" ({r['converge_samples'] / fs:.2f} s)"
        lines.append(
            f"  {name:<13} {att['total']:+7.2f}  {bands:<30} {r['ns_per_sample']:10.1f} "
            f"{r['adapted_parameters']:7d} {conv:>14}"
        )
    return "\n".join(lines)


def main_say(quiet: bool) -> Callable[[str], None]:
    """Progress lines to stderr (nothing when ``quiet``)."""
    return (lambda text: None) if quiet else (lambda text: print(text, file=sys.stderr))
