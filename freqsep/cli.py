"""The ``freqsep`` command line: ``run``, ``config``, ``drive``, ``sweep``, ``compare`` and
``bench``.

A user's mistake (a bad flag, config key or value, an unreadable file, a run stopped by a
non-finite value) prints one line ``freqsep: error: ...`` naming the key, file or block and
exits with status 2; an internal bug prints its traceback and a line asking to report it (exit
1); Ctrl-C prints ``freqsep: interrupted`` and exits with 130 (:mod:`freqsep._interrupt`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

from ._interrupt import Interrupts

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 1


class UsageError(ValueError):
    """A wrong command line (flag, argument, ``--set`` item); the message names it."""


def user_error(exc: BaseException) -> bool:
    """Whether ``exc`` is a user's mistake (one line, exit 2) rather than a bug (traceback).

    User mistakes: freqsep's own exceptions for invalid input (the ``ValueError`` subclasses
    ``ConfigError``, ``SpecError``, ``BlockError``, ``GraphError``, ``LTIError``,
    ``ScenarioError``, ``MatFileError``, ``DriveError``, ..., any class defined in a freqsep
    module), a run stopped by ``NonFiniteError``, and ``OSError`` (a file or folder that cannot
    be read or written). A builtin ``ValueError``/``TypeError``/``KeyError`` is a bug: input
    conversions are checked where they happen and raise ``ConfigError`` naming the key.
    """
    if isinstance(exc, OSError):
        return True
    from .graphs.errors import NonFiniteError

    if isinstance(exc, NonFiniteError):
        return True
    return isinstance(exc, ValueError) and type(exc).__module__.split(".")[0] == "freqsep"


def _message(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
    return " ".join(text.split()) or type(exc).__name__  # one line


# -- arguments ---------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (raised as :class:`UsageError`, printed by :func:`main`)
    and an epilog computed only when the help is shown."""

    def __init__(self, *args, lazy_epilog=None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._lazy_epilog = lazy_epilog

    def error(self, message: str):
        raise UsageError(f"{self.prog}: {message} (see '{self.prog} --help')")

    def format_help(self) -> str:
        if self._lazy_epilog is not None:
            self.epilog, self._lazy_epilog = self._lazy_epilog(), None
        return super().format_help()


def _whole_arg(minimum: int):
    def parse(text: str) -> int:
        try:
            value = float(text) if any(c in text for c in ".eE") else int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        if isinstance(value, float) and not (value == value and value.is_integer()):
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}")
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be a whole number >= {minimum}, got {text!r}")
        return int(value)

    parse.__name__ = "whole number"
    return parse


def _parse_value(text: str) -> Any:
    """A ``--set`` value as TOML (``2e6``, ``true``, ``[1, 2]``, ``'x'``), else the bare text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _overrides(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(
                f"--set {item!r}: expected KEY=VALUE, e.g. --set schedule.warmup=50000 "
                "(freqsep config --list shows the keys)"
            )
        if not value.strip():
            raise UsageError(f"--set {item!r}: no value after '='")
        out[key.strip()] = _parse_value(value.strip())
    return out


def _table(rows: list[tuple[str, str]]) -> str:
    w = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{w}}  {v}" for k, v in rows)


def _num(value: Any, fmt: str, unit: str = "") -> str:
    """``value`` formatted, or ``n/a`` when it could not be computed (None)."""
    return "n/a" if value is None else f"{value:{fmt}}{unit}"


# -- freqsep run ---------------------------------------------------------------------------------


def _cli_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--set`` keys, with ``--samples`` and ``--seed`` when given."""
    overrides = _overrides(args.set)
    for key in ("samples", "seed"):
        if getattr(args, key, None) is not None:
            overrides[key] = getattr(args, key)
    return overrides


def _load(args: argparse.Namespace):
    from .application.config import default_config, load_config

    overrides = _cli_overrides(args)
    return load_config(args.config, overrides) if args.config else default_config(overrides)


def cmd_run(args: argparse.Namespace) -> int:
    from .application.experiment import METRICS_SCHEMA, run_experiment
    from .application.files import write_atomic
    from .application.notes import NOTES_SCHEMA, strict_metrics

    cfg = _load(args)
    if cfg.algorithm != "freqsep":
        return _run_baseline(args, cfg.algorithm)
    spec = cfg.spec
    out = Path(args.out or Path("runs") / spec.name)
    _check_writable(out)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    say(
        f"freqsep run: {spec.name} ({cfg.source}), {len(spec.regions)} regions, "
        f"{spec.samples:,} samples at {spec.fs:g} Hz"
    )
    phases = {
        "signals": "preparing the signals (generating them, or opening the files) ...",
        "compile": "compiling the graph (or loading it from the cache) ...",
        "evaluation": "evaluating against the true models ...",
    }
    extra = {"save_signals": out / "signals.npz"} if args.save_signals else {}
    res = run_experiment(
        cfg,
        progress=not args.quiet,
        on_phase=lambda name: name in phases and say(phases[name]),
        inline=args.inline,
        **extra,
    )
    t0 = time.perf_counter()
    if not args.no_figures:
        say("writing figures ...")
    figures = [] if args.no_figures else _save_figures(res, out)
    res.metrics["figure_seconds"] = time.perf_counter() - t0
    m = strict_metrics(res.metrics)
    write_atomic(out / "metrics.json", json.dumps(m, indent=2, allow_nan=False) + "\n")
    schema = {**METRICS_SCHEMA, "notes": METRICS_SCHEMA.get("notes", NOTES_SCHEMA)}
    write_atomic(out / "metrics_schema.json", json.dumps(schema, indent=2) + "\n")
    _summary(m, spec)
    extra_files = [f"{len(figures)} figures"] if figures else []
    if args.save_signals and (out / "signals.npz").exists():
        extra_files.append("signals.npz")
    more = f" and {', '.join(extra_files)}" if extra_files else ""
    print(f"\n  wrote {out / 'metrics.json'}{more}")
    return 0


def _run_baseline(args: argparse.Namespace, algorithm: str) -> int:
    """``freqsep run`` with ``algorithm`` a full-band baseline: ``freqsep compare`` of that one
    algorithm (the config's ``[compare]`` options), its row written as ``metrics.json``."""
    from .application.compare import compare, compare_table, load_compare_config
    from .application.config import ConfigError
    from .application.files import write_atomic

    if args.save_signals:
        raise ConfigError(
            f"--save-signals: only for algorithm = 'freqsep' (this config runs {algorithm!r})"
        )
    cfg, options = load_compare_config(args.config, _cli_overrides(args))
    spec = cfg.spec
    out = Path(args.out or Path("runs") / spec.name)
    _check_writable(out)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    t0 = time.perf_counter()
    result = compare(
        cfg,
        [algorithm],
        out,
        options={k: v for k, v in options.items() if k != "algorithms"},
        figure=not args.no_figures,
        say=say,
    )
    metrics = {
        "name": spec.name,
        "drive": cfg.source,
        "algorithm": algorithm,
        "fs": spec.fs,
        "samples": int(spec.samples),
        **result["algorithms"][algorithm],
        "wall_seconds": time.perf_counter() - t0,
    }
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    print(f"\n{spec.name}: {algorithm}, PES power reduction over the last quarter of the run")
    print(compare_table(result, spec.fs))
    more = "" if args.no_figures else ", compare.png"
    print(f"\n  wrote {out / 'metrics.json'}, {out / 'compare.json'}{more}")
    return 0


def _summary(m: dict[str, Any], spec) -> None:
    done = m["schedule"]["done_at"]
    att, bounds = m.get("attenuation_db") or {}, m.get("bounds_db") or {}
    rate = m["samples_per_second"]
    rows = [
        (
            "samples",
            f"{m['samples']:,} ({rate / 1e6:.2f} M samples/s, {rate / spec.fs:.1f} x real time)",
        ),
        (
            "schedule",
            f"done at sample {done:,}"
            if done >= 0
            else "NOT FINISHED within the run (shorter than the schedule; see notes)",
        ),
        ("PES reduction", _num(att.get("total"), "+.2f", " dB (total)")),
        ("structure bound", _num(bounds.get("structure"), "+.2f", " dB")),
        (
            "full-band FIR bound",
            _num(bounds.get("fullband_causal"), "+.2f", " dB")
            + f" ({bounds.get('fullband_taps', '?')} taps/actuator)",
        ),
        (
            "time [s]",
            "  ".join(
                f"{k} {m.get(f'{k}_seconds') or 0.0:.2f}"
                for k in ("build", "compile", "signal", "simulation", "evaluation", "figure")
            ),
        ),
        ("kernels", f"{m.get('kernels', '?')} (--inline / --no-inline)"),
    ]
    print(f"\n{spec.name}: FREQ_SEPA results\n" + _table(rows))
    if m.get("regions"):
        print(
            "\n  region  band [kHz]       actuator  reduction  model err  W err (med)  "
            "W gain/phase err (max, inner half)"
        )
    for i, r in enumerate(m.get("regions") or []):
        lo, hi = r["band_hz"]
        gain, phase = r["controller_gain_error_db_max"], r["controller_phase_error_deg_max"]
        print(
            f"  {i:>6}  {lo / 1e3:6.2f}-{hi / 1e3:6.2f}  {r['actuator']:>8}  "
            f"{_num(r['attenuation_db'], '+7.2f', ' dB'):>10}  "
            f"{_num(r['model_error_median'], '9.2f'):>9}  "
            f"{_num(r['controller_error_median'], '11.2f'):>11}  "
            f"{_num(gain, '5.1f', ' dB')} / {_num(phase, '5.1f', ' deg')}"
        )
    for note in m.get("notes") or []:
        print(f"  note: {note}")


def _check_writable(out: Path) -> None:
    """Fail before the run if the results could not be written to ``out``."""
    import tempfile

    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder; give a folder for the results")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write results there ({exc.strerror})") from None


def _save_figures(res, out: Path) -> list[Path]:
    from .application.plots import save_all

    return save_all(res, out)


# -- freqsep config ------------------------------------------------------------------------------


def cmd_config(args: argparse.Namespace) -> int:
    from .application.config import BUILTIN, describe_keys

    if args.list or (args.config is None and not args.set):
        rows = describe_keys()
        wk = max(len(k) for k, _, _ in rows)
        wd = min(max(len(d) for _, d, _ in rows), 28)
        print(f"  {'key':<{wk}}  {'default':<{wd}}  meaning")
        for key, default, meaning in rows:
            print(f"  {key:<{wk}}  {default:<{wd}}  {meaning}")
        flat = []
        for k, v in BUILTIN.items():
            items = v.items() if isinstance(v, dict) else [(None, v)]
            flat += [(k if sub is None else f"{k}.{sub}", val) for sub, val in items]
        print(
            "\n  freqsep run without a config uses these values over the defaults: "
            + ", ".join(f"{k} = {json.dumps(v)}" for k, v in flat)
        )
        if args.config is None and not args.set:
            return 0
    cfg = _load(args)
    spec = cfg.spec
    print(
        f"{cfg.source}: valid: '{spec.name}', {len(spec.regions)} regions "
        f"({', '.join(r.actuator for r in spec.regions)}), {spec.samples:,} samples at "
        f"{spec.fs:g} Hz, seed {spec.seed}"
    )
    return 0


# -- freqsep drive -------------------------------------------------------------------------------


def cmd_drive(args: argparse.Namespace) -> int:
    from .application.files import write_atomic
    from .library import drives
    from .library.drives.report import benchmark_case_table, loop_report, plot_drive

    name = args.name or "benchmark"
    if name == "benchmark" or name.startswith("benchmark:"):
        case = args.case
        if ":" in name:
            text = name.split(":", 1)[1]
            try:
                case = int(text)
            except ValueError:
                raise UsageError(
                    f"drive {name!r}: the case must be a whole number 1..9, got {text!r}"
                ) from None
        if not 1 <= case <= 9:
            raise UsageError(f"drive {name!r}: the benchmark case must be 1..9, got {case}")
        drive = drives.benchmark(case)
    elif Path(name).suffix.lower() == ".mat":
        if not Path(name).is_file():
            raise UsageError(f"drive {name}: file not found (give a Model.mat path)")
        drive = drives.from_mat(name)
    else:
        raise UsageError(
            f"drive {name!r}: use 'benchmark', 'benchmark:<case 1-9>' or a path to a .mat file "
            "(the authors' Model.mat)"
        )
    out = Path(args.out or Path("runs") / "drive")
    _check_writable(out)
    paths = plot_drive(drive, out)
    report = loop_report(drive)
    benchmark = name == "benchmark" or name.startswith("benchmark:")
    if benchmark:  # what the benchmark's users compare: 3-sigma and margins of all nine cases
        report["cases"] = benchmark_case_table(three_sigma=True)
    write_atomic(out / "drive.json", json.dumps(report, indent=2, default=float) + "\n")
    rows = [
        ("drive", f"{report['name']} at {report['fs_Hz']:g} Hz"),
        ("actuators", ", ".join(report["actuators"])),
        ("paths", ", ".join(report["paths"])),
    ]
    loop = report.get("loop")
    if loop:
        gms = [gm for _, gm in loop["phase_crossovers_Hz_GM_dB"] if gm > 0]
        rows += [
            ("gain crossover", f"{loop['first_gain_crossover_Hz']:.1f} Hz"),
            ("phase margin", f"{loop['phase_margin_deg']:.2f} deg"),
            ("gain margin", f"{min(gms):.2f} dB" if gms else "n/a"),
            ("peak |S|", f"{loop['peak_S_dB']:+.2f} dB at {loop['peak_S_f_Hz'] / 1e3:.2f} kHz"),
            (
                "closed loop",
                f"{'stable' if loop['stable'] else 'UNSTABLE'} (max |pole| "
                f"{loop['closed_loop_max_abs_pole']:.5f})",
            ),
        ]
    print(_table(rows))
    if benchmark:
        print(
            "\n  case  temp  PZT gain  3-sigma [% Tp]  crossover [Hz]  PM [deg]  GM [dB]  "
            "peak |S| [dB]"
        )
        for c in report["cases"]:
            gm = "n/a" if c["min_gain_margin_dB"] is None else f"{c['min_gain_margin_dB']:7.2f}"
            print(
                f"  {c['case']:>4}  {c['temperature']!s:>4}  {c['pzt_gain']!s:>8}  "
                f"{c['three_sigma_percent']:14.3f}  {c['first_gain_crossover_Hz']:14.1f}  "
                f"{c['phase_margin_deg']:8.2f}  {gm:>7}  {c['peak_S_dB']:13.2f}"
            )
    print(f"  wrote {len(paths)} figures and drive.json to {out}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .application.sweep import (
        default_workers,
        load_sweep,
        progress_line,
        run_sweep,
        sweep_inline,
    )

    sweep = load_sweep(args.sweep)
    out = Path(args.out or Path("runs") / f"sweep-{Path(args.sweep).stem}")
    _check_writable(out)
    where = args.scheduler or f"a local Dask cluster of {args.workers or default_workers()} workers"
    inline = sweep_inline(True if args.inline else None)
    print(
        f"freqsep sweep: {len(sweep.points)} points ({', '.join(sweep.varied) or 'no keys'}) "
        f"on {where}, kernels {'inlined' if inline else 'called'}",
        file=sys.stderr,
    )

    def show(counts, elapsed):
        if not args.quiet:
            print("\r  " + progress_line(counts, elapsed) + "   ", end="", file=sys.stderr)

    res = run_sweep(
        sweep,
        out,
        scheduler=args.scheduler,
        workers=args.workers,
        resume=args.resume,
        inline=inline,
        progress=show,
    )
    if res.ran and not args.quiet:
        print(file=sys.stderr)
    failed = [r for r in res.rows if r.get("status") != "ok"]
    print(
        f"  {len(res.rows)} points: {len(res.rows) - len(failed)} ok, {len(failed)} failed "
        f"({res.ran} run now, {res.skipped} kept from before) in {res.wall_seconds:.1f} s; "
        f"compiling took {100 * res.compile_share:.1f} % of the task time"
    )
    for r in failed[:5]:
        print(f"  failed: point {r['point']}: {r.get('error')}")
    print(f"  wrote {res.table}, {out / 'rows.jsonl'}, {out / 'sweep.json'}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from .application.compare import compare, compare_table, load_compare_config, parse_algorithms

    names = None if args.algorithms is None else parse_algorithms(args.algorithms)
    cfg, options = load_compare_config(args.config, _cli_overrides(args))
    out = Path(args.out or Path("runs") / cfg.spec.name)
    _check_writable(out)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    result = compare(
        cfg,
        names if names is not None else options["algorithms"],
        out,
        options={k: v for k, v in options.items() if k != "algorithms"},
        figure=not args.no_figures,
        say=say,
        repeats=args.repeats,
    )
    print(f"\n{cfg.spec.name}: PES power reduction over the last quarter of the run")
    print(compare_table(result, cfg.spec.fs))
    more = "" if args.no_figures else " and compare.png"
    print(f"\n  wrote {out / 'compare.json'}{more}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .benchmarks import run_all

    run_all(quick=args.quick, peers=not args.no_peers)
    return 0


def _run_epilog() -> str:
    """The config keys that exist, for ``freqsep run --help`` (from the config module)."""
    import textwrap

    from .application.config import MODEL_KINDS, VIBRATION_KINDS, describe_keys

    sections: dict[str, list[str]] = {}
    for key, _, _ in describe_keys():
        head, _, rest = key.partition(".")
        sections.setdefault(head if rest else "", []).append(rest or head)
    lines = ["config keys (freqsep config --list: defaults and meanings):"]
    for head, keys in sections.items():
        unique = list(dict.fromkeys(keys))
        lines.append(("  top level: " if not head else f"  [{head}] ") + ", ".join(unique))
    lines.append("  models.kind: " + ", ".join(MODEL_KINDS) + " (models.case 1..9: benchmark case)")
    lines.append("  vibration.kind: " + ", ".join(VIBRATION_KINDS))
    lines.append(
        "Whole numbers (samples, seed, n_a, ...) are integers (2e6 is accepted, 1.5 is not), "
        "numbers are never true/false, and a user mistake prints one 'freqsep: error:' line "
        "(exit 2)."
    )
    wrapped = [
        textwrap.fill(line, 90, subsequent_indent="      ", break_on_hyphens=False)
        for line in lines
    ]
    return "\n".join(wrapped)


def _config_arguments(p: argparse.ArgumentParser, set_example: str) -> None:
    """The config file and what overrides it: ``config``, ``--out``, ``--samples``, ``--seed``,
    ``--set`` (``freqsep run`` and ``freqsep compare``; read back by :func:`_cli_overrides`)."""
    p.add_argument("config", nargs="?", help="TOML configuration (see examples/*.toml)")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/<name>)")
    p.add_argument(
        "--samples", type=_whole_arg(1), metavar="N", help="samples to simulate (e.g. 400000)"
    )
    p.add_argument("--seed", type=_whole_arg(0), metavar="S", help="random seed (>= 0)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a config key, e.g. --set {set_example} (repeatable)",
    )


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="freqsep",
        description="Frequency-separation adaptive feed-forward control (FREQ_SEPA) as "
        "block diagrams: run experiments, inspect drives, benchmark the core.",
        epilog="User mistakes print one 'freqsep: error: ...' line and exit 2 (FREQSEP_DEBUG=1 "
        "shows the traceback); internal errors show the traceback and exit 1; Ctrl-C exits 130.",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser(
        "run",
        help="run FREQ_SEPA on a drive; write metrics.json and figures",
        description="Run FREQ_SEPA from a TOML config (default: the built-in "
        "dual-stage benchmark drive). Writes DIR/metrics.json (schema in "
        "DIR/metrics_schema.json) and PNG figures. With algorithm = 'fxrls_oracle', "
        "'fxrls', 'fxlms' (full-band baselines) or 'delayless' (the delayless subband "
        "controller; a config key, or --set algorithm=...) it runs that algorithm as "
        "'freqsep compare' does and writes DIR/metrics.json, DIR/compare.json and "
        "DIR/compare.png.",
        lazy_epilog=_run_epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _config_arguments(r, "models.path=Model.mat")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.add_argument(
        "--save-signals",
        action="store_true",
        help="also write DIR/signals.npz (a, d, e, u_<actuator>, fs, eval_start)",
    )
    r.add_argument(
        "--inline",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="--inline compiles the loop with the kernels inlined (the fastest loop, about 1 min "
        "per new structure on 2 cores), --no-inline calls them (about 20 s, a loop 1.6-1.8x "
        "slower). Default: inlined if already compiled in the cache or for runs of 1e7 samples "
        "or more, else called (FREQSEP_INLINE=1/0 sets it too)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)
    c = sub.add_parser(
        "config",
        help="list every config key with its default and meaning, or check a config",
        description="With --list (or nothing): print every config key, its default and its "
        "meaning. With CONFIG and/or --set: check that configuration (default: the built-in "
        "run) without running it.",
    )
    c.add_argument("config", nargs="?", help="TOML configuration to check")
    c.add_argument("--list", action="store_true", help="print every key")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override")
    c.set_defaults(func=cmd_config)
    d = sub.add_parser("drive", help="plot a drive's P, S_D, R and baseline loop figures")
    d.add_argument("name", nargs="?", help="'benchmark', 'benchmark:<case>' or a Model.mat path")
    d.add_argument("--case", type=_whole_arg(1), default=2, help="benchmark case 1..9 (default 2)")
    d.add_argument("--out", metavar="DIR", help="output folder (default runs/drive)")
    d.set_defaults(func=cmd_drive)
    w = sub.add_parser(
        "sweep",
        help="run a grid of configs (drives, spectra, seeds, settings) on Dask",
        description="Run every point of SWEEP.toml's [grid] (and [zip]) on a Dask cluster: "
        "an embedded LocalCluster, or --scheduler ADDRESS. Writes DIR/results.parquet (or "
        ".csv), DIR/rows.jsonl, DIR/runs/<point>/metrics.json, DIR/sweep.json and "
        "DIR/attenuation.png. See examples/sweeps/.",
    )
    w.add_argument("sweep", help="sweep file (TOML: base, [set], [grid], [zip], figures)")
    w.add_argument("--out", metavar="DIR", help="output folder (default runs/sweep-<name>)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://host:8786")
    w.add_argument(
        "--workers", type=_whole_arg(1), metavar="N", help="local workers (default: cores)"
    )
    w.add_argument("--resume", action="store_true", help="run only the points not yet done")
    w.add_argument(
        "--inline",
        action="store_true",
        help="compile with the kernels inlined: a loop about 2x faster, but each new structure "
        "compiles in 60-110 s instead of 15-41 s; pays from about 4e7 samples per structure "
        "(default: kernels called, or FREQSEP_INLINE if set)",
    )
    w.add_argument("--quiet", action="store_true", help="no progress line")
    w.set_defaults(func=cmd_sweep)
    cp = sub.add_parser(
        "compare",
        help="FREQ_SEPA against full-band FxRLS / FxLMS and the delayless controller",
        description="Draw the config's signals once (default: the built-in drive) and run "
        "each algorithm on them: freqsep (FREQ_SEPA as 'freqsep run' does), fxrls_oracle "
        "(full-band FxRLS through the true paths), fxrls and fxlms (full-band, online "
        "modelling of the paths), delayless (FREQ_SEPA's identification, a full-band FIR per "
        "actuator on the accelerometer adapted in the regions' bands). Writes DIR/compare.json "
        "(attenuation over the last quarter of the run, per band, the least-squares bounds, "
        "ns/sample, adapted parameters, convergence) and DIR/compare.png. Full-band options: "
        "the config's [compare] table (n_taps, excitation, model_mu, delayless_*, ...; see "
        "freqsep.application.compare.COMPARE_KEYS).",
    )
    _config_arguments(cp, "compare.n_taps=32")
    cp.add_argument(
        "--algorithms",
        metavar="A,B,...",
        help="comma-separated: freqsep, fxrls_oracle, fxrls, fxlms, delayless (default: all, "
        "or the "
        "config's compare.algorithms)",
    )
    cp.add_argument("--no-figures", action="store_true", help="skip compare.png")
    cp.add_argument(
        "--repeats",
        type=_whole_arg(1),
        metavar="R",
        help="timed runs per algorithm: ns/sample is their median, the runs after the first "
        "interleaved across the algorithms (default: the config's compare.repeats, else 1)",
    )
    cp.add_argument("--quiet", action="store_true", help="no progress lines")
    cp.set_defaults(func=cmd_compare)
    b = sub.add_parser("bench", help="time graphs against hand-fused Numba kernels")
    b.add_argument("--quick", action="store_true", help="shorter runs")
    b.add_argument("--no-peers", action="store_true", help="skip bdsim/PathSim/python-control")
    b.set_defaults(func=cmd_bench)
    return p


def _report(exc: BaseException) -> int:
    """Print ``exc`` as a user error (one line, 2) or an internal error (traceback, 1)."""
    import traceback

    if user_error(exc) and not os.environ.get("FREQSEP_DEBUG"):
        print(f"freqsep: error: {_message(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    traceback.print_exception(exc)
    if user_error(exc):  # FREQSEP_DEBUG: the traceback of a user error
        print(f"freqsep: error: {_message(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    print(
        "freqsep: internal error, please report it with the traceback above (and the command "
        "line and config that caused it)",
        file=sys.stderr,
    )
    return EXIT_INTERNAL_ERROR


class _Warnings:
    """Python warnings during a command, each shown once as one line ``freqsep: warning: ...``
    when the command succeeds (:meth:`show`); a command that fails shows only its error line
    (the warnings were consequences), unless ``FREQSEP_DEBUG`` is set."""

    def __enter__(self) -> _Warnings:
        import warnings

        self._ctx = warnings.catch_warnings(record=True)
        self.caught = self._ctx.__enter__()
        warnings.simplefilter("default")  # once per place
        return self

    def show(self) -> None:
        seen = set()
        for w in self.caught:
            text = " ".join(str(w.message).split())
            if text not in seen:
                seen.add(text)
                print(f"freqsep: warning: {text} ({w.category.__name__})", file=sys.stderr)
        self.caught.clear()

    def __exit__(self, *exc) -> None:
        if os.environ.get("FREQSEP_DEBUG"):
            self.show()
        self._ctx.__exit__(*exc)


def main(argv: list[str] | None = None) -> int:
    """The ``freqsep`` command; returns the exit status (0, 2 for a user mistake, 1 for an
    internal error, 130 for Ctrl-C; see :mod:`freqsep._interrupt` for the SIGINT handling)."""
    with Interrupts(command=argv is None) as intr, _Warnings() as said:
        try:
            args = build_parser().parse_args(argv)
            status = args.func(args)
            said.show()
            return intr.stopped() if intr.interrupted else status
        except KeyboardInterrupt:
            return intr.stopped()
        except SystemExit:  # --help
            if intr.interrupted:
                return intr.stopped()
            raise
        except Exception as exc:
            if intr.interrupted:
                return intr.stopped()
            return _report(exc)
        except BaseException:
            if intr.interrupted:
                return intr.stopped()
            raise


if __name__ == "__main__":
    raise SystemExit(main())
