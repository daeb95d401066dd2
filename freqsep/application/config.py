"""TOML configuration of a FREQ_SEPA run: parsing into a :class:`FreqSepSpec`.

Schema (every key optional unless marked; see ``examples/*.toml``)::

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
    excitation = [22.1, 65.3, 30.9, 2.6]

    [schedule]                # see freqsep.application.ScheduleSpec
    mode = "sequential"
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
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..library.evaluation import EvaluationSettings
from .spec import FreqSepSpec, RegionSpec, ScheduleSpec, SpecError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


PES_SCALE_BENCHMARK = 1e9
"""The built-in drive's PES is in metres; runs use nm (P and R scaled by 1e9) for conditioning."""

INPUT_UNIT_BENCHMARK = {"vcm": 1e-7, "ma": 1e-8}
"""Feed-forward command units of the built-in drive: one unit is 1e-7 VCM input units and
1e-8 PZT input units (about the excitation levels that identification needs), so that the
identifier's regressor has entries of order one."""


class ConfigError(SpecError):
    """A configuration mistake; the message names the file, the key and what is allowed."""


TOP_KEYS = {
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
}
REGION_KEYS = {f.name for f in dataclasses.fields(RegionSpec)} - {"band_hz"}
REGION_TABLE = REGION_KEYS | {"count", "edges_hz"}
SCHEDULE_KEYS = {f.name for f in dataclasses.fields(ScheduleSpec)}


@dataclasses.dataclass
class RunConfig:
    """A parsed configuration: the experiment spec plus evaluation settings."""

    spec: FreqSepSpec
    evaluation: EvaluationSettings = dataclasses.field(default_factory=EvaluationSettings)
    source: str = "<built-in>"
    drive: Any = None


def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> RunConfig:
    """Read a TOML file into a :class:`RunConfig`; errors name the file and the key."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the configuration ({exc.strerror})") from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return from_table(table, base=path.parent, source=str(path), overrides=overrides)


BUILTIN = {
    "name": "builtin",
    "samples": 2_000_000,
    "models": {"kind": "benchmark", "case": 2},
    "regions": {
        "count": 4,
        "actuator": ["vcm", "vcm", "ma", "ma"],
        "excitation": [2.0, 2.9, 0.41, 0.63],
    },
    "schedule": {"warmup": 100_000, "min_dwell": 100_000, "max_dwell": 300_000},
}
"""The built-in run (``freqsep run`` with no config): the benchmark drive, case 2."""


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
        parts = dotted.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {dotted!r}: '{p}' is not a table")
        node[parts[-1]] = value
    return table


def from_table(
    table: dict, *, base: Path, source: str, overrides: Mapping[str, Any] | None = None
) -> RunConfig:
    """Build a :class:`RunConfig` from a parsed TOML table."""
    table = apply_overrides(dict(table), overrides)
    where = source
    _unknown(table, TOP_KEYS, where, "")
    drive = _drive(table.get("models", {"kind": "benchmark"}), base, where)
    fs = float(drive.fs)
    if "fs" in table and abs(float(table["fs"]) - fs) > 1e-9 * fs:
        raise ConfigError(
            f"{where}: fs = {table['fs']} Hz but the models' sample time is 1/{fs:g} s; "
            "remove fs or make it match the models"
        )
    bank = table.get("bank", {})
    _unknown(bank, {"taps", "bands"}, where, "bank.")
    regions = _regions(table.get("regions", {}), drive, where)
    sched_t = table.get("schedule", {})
    _unknown(sched_t, SCHEDULE_KEYS, where, "schedule.")
    schedule = ScheduleSpec(**sched_t)
    models = table.get("models", {"kind": "benchmark"})
    default_kind = "benchmark" if models.get("kind", "benchmark") == "benchmark" else "peaks"
    vib_table = dict(table.get("vibration", {}))
    if default_kind == "benchmark" and vib_table.get("kind", "benchmark") == "benchmark":
        vib_table.setdefault("case", models.get("case", 2))
    vibration = _vibration(vib_table, where, default_kind)
    evaluation = _evaluation(table.get("evaluation", {}), where)
    optional = {
        "bank_taps": bank.get("taps"),
        "bank_bands": bank.get("bands"),
        "samples": table.get("samples"),
        "seed": table.get("seed"),
        "record_every": table.get("record_every"),
    }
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
            **{k: v for k, v in optional.items() if v is not None},
        )
    except SpecError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return RunConfig(spec, evaluation, source, drive)


EVALUATION_KEYS = {f.name: f for f in dataclasses.fields(EvaluationSettings)}


def _evaluation(t: dict, where: str) -> EvaluationSettings:
    _unknown(t, set(EVALUATION_KEYS), where, "evaluation.")
    for key, value in t.items():
        kind = EVALUATION_KEYS[key].type
        ok = (
            isinstance(value, int) and not isinstance(value, bool) and value >= 1
            if kind == "int"
            else isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < 1
        )
        if not ok:
            want = "a whole number >= 1" if kind == "int" else "a number in (0, 1)"
            raise ConfigError(f"{where}: evaluation.{key} must be {want}, got {value!r}")
    return EvaluationSettings(**t)


def _unknown(table: Any, allowed: set[str], where: str, prefix: str) -> None:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: '{prefix.rstrip('.')}' must be a table")
    extra = sorted(set(table) - allowed)
    if extra:
        raise ConfigError(
            f"{where}: unknown key '{prefix}{extra[0]}'; allowed: {', '.join(sorted(allowed))}"
        )


def _drive(models: dict, base: Path, where: str):
    from ..library import drives, lti

    _unknown(
        models,
        {"kind", "case", "path", "actuators", "P", "S_D", "fs"}
        | {k for k in models if k.startswith("R:")},
        where,
        "models.",
    )
    kind = models.get("kind", "benchmark")
    if kind == "benchmark":
        case = models.get("case", 2)
        if not isinstance(case, int) or not 1 <= case <= 9:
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
        p = Path(models["path"]).expanduser()
        p = p if p.is_absolute() else (base / p)
        if not p.exists():
            raise ConfigError(f"{where}: models.path: file not found: {p}")
        try:
            return drives.from_mat(p)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{where}: models.path: cannot read {p}: {exc}") from None
    if kind == "tf":
        fs = models.get("fs")
        if fs is None:
            raise ConfigError(f"{where}: models.fs (Hz) is required with kind = 'tf'")
        acts = models.get("actuators")
        if not acts:
            raise ConfigError(f"{where}: models.actuators is required with kind = 'tf'")
        paths = {}
        for key in ["P", "S_D"] + [f"R:{a}" for a in acts]:
            if key not in models:
                raise ConfigError(f"{where}: models.{key!r} is missing (num/den or sos)")
            m = models[key]
            try:
                if "sos" in m:
                    paths[key] = lti.DiscreteSOS(m["sos"], fs)
                else:
                    paths[key] = lti.DiscreteTF(m["num"], m["den"], fs)
            except (KeyError, TypeError, ValueError) as exc:
                raise ConfigError(f"{where}: models.{key}: {exc}") from None
        return drives.Drive(fs=float(fs), actuators=tuple(acts), paths=paths, name="tf")
    raise ConfigError(f"{where}: models.kind must be 'benchmark', 'mat' or 'tf', got {kind!r}")


def _regions(t: dict, drive, where: str) -> list[RegionSpec]:
    _unknown(t, REGION_TABLE, where, "regions.")
    if "edges_hz" in t:
        edges = t["edges_hz"]
        if not isinstance(edges, list) or not all(
            isinstance(e, list) and len(e) == 2 for e in edges
        ):
            raise ConfigError(f"{where}: regions.edges_hz must be a list of [lo, hi] pairs in Hz")
        n = len(edges)
        if "count" in t and t["count"] != n:
            raise ConfigError(f"{where}: regions.count = {t['count']} but edges_hz has {n} bands")
    else:
        n = t.get("count", 4)
        edges = None
        if not isinstance(n, int) or n < 1:
            raise ConfigError(f"{where}: regions.count must be a whole number >= 1, got {n!r}")
    default_act = drive.actuators[0]
    values: dict[str, list] = {}
    defaults = {f.name: f.default for f in dataclasses.fields(RegionSpec)}
    defaults["actuator"] = default_act
    for key in REGION_KEYS:
        v = t.get(key, defaults[key])
        if isinstance(v, list):
            if len(v) != n:
                raise ConfigError(
                    f"{where}: regions.{key} has {len(v)} values for {n} regions "
                    "(give one value, or one per region)"
                )
            values[key] = v
        else:
            values[key] = [v] * n
    return [
        RegionSpec(
            band_hz=None if edges is None else (float(edges[i][0]), float(edges[i][1])),
            **{k: values[k][i] for k in REGION_KEYS},
        )
        for i in range(n)
    ]


def _vibration(t: dict, where: str, default_kind: str):
    from ..library.scenario import BenchmarkScenario, VibrationScenario

    t = dict(t)
    kind = t.pop("kind", default_kind)
    kinds = {"peaks": VibrationScenario, "benchmark": BenchmarkScenario}
    if kind not in kinds:
        raise ConfigError(f"{where}: vibration.kind must be 'peaks' or 'benchmark', got {kind!r}")
    cls = kinds[kind]
    allowed = {f.name for f in dataclasses.fields(cls)} | {"kind"}
    _unknown(t, allowed, where, "vibration.")
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in t.items()}
    try:
        return cls(**kw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: vibration: {exc}") from None
