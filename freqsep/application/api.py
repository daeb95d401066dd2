"""The public run-and-evaluate API: :func:`run`, :func:`evaluate` and :class:`Result`
(``freqsep.run``, ``freqsep.evaluate``, ``freqsep.Result``).

``run(config_or_spec, signals=None)`` runs FREQ_SEPA as ``freqsep run`` does, on the config's
own scenario or on given signals (the accelerometer ``a`` and the PES without feed-forward
``d``, as arrays or files); ``evaluate(spec, signals, e)`` measures any PES record ``e``
against the same bounds (the least-squares optima of the configured structure and of a
full-band FIR, from the true models on the same ``a`` and ``d``).
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
import weakref
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import RunConfig, default_config, load_config
from .spec import FreqSepSpec, SpecError

__all__ = ["run", "evaluate", "Result", "SIGNAL_NAMES"]

SIGNAL_NAMES = ("a", "d", "vib", "rro", "nrro")
"""Signals ``run`` takes from ``signals``: ``a`` and ``d`` required, the others optional
(``rro`` and ``nrro`` are added to ``d``)."""


@dataclass
class Result:
    """What :func:`run` returns.

    * ``metrics``: the ``metrics.json`` dict of the run (schema:
      :data:`~freqsep.application.experiment.METRICS_SCHEMA`);
    * ``signals``: with ``save_signals``, the saved ``signals.npz`` as a dict of arrays
      (memory-mapped from the file): ``a``, ``d``, ``e``, ``u_<actuator>``, and the numbers
      ``fs`` and ``eval_start``; else ``None``;
    * ``signals_path``: where that file is (a temporary folder removed with the Result when
      ``save_signals=True``);
    * ``config``: the :class:`~freqsep.application.config.RunConfig` that ran;
    * ``experiment``: the full :class:`~freqsep.application.experiment.ExperimentResult`
      (records, spectra, traces; what the figures are drawn from).
    """

    metrics: dict[str, Any]
    config: RunConfig
    experiment: Any = field(repr=False, default=None)
    signals: dict[str, Any] | None = field(repr=False, default=None)
    signals_path: Path | None = None


def _config(config_or_spec: Any, evaluation: Any = None) -> RunConfig:
    if config_or_spec is None:
        cfg = default_config()
    elif isinstance(config_or_spec, RunConfig):
        cfg = config_or_spec
    elif isinstance(config_or_spec, FreqSepSpec):
        cfg = RunConfig(config_or_spec, source="<spec>")
    elif isinstance(config_or_spec, (str, Path)):
        cfg = load_config(config_or_spec)
    else:
        raise SpecError(
            "config_or_spec: must be a TOML path, a RunConfig or a FreqSepSpec, got "
            f"{type(config_or_spec).__name__}"
        )
    if evaluation is not None:
        cfg = dataclasses.replace(cfg, evaluation=evaluation)
    return cfg


def _entries(signals: Any, names: tuple[str, ...]) -> dict[str, Any]:
    """The named entries of a mapping (dict, ``np.load`` result) or an object's attributes."""
    out = {}
    if isinstance(signals, Mapping) or (
        hasattr(signals, "keys") and hasattr(signals, "__getitem__")
    ):
        keys = set(signals.keys())
        for name in names:
            if name in keys:
                out[name] = signals[name]
    else:
        for name in names:
            v = getattr(signals, name, None)
            if v is not None:
                out[name] = v
    return out


def _resolve(name: str, value: Any) -> Any:
    """An entry as an array-like: arrays as they are, files opened (memory-mapped if possible)."""
    from ..library.signals_io import SignalsIOError, open_array, open_arrays

    if not isinstance(value, (str, Path)):
        return value
    try:
        arrays = open_arrays(value, [name])
        if len(arrays) == 1 and Path(value).suffix.lower() != ".csv":
            return open_array(value)
        return open_array(value, name)
    except SignalsIOError as exc:
        raise SpecError(f"signals.{name}: {exc}") from None


def _scenario(signals: Any, loop: bool = False):
    """``signals`` (a file path, or a mapping / object holding ``a`` and ``d``) as a scenario."""
    from ..library.scenario import ArrayScenario, FileScenario

    if isinstance(signals, (str, Path)):
        return FileScenario(path=str(signals), loop=loop)
    entries = _entries(signals, (*SIGNAL_NAMES, "fs"))
    missing = [s for s in ("a", "d") if s not in entries]
    if missing:
        raise SpecError(
            f"signals: no {missing[0]!r}; give a mapping or an object holding 'a' (accelerometer) "
            "and 'd' (PES without feed-forward), as arrays or file paths, or a signal file"
        )
    fs = entries.pop("fs", None)
    if fs is not None:
        fs = float(np.asarray(fs).reshape(-1)[0])
    arrays = {k: _resolve(k, v) for k, v in entries.items()}
    return ArrayScenario(arrays, fs=fs, loop=loop)


def _signals_file(save_signals: Any) -> tuple[Path | None, Any]:
    """The ``signals.npz`` path to write and, for ``True``, the temporary folder holding it."""
    if save_signals is None or save_signals is False:
        return None, None
    if save_signals is True:
        folder = Path(tempfile.mkdtemp(prefix="freqsep-signals-"))
        return folder / "signals.npz", folder
    path = Path(save_signals)
    if path.suffix.lower() != ".npz":
        path = path / "signals.npz"
    return path, None


def load_signals(path: str | Path) -> dict[str, Any]:
    """A saved ``signals.npz`` as a dict: arrays memory-mapped, ``fs`` a float and
    ``eval_start`` an int."""
    from ..library.signals_io import open_arrays

    out = {}
    for key, v in open_arrays(path).items():
        if isinstance(v, np.ndarray) and v.ndim == 0:
            v = v.item()
        out[key] = v
    return out


def run(
    config_or_spec: Any = None,
    signals: Any = None,
    *,
    samples: int | None = None,
    loop: bool = False,
    save_signals: bool | str | Path = False,
    evaluation: Any = None,
    progress: bool = False,
) -> Result:
    """Run FREQ_SEPA and evaluate it: what ``freqsep run`` does, from Python.

    ``config_or_spec``: a TOML path, a :class:`~freqsep.application.config.RunConfig`, or a
    :class:`~freqsep.application.spec.FreqSepSpec` (``None``: the built-in run).
    ``signals``: optional, replaces the config's vibration scenario: a signal file (``.npz``,
    ``.mat``, ``.csv`` holding ``a`` and ``d``), or a mapping / object holding ``a``
    (accelerometer) and ``d`` (PES without feed-forward), optionally ``vib``, ``rro``,
    ``nrro`` (added to ``d``) and ``fs`` (checked against the models'), each an array or a
    file path (``.npy`` memory-mapped). They are used exactly (float64) and streamed, so memory
    stays flat for memory-mapped records. The run is then as long as the record, unless
    ``samples`` is given (longer only with ``loop=True``). ``save_signals``: ``True`` keeps
    the run's signals in ``Result.signals`` (in a temporary file); a path writes
    ``signals.npz`` there (a folder, or a path ending in ``.npz``). ``evaluation``: replaces
    the config's :class:`~freqsep.library.evaluation.EvaluationSettings`.
    """
    from .experiment import run_experiment

    cfg = _config(config_or_spec, evaluation)
    if cfg.algorithm != "freqsep":
        raise SpecError(
            f"algorithm = {cfg.algorithm!r}: run() runs FREQ_SEPA ('freqsep') only; run the "
            f"other algorithms with freqsep.application.compare.compare(config, "
            f"{cfg.algorithm!r}) or `freqsep run` / `freqsep compare`"
        )
    spec = cfg.spec
    if signals is not None:
        vib = _scenario(signals, loop)
        n = vib.samples if samples is None else samples
        if n > vib.samples and not loop:
            raise SpecError(
                f"samples: {n} but the signals hold {vib.samples} samples; pass loop=True to "
                "repeat them"
            )
        spec = spec.with_(vibration=vib, samples=int(n))
    elif samples is not None:
        spec = spec.with_(samples=samples)
    if spec is not cfg.spec:
        cfg = dataclasses.replace(cfg, spec=spec)
    path, folder = _signals_file(save_signals)
    try:
        res = run_experiment(cfg, progress=progress, save_signals=path)
    except BaseException:
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)
        raise
    try:
        from .notes import strict_metrics
    except ImportError:  # pragma: no cover - the strict-JSON module is optional here
        metrics = res.metrics
    else:
        metrics = strict_metrics(res.metrics)
    result = Result(metrics=metrics, config=cfg, experiment=res, signals_path=path)
    if path is not None:
        result.signals = load_signals(path)
    if folder is not None:
        weakref.finalize(result, shutil.rmtree, folder, True)
    return result


def evaluate(
    config_or_spec: Any,
    signals: Any,
    e: Any = None,
    *,
    eval_start: int | None = None,
    evaluation: Any = None,
    controller_taps: Any = None,
    region_models: Any = None,
) -> dict[str, Any]:
    """Evaluate a PES record ``e`` against the bounds of ``config_or_spec``'s structure.

    ``signals`` holds ``a`` and ``d`` (a mapping, an object, or a signal file such as a saved
    ``signals.npz``); ``e`` is the PES with feed-forward (an array or a file; default
    ``signals["e"]``). The window is ``[eval_start, end)`` (default ``signals["eval_start"]``
    when present, else the last quarter); the least-squares bounds use the same window (or
    the last ``evaluation.bound_min_samples`` if it is shorter), exactly as a run's
    ``metrics.json``. It runs :func:`freqsep.library.evaluation.evaluate_run`.

    Returns a dict with the keys of ``metrics.json`` that do not need the run: ``samples``,
    ``fs``, ``schedule.evaluated_from``, ``attenuation_db`` (``total``, ``per_band``),
    ``bounds_db`` (``structure``, ``fullband_causal``, ``fullband_taps``),
    ``fraction_of_structure_bound`` and per region ``band_hz``, ``actuator``,
    ``attenuation_db`` and ``theta_q_optimum``; with ``controller_taps`` (one list of taps per
    region) also the controller errors, with ``region_models`` (one ``(b, a)`` per region) the
    model errors.
    """
    from ..library import evaluation as ev_mod
    from ..library import lti
    from .builder import region_filters

    cfg = _config(config_or_spec, evaluation)
    spec = cfg.spec
    if isinstance(signals, (str, Path)):
        signals = load_signals(signals)
    entries = _entries(signals, ("a", "d", "e", "eval_start", "fs"))
    for name in ("a", "d"):
        if name not in entries:
            raise SpecError(f"signals: no {name!r} (need a and d, and e or the e argument)")
    if e is None:
        if "e" not in entries:
            raise SpecError("e: give the PES record e, or signals holding 'e'")
        e = entries["e"]
    fs = entries.get("fs")
    if fs is not None and abs(float(np.asarray(fs).reshape(-1)[0]) - spec.fs) > 1e-9 * spec.fs:
        raise SpecError(
            f"signals.fs: {float(np.asarray(fs).reshape(-1)[0]):g} Hz, not {spec.fs:g} Hz"
        )
    a, d, e = (
        np.asarray(_resolve(k, v)) for k, v in (("a", entries["a"]), ("d", entries["d"]), ("e", e))
    )
    if eval_start is None and "eval_start" in entries:
        eval_start = int(np.asarray(entries["eval_start"]).reshape(-1)[0])
    n_reg = len(spec.regions)
    H, edges = region_filters(spec)
    acts = spec.actuator_names
    ract = spec.region_actuator_index()
    n_q = spec.regions[0].n_q
    taps = controller_taps if controller_taps is not None else [np.zeros(n_q)] * n_reg
    models = region_models if region_models is not None else [(np.zeros(2), np.ones(1))] * n_reg
    try:
        with np.errstate(divide="ignore", invalid="ignore"):  # errors against zero taps: unused
            res = ev_mod.evaluate_run(
                a=a,
                d=d,
                e=e,
                fs=spec.fs,
                bank=H,
                bands=edges,
                region_actuator=ract,
                actuators=[lti.as_model(spec.actuators[x], fs=spec.fs) for x in acts],
                n_taps=n_q,
                done_at=-1 if eval_start is None else int(eval_start),
                region_models=models,
                controller_taps=taps,
                settings=cfg.evaluation,
            )
    except ValueError as exc:
        raise SpecError(f"evaluate: {exc}") from None
    regions = []
    for i, rev in enumerate(res.regions):
        row = {
            "band_hz": [float(x) for x in rev.band_hz],
            "actuator": spec.regions[i].actuator,
            "attenuation_db": rev.attenuation_db,
            "theta_q_optimum": [float(x) for x in res.structure.weights[i]],
        }
        if controller_taps is not None:
            row.update(
                controller_error_median=rev.controller.median_relative,
                controller_gain_error_db_max=rev.controller.max_abs_gain_db,
                controller_phase_error_deg_max=rev.controller.max_abs_phase_deg,
            )
        if region_models is not None:
            row["model_error_median"] = rev.model_error_median
        regions.append(row)
    struct = float(res.structure.reduction_db)
    return {
        "samples": int(d.size),
        "fs": spec.fs,
        "schedule": {"evaluated_from": res.window.start},
        "attenuation_db": {"total": float(res.total_db), "per_band": res.per_band_db},
        "bounds_db": {
            "structure": struct,
            "fullband_causal": float(res.fullband.reduction_db),
            "fullband_taps": cfg.evaluation.fullband_taps,
        },
        "fraction_of_structure_bound": float(res.total_db / struct) if struct > 0 else None,
        "regions": regions,
    }
