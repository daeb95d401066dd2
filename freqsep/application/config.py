"""TOML configuration of a FREQ_SEPA run: parsing into a :class:`FreqSepSpec`.

Schema (every key optional unless marked; see ``examples/*.toml``; ``freqsep config --list``
prints every key with its default and meaning, from :func:`describe_keys`)::

    name = "paper"            # run name
    samples = 2000000         # samples to simulate
    seed = 0                  # vibration, noise and excitation seed
    record_every = 100        # decimation of the coefficient probes
    fs = 41760.0              # checked against the models' sample rate

    [models]                  # where P, S_D and the actuators' R come from
    kind = "benchmark"        # "benchmark" (built-in drive), "mat" (authors' Model.mat), "tf"
    case = 2                  # benchmark: case 1..9
    path = "Model.mat"        # mat: path, relative to this file
    actuators = ["vcm", "ma"] # tf: actuator names; then [models.P], [models.S_D],
                              # [models."R:vcm"] ... each {num = [...], den = [...]} (z^-1 powers)
                              # or {sos = [[...], ...]}
    pes_unit = "nm"           # unit of the PES in figures (benchmark: nm; else "PES units")
    max_command = 1e6         # largest command level, actuator units: one number for all
                              # actuators or a table {vcm = 100.0, ma = 50.0}

    [bank]
    taps = 65                 # analysis filter length (64th order)
    bands = 4                 # uniform bands of the bank (explicit region edges lie on its grid)

    [regions]
    count = 4                 # uniform regions (or give edges_hz)
    edges_hz = [[0, 5220], [5220, 10440]]   # explicit region edges (needs bank.bands)
    actuator = ["vcm", "vcm", "ma", "ma"]   # one name for all, or one per region
    n_a = 5                   # each of these: one value for all regions, or a list
    n_b = 5
    n_m = 6
    n_q = 4
    lambda_s = 0.99999
    lambda_q = 0.99999
    p0_s = 1000.0
    p0_q = 100.0
    trace_max = 1e6
    excitation = [22.1, 65.3, 30.9, 2.6]   # or "auto" (the default)

    [schedule]                # see freqsep.application.ScheduleSpec
    mode = "sequential"       # or "tracking" (the built-in run's), "simultaneous"
    tracking = "joint"        # mode "tracking": the joint phase to the end, or "regions"
    listen = 20000            # samples of listening before anything starts
    warmup = 100000
    min_dwell = 150000
    max_dwell = 350000
    check_every = 20000
    tol = 0.01
    error = "subband"
    identify_during_control = false
    excite_during_control = false
    band_limited_excitation = false

    [vibration]               # see freqsep.library.scenario.VibrationScenario
    peaks_hz = [2000, 7000, 13000, 18000]
    q = 20.0

    [evaluation]              # see freqsep.library.evaluation.EvaluationSettings
    fullband_taps = 16        # length of the full-band FIR bound (per actuator)
    bound_min_samples = 400000  # least-squares bounds use at least this many samples

Values are checked by the type of the field they set (the dataclasses' annotations):

* a whole number (``samples``, ``seed``, ``n_a``, ``warmup``, ...) is a TOML integer; a float
  is accepted only when its value is integral (``samples = 2e6``), never ``1.5``, never a
  boolean; ``seed`` is >= 0;
* a number (``lambda_q``, ``excitation``, ``fs``, ...) is a finite TOML integer or float, never
  a boolean or a string;
* a flag (``identify_during_control``, ...) is ``true`` or ``false``, never ``1``;
* a region's ``excitation`` is at most its actuator's ``models.max_command`` (default
  :data:`~freqsep.application.spec.MAX_COMMAND`, 1e6 actuator units);
* ``samples`` is at least one schedule check interval (``schedule.check_every``) and one
  Welch segment (``evaluation.welch_nperseg``), see :func:`min_samples`.

Every mistake raises :class:`ConfigError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..library.evaluation import EvaluationSettings
from .spec import AUTO, MAX_COMMAND, FreqSepSpec, RegionSpec, ScheduleSpec, SpecError

PES_SCALE_BENCHMARK = 1e9
"""The built-in drive's PES is in metres; runs use nm (P and R scaled by 1e9) for conditioning."""

INPUT_UNIT_BENCHMARK = {"vcm": 1e-7, "ma": 1e-8}
"""Feed-forward command units of the built-in drive: one unit is 1e-7 VCM input units and
1e-8 PZT input units (about the excitation levels that identification needs), so that the
identifier's regressor has entries of order one."""

_MAX_TEXT = f"{MAX_COMMAND:.0e}".replace("e+0", "e")

DEFAULT_PES_UNIT = "PES units"
"""Unit of the PES in figures when the models do not say (``models.pes_unit``)."""


class ConfigError(SpecError):
    """A configuration mistake; the message names the file, the key and what is allowed."""


ALGORITHMS = ("freqsep", "fxrls_oracle", "fxrls", "fxlms", "delayless")
"""What ``algorithm`` (and ``freqsep compare --algorithms``) can name: FREQ_SEPA as the paper
has it (the default), a full-band baseline of :mod:`freqsep.application.baselines`, or the
delayless subband controller of :mod:`freqsep.application.delayless`."""

TOP_KEYS = {
    "algorithm",
    "name",
    "samples",
    "seed",
    "record_every",
    "fs",
    "models",
    "bank",
    "regions",
    "schedule",
    "vibration",
    "evaluation",
    "excitation",
}
REGION_KEYS = {f.name for f in dataclasses.fields(RegionSpec)} - {"band_hz"}
REGION_TABLE = REGION_KEYS | {"count", "edges_hz", "blocks"}
SCHEDULE_KEYS = {f.name for f in dataclasses.fields(ScheduleSpec)}
MODEL_KEYS = {"kind", "case", "path", "actuators", "P", "S_D", "fs", "pes_unit", "max_command"}

MODEL_KINDS = {
    "benchmark": "the built-in dual-stage HDD drive (IEEJ benchmark, T. Atsumi), models.case "
    "1..9; PES in nm",
    "mat": "the authors' Model.mat at models.path (relative to the config file)",
    "tf": "transfer functions given in the file: models.fs, models.actuators, [models.P], "
    '[models.S_D], [models."R:<actuator>"], each {num, den} (z^-1 powers) or {sos}',
}
"""``models.kind`` values and what they read (:func:`_drive`)."""

VIBRATION_KINDS = {
    "peaks": "VibrationScenario",
    "benchmark": "BenchmarkScenario",
    "spectrum": "SpectrumScenario",
    "file": "FileScenario",
}
"""``vibration.kind`` values and their scenario classes in :mod:`freqsep.library.scenario`
(``freqsep config --list`` lists each class's fields as ``vibration.*`` keys)."""

KEY_DOCS = {
    "algorithm": "the controller: " + ", ".join(f"'{a}'" for a in ALGORITHMS) + " ('freqsep', "
    "the default: FREQ_SEPA; 'delayless' the delayless subband controller; the others the "
    "full-band baselines; all but 'freqsep' run as freqsep compare runs them, on whole-run "
    "arrays)",
    "name": "run name (the output folder is runs/<name>); default: the config file's name",
    "samples": "samples to simulate (whole number, at least min_samples: one schedule check "
    "interval and one Welch segment)",
    "seed": "seed of the vibration, noise and excitation (whole number >= 0)",
    "record_every": "decimation of the coefficient probes (figures), whole number >= 1",
    "fs": "sample rate [Hz]; optional, checked against the models' sample rate",
    "models.kind": "where P, S_D and R come from: "
    + "; ".join(f"'{k}' ({v})" for k, v in MODEL_KINDS.items()),
    "models.case": "kind = 'benchmark': benchmark case 1..9 (temperature and PZT gain "
    "variations; 2 is nominal)",
    "models.path": "kind = 'mat': path of Model.mat, relative to the config file",
    "models.fs": "kind = 'tf': sample rate of the transfer functions [Hz]",
    "models.actuators": "kind = 'tf': actuator names, e.g. ['vcm', 'ma']",
    "models.P": "kind = 'tf': vibration -> PES, {num = [...], den = [...]} or {sos = [[...]]}",
    "models.S_D": "kind = 'tf': vibration -> accelerometer, like models.P",
    'models."R:<actuator>"': "kind = 'tf': command of <actuator> -> PES, like models.P",
    "models.pes_unit": "unit of the PES, shown in figures (benchmark: 'nm'; otherwise "
    f"'{DEFAULT_PES_UNIT}')",
    "models.max_command": "largest command level (actuator units) per actuator: one number "
    f"for all or a table {{vcm = ..., ma = ...}}; default {_MAX_TEXT}; a region's "
    "excitation above it is an error",
    "bank.taps": "length of the cosine-modulated analysis filters (65 = 64th order)",
    "bank.bands": "uniform bands of the bank (default: the number of regions; needed with "
    "regions.edges_hz, whose edges lie on its grid fs / (2 bands))",
    "regions.count": "number of uniform regions (or give regions.edges_hz)",
    "regions.edges_hz": "explicit region edges [[lo, hi], ...] in Hz, on the bank's grid",
    "vibration.kind": "the vibration scenario: "
    + ", ".join(f"'{k}' ({v})" for k, v in VIBRATION_KINDS.items())
    + "; default 'benchmark' with models.kind = 'benchmark', else 'peaks'",
}
"""Meanings of the keys that are not a dataclass field (those come from the class docstrings,
see :func:`describe_keys`)."""

SPEC_FIELD_OF = {
    "samples": "samples",
    "seed": "seed",
    "record_every": "record_every",
    "bank.taps": "bank_taps",
    "bank.bands": "bank_bands",
}
"""Config keys whose default is a :class:`FreqSepSpec` field's."""


@dataclasses.dataclass
class RunConfig:
    """A parsed configuration: the experiment spec plus evaluation settings.

    ``pes_unit``: the PES's unit in figures (``models.pes_unit``).
    """

    spec: FreqSepSpec
    evaluation: EvaluationSettings = dataclasses.field(default_factory=EvaluationSettings)
    source: str = "<built-in>"
    drive: Any = None
    pes_unit: str = DEFAULT_PES_UNIT
    algorithm: str = "freqsep"


def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> RunConfig:
    """Read a TOML file into a :class:`RunConfig`; errors name the file and the key."""
    path = Path(path)
    table = read_toml(path, "configuration file")[1]
    return from_table(table, base=path.parent, source=str(path), overrides=overrides)


def read_toml(path: Path, what: str) -> tuple[str, dict]:
    """The text and the table of the TOML file ``path`` (a ``what``: "configuration file", "sweep
    file"); every failure is a :class:`ConfigError` naming the file."""
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder, not a TOML {what}")
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (a TOML {what} is UTF-8 text)") from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


BUILTIN = {
    "name": "builtin",
    "samples": 2_000_000,
    "models": {"kind": "benchmark", "case": 2},
    "regions": {"count": 4, "actuator": ["vcm", "vcm", "ma", "ma"]},
    "schedule": {
        "mode": "tracking",
        "warmup": 100_000,
        "min_dwell": 100_000,
        "max_dwell": 300_000,
    },
}
"""The built-in run (``freqsep run`` with no config): the benchmark drive, case 2, in the
robust default: ``tracking`` schedule (jointly: ``tracking = "joint"``, the default),
automatic excitation (``excitation = "auto"``, the default), the regions' supervisors and the
PlantWatch on (the default)."""


def default_config(overrides: Mapping[str, Any] | None = None) -> RunConfig:
    """The built-in run: FREQ_SEPA on the built-in dual-stage benchmark drive."""
    import copy

    return from_table(
        copy.deepcopy(BUILTIN), base=Path.cwd(), source="<built-in>", overrides=overrides
    )


def apply_overrides(table: dict, overrides: Mapping[str, Any] | None) -> dict:
    """Set dotted keys (``"models.path"``, ``"samples"``) in a nested table."""
    for dotted, value in (overrides or {}).items():
        node = table
        parts = [p.strip() for p in str(dotted).split(".")]
        if not all(parts):
            raise ConfigError(
                f"override {dotted!r}: not a key; give a dotted key such as schedule.warmup"
            )
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {dotted!r}: '{p}' is not a table")
        node[parts[-1]] = value
    return table


# -- value checks: every conversion of a config value happens here and names the key ----------


def _whole(value: Any, key: str, where: str, minimum: int = 0) -> int:
    """A whole number: an int, or a float with an integral value (2e6); never a bool."""
    ok = isinstance(value, int) and not isinstance(value, bool)
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        ok, value = True, int(value)
    if not ok or value < minimum:
        raise ConfigError(f"{where}: {key} must be a whole number >= {minimum}, got {value!r}")
    return int(value)


def _number(value: Any, key: str, where: str, what: str = "a finite number") -> float:
    """A finite real number (TOML integer or float); never a bool or a string."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(float(value))
    ):
        raise ConfigError(f"{where}: {key} must be {what}, got {value!r}")
    return value


def _flag(value: Any, key: str, where: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{where}: {key} must be true or false, got {value!r}")
    return value


def _text(value: Any, key: str, where: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{where}: {key} must be a string, got {value!r}")
    return value


def _type_name(annotation: Any) -> str:
    return annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")


def _typed(value: Any, annotation: Any, key: str, where: str) -> Any:
    """``value`` checked (and whole floats made ints) against a dataclass field's annotation.

    Understands ``int``, ``float``, ``bool``, ``str``, ``tuple[float, ...]`` and their ``| None``
    forms; any other annotation is left to the dataclass.
    """
    options = [o.strip() for o in _type_name(annotation).split("|")]
    options = [o for o in options if o != "None"] or ["None"]
    kind = options[0] if len(options) == 1 else ""
    if value is None and "None" in _type_name(annotation):
        return value
    if kind == "bool":
        return _flag(value, key, where)
    if kind == "int":
        return _whole(value, key, where, 0)
    if kind == "float":
        return _number(value, key, where)
    if kind == "str":
        return _text(value, key, where)
    if kind.startswith("tuple[") and kind.endswith("]"):
        inner = [t.strip() for t in kind[6:-1].split(",")]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: {key} must be a list, got {value!r}")
        if inner[-1] != "..." and len(inner) != len(value):
            raise ConfigError(f"{where}: {key} must be a list of {len(inner)}, got {value!r}")
        item = inner[0]
        if item in ("float", "int", "bool", "str"):
            return tuple(_typed(v, item, f"{key}[{j}]", where) for j, v in enumerate(value))
        return tuple(value)
    return value


def _typed_fields(cls: type, table: Mapping[str, Any], prefix: str, where: str) -> dict:
    """The entries of ``table`` that are fields of dataclass ``cls``, each checked by its type."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    return {
        k: _typed(v, fields[k].type, f"{prefix}{k}", where) if k in fields else v
        for k, v in table.items()
    }


def min_samples(spec: FreqSepSpec, evaluation: EvaluationSettings) -> int:
    """The shortest run :func:`from_table` accepts: one schedule check interval
    (``schedule.check_every``) and one Welch segment (``evaluation.welch_nperseg``)."""
    return max(int(spec.schedule.check_every), int(evaluation.welch_nperseg))


def from_table(
    table: dict, *, base: Path, source: str, overrides: Mapping[str, Any] | None = None
) -> RunConfig:
    """Build a :class:`RunConfig` from a parsed TOML table."""
    table = apply_overrides(dict(table), overrides)
    where = source
    _unknown(table, TOP_KEYS, where, "")
    top = {}
    for key, minimum in (("samples", 1), ("seed", 0), ("record_every", 1)):
        if key in table:
            top[key] = _whole(table[key], key, where, minimum)
    if "name" in table and not (_text(table["name"], "name", where).strip()):
        raise ConfigError(f"{where}: name must be a non-empty string")
    models = table.get("models", {"kind": "benchmark"})
    drive = _drive(models, base, where)
    fs = float(drive.fs)
    if "fs" in table:
        given = float(_number(table["fs"], "fs", where, "a sample rate in Hz (a number)"))
        if abs(given - fs) > 1e-9 * fs:
            raise ConfigError(
                f"{where}: fs = {table['fs']} Hz but the models' sample time is 1/{fs:g} s; "
                "remove fs or make it match the models"
            )
    bank = table.get("bank", {})
    _unknown(bank, {"taps", "bands"}, where, "bank.")
    for key in ("taps", "bands"):
        if key in bank:
            top[f"bank_{key}"] = _whole(bank[key], f"bank.{key}", where, 1)
    regions = _regions(table.get("regions", {}), drive, where)
    sched_t = table.get("schedule", {})
    _unknown(sched_t, SCHEDULE_KEYS, where, "schedule.")
    schedule = ScheduleSpec(**_typed_fields(ScheduleSpec, sched_t, "schedule.", where))
    default_kind = "benchmark" if models.get("kind", "benchmark") == "benchmark" else "peaks"
    vib_table = table.get("vibration", {})
    if not isinstance(vib_table, dict):
        raise ConfigError(f"{where}: 'vibration' must be a table, got {vib_table!r}")
    vib_table = dict(vib_table)
    if default_kind == "benchmark" and vib_table.get("kind", "benchmark") == "benchmark":
        vib_table.setdefault("case", models.get("case", 2))
    vib_kind = vib_table.get("kind", default_kind)
    vib_cls = vibration_classes().get(vib_kind) if isinstance(vib_kind, str) else None
    if vib_cls is not None:  # the values, checked by the type of the scenario's fields
        vib_table = _typed_fields(vib_cls, vib_table, "vibration.", where)
    vibration = _vibration(vib_table, where, default_kind, base=base, fs=fs)
    top = vibration_samples(vibration, top, where)
    evaluation = _evaluation(table.get("evaluation", {}), where)
    try:
        spec = FreqSepSpec(
            fs=fs,
            actuators={a: drive.R(a) for a in drive.actuators},
            P=drive.P,
            S_D=drive.S_D,
            regions=regions,
            schedule=schedule,
            vibration=vibration,
            name=str(table.get("name", Path(source).stem)),
            max_command=_max_command(models, drive, where),
            blocks=_blocks(table, drive, base, where),
            **top,
        )
    except SpecError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    least = min_samples(spec, evaluation)
    if spec.samples < least:
        raise ConfigError(
            f"{where}: samples = {spec.samples:,} is too short: a run needs at least {least:,} "
            f"samples (one schedule check interval, schedule.check_every = "
            f"{spec.schedule.check_every:,}, and one Welch segment, evaluation.welch_nperseg = "
            f"{evaluation.welch_nperseg:,})"
        )
    default_unit = str(
        (drive.info or {}).get("pes_unit")
        or ("nm" if models.get("kind", "benchmark") == "benchmark" else DEFAULT_PES_UNIT)
    )
    pes_unit = _text(models.get("pes_unit", default_unit), "models.pes_unit", where)
    algorithm = table.get("algorithm", "freqsep")
    if algorithm not in ALGORITHMS:
        raise ConfigError(
            f"{where}: algorithm must be one of {', '.join(repr(a) for a in ALGORITHMS)}, "
            f"got {algorithm!r}"
        )
    return RunConfig(
        spec,
        evaluation,
        source,
        drive,
        pes_unit=pes_unit.strip() or default_unit,
        algorithm=algorithm,
    )


def _max_command(models: dict, drive, where: str) -> dict[str, float]:
    given = models.get("max_command")
    if given is None:
        return {}
    what = "a positive number (actuator units)"
    if isinstance(given, dict):
        unknown = sorted(set(given) - set(drive.actuators))
        if unknown:
            raise ConfigError(
                f"{where}: models.max_command.{unknown[0]}: unknown actuator; the drive has: "
                f"{', '.join(drive.actuators)}"
            )
        out = {
            a: float(_number(v, f"models.max_command.{a}", where, what)) for a, v in given.items()
        }
    else:
        v = float(_number(given, "models.max_command", where, what))
        out = dict.fromkeys(drive.actuators, v)
    for a, v in out.items():
        if v <= 0:
            raise ConfigError(f"{where}: models.max_command.{a} must be {what}, got {v!r}")
    return out


EVALUATION_KEYS = {f.name: f for f in dataclasses.fields(EvaluationSettings)}


def _evaluation(t: dict, where: str) -> EvaluationSettings:
    _unknown(t, set(EVALUATION_KEYS), where, "evaluation.")
    out = {}
    for key, value in t.items():
        kind = _type_name(EVALUATION_KEYS[key].type)
        if kind == "int":
            ok = (
                isinstance(value, (int, float))
                and not isinstance(value, bool)
                and math.isfinite(value)
                and float(value).is_integer()
                and value >= 1
            )
            value = int(value) if ok else value
        else:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < 1
        if not ok:
            want = "a whole number >= 1" if kind == "int" else "a number in (0, 1)"
            raise ConfigError(f"{where}: evaluation.{key} must be {want}, got {value!r}")
        out[key] = value
    return EvaluationSettings(**out)


def _unknown(table: Any, allowed: set[str], where: str, prefix: str) -> None:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: '{prefix.rstrip('.')}' must be a table, got {table!r}")
    extra = sorted(set(table) - allowed)
    if extra:
        raise ConfigError(
            f"{where}: unknown key '{prefix}{extra[0]}'; allowed: {', '.join(sorted(allowed))}"
        )


def _drive(models: dict, base: Path, where: str):
    from ..library import drives, lti

    if not isinstance(models, dict):
        raise ConfigError(f"{where}: 'models' must be a table, got {models!r}")
    _unknown(models, MODEL_KEYS | {k for k in models if k.startswith("R:")}, where, "models.")
    kind = models.get("kind", "benchmark")
    if kind == "benchmark":
        case = models.get("case", 2)
        if isinstance(case, bool) or not isinstance(case, int) or not 1 <= case <= 9:
            raise ConfigError(f"{where}: models.case must be 1..9 (benchmark cases), got {case!r}")
        drive = drives.benchmark(case)
        scale = {"P": PES_SCALE_BENCHMARK, "S_D": 1.0}
        for act, unit in INPUT_UNIT_BENCHMARK.items():
            scale[f"R:{act}"] = PES_SCALE_BENCHMARK * unit
        paths = {k: m.scaled(scale[k]) if scale[k] != 1.0 else m for k, m in drive.paths.items()}
        return drives.Drive(
            fs=drive.fs,
            actuators=drive.actuators,
            paths=paths,
            name=f"benchmark case {case} (PES in nm, commands in 1e-7 / 1e-8 input units)",
            loop=drive.loop,
            info=dict(drive.info),
        )
    if kind == "mat":
        if "path" not in models:
            raise ConfigError(f"{where}: models.path is required with kind = 'mat'")
        p = Path(_text(models["path"], "models.path", where)).expanduser()
        p = p if p.is_absolute() else (base / p)
        if not p.exists():
            raise ConfigError(f"{where}: models.path: file not found: {p}")
        if p.is_dir():
            raise ConfigError(f"{where}: models.path: {p} is a folder, not a Model.mat file")
        try:
            return drives.from_mat(p)
        except (OSError, ValueError, TypeError, KeyError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise ConfigError(f"{where}: models.path: cannot read {p}: {reason}") from None
    if kind == "tf":
        fs = models.get("fs")
        if fs is None:
            raise ConfigError(f"{where}: models.fs (Hz) is required with kind = 'tf'")
        fs = float(_number(fs, "models.fs", where, "a sample rate in Hz (a number)"))
        if fs <= 0:
            raise ConfigError(f"{where}: models.fs must be a positive sample rate in Hz, got {fs}")
        acts = models.get("actuators")
        if not acts:
            raise ConfigError(f"{where}: models.actuators is required with kind = 'tf'")
        if not isinstance(acts, list) or not all(isinstance(a, str) and a for a in acts):
            raise ConfigError(
                f"{where}: models.actuators must be a list of names, e.g. ['vcm'], got {acts!r}"
            )
        paths = {}
        for key in ["P", "S_D"] + [f"R:{a}" for a in acts]:
            if key not in models:
                raise ConfigError(f"{where}: models.{key!r} is missing (num/den or sos)")
            m = models[key]
            if not isinstance(m, dict):
                raise ConfigError(
                    f"{where}: models.{key} must be a table {{num = [...], den = [...]}} or "
                    f"{{sos = [[...]]}}, got {m!r}"
                )
            try:
                if "sos" in m:
                    paths[key] = lti.DiscreteSOS(m["sos"], fs)
                else:
                    paths[key] = lti.DiscreteTF(m["num"], m["den"], fs)
            except KeyError as exc:
                raise ConfigError(f"{where}: models.{key}: missing {exc.args[0]!r}") from None
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"{where}: models.{key}: {exc}") from None
            poles = paths[key].poles()
            radius = float(np.max(np.abs(poles))) if poles.size else 0.0
            if not radius <= 1.0 + 1e-6:  # on the unit circle (integrators) is allowed
                raise ConfigError(
                    f"{where}: models.{key}: unstable (largest pole radius {radius:.6g} > 1); "
                    "the paths must be stable (closed-loop) models, den in ascending powers "
                    "of z^-1"
                )
        try:
            return drives.Drive(fs=fs, actuators=tuple(acts), paths=paths, name="tf")
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: models: {exc}") from None
    raise ConfigError(f"{where}: models.kind must be {_choices(MODEL_KINDS)}, got {kind!r}")


def _choices(names) -> str:
    """``'a', 'b' or 'c'``."""
    quoted = [f"'{n}'" for n in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]


def _region_type(key: str, value: Any, fields: dict) -> Any:
    """The type a region key's value is checked against (``excitation``: a number, or
    ``"auto"``)."""
    if key == "excitation":
        return "str" if value == AUTO else "float"
    return fields[key].type


def _regions(t: dict, drive, where: str) -> list[RegionSpec]:
    _unknown(t, REGION_TABLE, where, "regions.")
    if "edges_hz" in t:
        edges = t["edges_hz"]
        if not isinstance(edges, list) or not all(
            isinstance(e, list)
            and len(e) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in e)
            for e in edges
        ):
            raise ConfigError(f"{where}: regions.edges_hz must be a list of [lo, hi] pairs in Hz")
        n = len(edges)
        if n == 0:
            raise ConfigError(f"{where}: regions.edges_hz must hold at least one [lo, hi] pair")
        if "count" in t and t["count"] != n:
            raise ConfigError(f"{where}: regions.count = {t['count']} but edges_hz has {n} bands")
    else:
        bands = t.get("bands")  # one entry per region (regions as sets of bank bands)
        count = t.get("count", len(bands) if isinstance(bands, list) else 4)
        n = _whole(count, "regions.count", where, 1)
        edges = None
    default_act = drive.actuators[0]
    values: dict[str, list] = {}
    fields = {f.name: f for f in dataclasses.fields(RegionSpec)}
    defaults = {name: f.default for name, f in fields.items()}
    defaults["actuator"] = default_act
    for key in REGION_KEYS:
        if key not in t:
            values[key] = [defaults[key]] * n
            continue
        v = t[key]
        if isinstance(v, list):
            if len(v) != n:
                raise ConfigError(
                    f"{where}: regions.{key} has {len(v)} values for {n} regions "
                    "(give one value, or one per region)"
                )
            values[key] = [
                _typed(x, _region_type(key, x, fields), f"regions.{key}[{i}]", where)
                for i, x in enumerate(v)
            ]
        else:
            values[key] = [_typed(v, _region_type(key, v, fields), f"regions.{key}", where)] * n
    return [
        RegionSpec(
            band_hz=None if edges is None else (float(edges[i][0]), float(edges[i][1])),
            **{k: values[k][i] for k in REGION_KEYS},
        )
        for i in range(n)
    ]


# -- the key list of ``freqsep config --list`` -------------------------------------------------


def _field_docs(cls: type) -> dict[str, str]:
    """Meanings of ``cls``'s fields from its docstring: bullets ``* ``a``, ``b``: text``,
    NumPy-style ``name:`` entries (under "Attributes"), or a sentence ``name``: text."""
    import inspect
    import re

    doc = re.sub(
        r":\w+:`~?([^`]*?)`", lambda m: m.group(1).rsplit(".", 1)[-1], inspect.getdoc(cls) or ""
    )
    names = [f.name for f in dataclasses.fields(cls)]
    out: dict[str, str] = {}
    # bullets, with their continuation lines
    for m in re.finditer(r"(?ms)^\* (.+?)(?=^\* |^\S|\Z)", doc):
        head, sep, text = m.group(1).partition(": ")
        if not sep:
            continue
        text = " ".join(text.split()).rstrip(";.") + ""
        for name in re.findall(r"``(\w+)``", head):
            out.setdefault(name, text)
    # NumPy style: "name:" on its own line, the text indented below
    for m in re.finditer(r"(?m)^(\w+):\n((?:    .*\n?)+)", doc):
        out.setdefault(m.group(1), " ".join(m.group(2).split()))
    # prose: ``name``: text up to the end of the clause
    for m in re.finditer(r"``(\w+)``: ([^;]+?)(?:;|\.(?:\s|$))", doc, flags=re.S):
        out.setdefault(m.group(1), " ".join(m.group(2).split()))
    for name in names:
        if name not in out:
            sentence = re.search(rf"([^.]*``{name}``[^.]*\.)", doc, flags=re.S)
            out[name] = (
                " ".join(sentence.group(1).split())
                if sentence
                else f"(see the docstring of {cls.__name__})"
            )
    return {n: _plain(out[n]) for n in names}


def _plain(text: str) -> str:
    """reStructuredText roles and literals as plain text (``x`` -> x, :func:`~a.b` -> b)."""
    import re

    return re.sub(r":\w+:`~?([^`]*?)`", lambda m: m.group(1).rsplit(".", 1)[-1], text).replace(
        "``", ""
    )


def _default_text(value: Any) -> str:
    if value is dataclasses.MISSING:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, tuple):
        return "[" + ", ".join(_default_text(v) for v in value) + "]"
    if value is None:
        return "-"
    if isinstance(value, int):
        return f"{value:_}"
    return f"{value:g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return dataclasses.MISSING


def vibration_classes() -> dict[str, type]:
    """``vibration.kind`` -> scenario dataclass (:data:`VIBRATION_KINDS`)."""
    from ..library import scenario

    return {kind: getattr(scenario, name) for kind, name in VIBRATION_KINDS.items()}


def describe_keys() -> list[tuple[str, str, str]]:
    """Every config key as ``(key, default, meaning)``.

    Keys and defaults come from the dataclasses (:class:`FreqSepSpec`, :class:`RegionSpec`,
    :class:`ScheduleSpec`, :class:`~freqsep.library.evaluation.EvaluationSettings`, the
    scenarios of :data:`VIBRATION_KINDS`), meanings from their docstrings, and the keys that
    are no field from :data:`KEY_DOCS`.
    """
    spec_fields = {f.name: f for f in dataclasses.fields(FreqSepSpec)}
    rows: list[tuple[str, str, str]] = []

    def table_rows(prefix: str, keys: list[str], defaults: dict[str, str] | None = None) -> None:
        for key in keys:
            full = f"{prefix}{key}"
            if full in SPEC_FIELD_OF:
                default = _default_text(_field_default(spec_fields[SPEC_FIELD_OF[full]]))
            else:
                default = (defaults or {}).get(key, "-")
            rows.append((full, default, KEY_DOCS[full]))

    table_rows("", ["algorithm"], {"algorithm": "'freqsep'"})
    table_rows("", ["name", "samples", "seed", "record_every", "fs"])
    table_rows(
        "models.",
        ["kind", "case", "path", "fs", "actuators", "P", "S_D", '"R:<actuator>"']
        + ["pes_unit", "max_command"],
        {
            "kind": "'benchmark'",
            "case": "2",
            "pes_unit": "'nm' / 'PES units'",
            "max_command": _MAX_TEXT,
        },
    )
    table_rows("bank.", ["taps", "bands"])
    table_rows("regions.", ["count", "edges_hz"], {"count": "4"})

    def class_rows(prefix: str, cls: type, skip: set[str], note: str = "") -> None:
        docs = _field_docs(cls)
        for f in dataclasses.fields(cls):
            if f.name in skip:
                continue
            default = _default_text(_field_default(f))
            if prefix == "regions." and f.name == "actuator":
                default = "the drive's first"
            rows.append((f"{prefix}{f.name}", default, note + docs[f.name]))

    class_rows("regions.", RegionSpec, {"band_hz"})
    class_rows("schedule.", ScheduleSpec, set())
    table_rows("vibration.", ["kind"])
    for kind, cls in vibration_classes().items():
        class_rows("vibration.", cls, set(), f"[kind = '{kind}'] ")
    class_rows("evaluation.", EvaluationSettings, set())
    return rows


def _vibration(
    t: dict, where: str, default_kind: str, base: Path | None = None, fs: float | None = None
):
    """``[vibration]`` as the scenario of its ``kind`` (:data:`VIBRATION_KINDS`).

    ``"spectrum"``: ``[[vibration.components]]`` tables, each ``type = "peak"``, ``"band"`` or
    ``"drift"`` with that component's fields. ``"file"``: paths relative to the config file's
    folder ``base``; the record is opened now (a missing file or array, unequal lengths or a
    sample rate other than the models' ``fs`` is a :class:`ConfigError`).
    """
    from ..library import scenario as scn

    t = dict(t)
    kind = t.pop("kind", default_kind)
    kinds = vibration_classes()
    if kind not in kinds:
        raise ConfigError(
            f"{where}: vibration.kind must be {_choices(VIBRATION_KINDS)}, got {kind!r}"
        )
    cls = kinds[kind]
    allowed = {f.name for f in dataclasses.fields(cls)} | {"kind"}
    _unknown(t, allowed, where, "vibration.")
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in t.items()}
    try:
        if cls is scn.SpectrumScenario:
            kw["components"] = _components(t.get("components"), where)
        if cls is scn.FileScenario:
            root = base if base is not None else Path.cwd()
            for key in ("path", *(f"{s}_path" for s in scn.RECORD_SIGNALS)):
                v = kw.get(key)
                if isinstance(v, str) and v:
                    q = Path(v).expanduser()
                    kw[key] = str(q if q.is_absolute() else root / q)
        made = cls(**kw)
        if cls is scn.FileScenario:
            rec = made.record  # opened now: a missing file or array is a config error
            if fs is not None and rec.fs is not None and abs(rec.fs - fs) > 1e-9 * fs:
                raise ConfigError(
                    f"{where}: vibration: {rec.source} holds signals at fs = {rec.fs:g} Hz but "
                    f"the models' sample rate is {fs:g} Hz"
                )
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: vibration: {exc}") from None
    return made


def _components(items: Any, where: str) -> tuple:
    """``[[vibration.components]]`` as component objects (:data:`scenario.COMPONENT_TYPES`)."""
    from ..library import scenario as scn

    if not isinstance(items, (list, tuple)) or not items:
        raise ConfigError(
            f"{where}: vibration.components: kind = 'spectrum' needs [[vibration.components]] "
            f"tables, each with type = {_choices(scn.COMPONENT_TYPES)}"
        )
    made = []
    for i, c in enumerate(items):
        key = f"vibration.components[{i}]"
        if not isinstance(c, dict):
            raise ConfigError(f"{where}: {key} must be a table, got {c!r}")
        c = dict(c)
        ctype = c.pop("type", None)
        if ctype not in scn.COMPONENT_TYPES:
            raise ConfigError(
                f"{where}: {key}.type must be {_choices(scn.COMPONENT_TYPES)}, got {ctype!r}"
            )
        comp = scn.COMPONENT_TYPES[ctype]
        fields = {f.name for f in dataclasses.fields(comp)}
        _unknown(c, fields, where, f"{key}.")
        required = {f.name for f in dataclasses.fields(comp) if f.default is dataclasses.MISSING}
        missing = sorted(required - set(c))
        if missing:
            raise ConfigError(f"{where}: {key} (type = '{ctype}') needs {missing[0]}")
        c = _typed_fields(comp, c, f"{key}.", where)
        try:
            made.append(comp(**c))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: {key}: {exc}") from None
    return tuple(made)


def vibration_samples(vibration: Any, top: dict, where: str) -> dict:
    """``top`` with ``samples`` defaulting to a record's length (``kind = "file"``); a run
    longer than the record is a :class:`ConfigError` unless ``vibration.loop = true``."""
    length = getattr(vibration, "samples", None)
    if length is None:
        return top
    if "samples" not in top:
        return {**top, "samples": int(length)}
    if top["samples"] > length and not vibration.loop:
        raise ConfigError(
            f"{where}: samples = {top['samples']:,} but the record {vibration.record.source} "
            f"holds {length:,} samples; set samples <= {length} (or leave it out), or "
            "vibration.loop = true to repeat the record"
        )
    return top


BLOCK_ROLES = ("identifier", "reference", "controller")
"""Roles ``[regions.blocks]`` can name a variant for (:data:`builder.VARIANTS`)."""


def _blocks(table: dict, drive, base: Path, where: str) -> dict:
    """``spec.blocks`` from ``[regions.blocks]`` and ``[excitation.<actuator>]``.

    ``[regions.blocks]``: ``role = "variant"`` or ``role = {kind = "variant", param = ...}``
    for ``identifier``, ``reference``, ``controller``; each parameter one value or one per
    region. ``[excitation.<actuator>]``: ``kind`` (``"white"``, ``"band"``, ``"file"``),
    ``bands``, ``path`` (relative to the config file), ``key``, ``seed``.
    """
    from .builder import ExcitationVariant, excitation_by_actuator, variant

    out: dict = {}
    regions = table.get("regions", {})
    spec_t = regions.get("blocks", {}) if isinstance(regions, dict) else {}
    _unknown(spec_t, set(BLOCK_ROLES), where, "regions.blocks.")
    for role, v in spec_t.items():
        key = f"regions.blocks.{role}"
        if isinstance(v, str):
            kind, params = v, {}
        elif isinstance(v, dict):
            params = dict(v)
            kind = params.pop("kind", None)
            if not isinstance(kind, str):
                raise ConfigError(f"{where}: {key}.kind must name the variant, got {kind!r}")
        else:
            raise ConfigError(
                f"{where}: {key} must be a variant name or a table {{kind = ..., ...}}, got {v!r}"
            )
        try:
            out[role] = variant(role, kind, **params)
        except SpecError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    exc_t = table.get("excitation", {})
    _unknown(exc_t, set(drive.actuators), where, "excitation.")
    made = {}
    for act, v in exc_t.items():
        key = f"excitation.{act}"
        if not isinstance(v, dict):
            raise ConfigError(f"{where}: {key} must be a table, got {v!r}")
        _unknown(v, {f.name for f in dataclasses.fields(ExcitationVariant)}, where, f"{key}.")
        v = dict(v)
        if isinstance(v.get("path"), str) and v["path"]:
            q = Path(v["path"]).expanduser()
            v["path"] = str(q if q.is_absolute() else base / q)
        try:
            made[act] = ExcitationVariant(**v)
        except SpecError as exc:
            raise ConfigError(f"{where}: {key}.{exc}") from None
    if made:
        out["excitation"] = excitation_by_actuator(made)
    return out
