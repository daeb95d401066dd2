"""The ``freqsep`` command line: ``run``, ``drive`` and ``bench``."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

USER_ERRORS = (ValueError, KeyError, OSError)


def _parse_value(text: str) -> Any:
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _overrides(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(
                f"--set {item!r}: expected KEY=VALUE, e.g. --set schedule.warmup=50000"
            )
        out[key.strip()] = _parse_value(value.strip())
    return out


def _table(rows: list[tuple[str, str]]) -> str:
    w = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{w}}  {v}" for k, v in rows)


def cmd_run(args: argparse.Namespace) -> int:
    from .application.config import default_config, load_config
    from .application.experiment import METRICS_SCHEMA, run_experiment

    overrides = _overrides(args.set)
    if args.samples is not None:
        overrides["samples"] = args.samples
    if args.seed is not None:
        overrides["seed"] = args.seed
    cfg = load_config(args.config, overrides) if args.config else default_config(overrides)
    spec = cfg.spec
    out = Path(args.out or Path("runs") / spec.name)
    if not args.quiet:
        print(
            f"freqsep run: {spec.name} ({cfg.source}), {len(spec.regions)} regions, "
            f"{spec.samples:,} samples at {spec.fs:g} Hz",
            file=sys.stderr,
        )
    res = run_experiment(cfg, progress=not args.quiet)
    m = res.metrics
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
    (out / "metrics_schema.json").write_text(json.dumps(METRICS_SCHEMA, indent=2) + "\n")
    figures = [] if args.no_figures else _save_figures(res, out)
    rows = [
        (
            "samples",
            f"{m['samples']:,} ({m['samples_per_second'] / 1e6:.2f} M samples/s, "
            f"{m['samples_per_second'] / spec.fs:.1f} x real time)",
        ),
        ("schedule done at", f"{m['schedule']['done_at']:,}"),
        ("PES reduction", f"{m['attenuation_db']['total']:+.2f} dB (total)"),
        ("structure bound", f"{m['bounds_db']['structure']:+.2f} dB"),
        (
            "full-band FIR bound",
            f"{m['bounds_db']['fullband_causal']:+.2f} dB "
            f"({m['bounds_db']['fullband_taps']} taps/actuator)",
        ),
    ]
    print(f"\n{spec.name}: FREQ_SEPA results\n" + _table(rows))
    print(
        "\n  region  band [kHz]       actuator  reduction  model err  W err (med)  "
        "W gain/phase err (max, inner half)"
    )
    for i, r in enumerate(m["regions"]):
        lo, hi = r["band_hz"]
        gain, phase = r["controller_gain_error_db_max"], r["controller_phase_error_deg_max"]
        print(
            f"  {i:>6}  {lo / 1e3:6.2f}-{hi / 1e3:6.2f}  {r['actuator']:>8}  "
            f"{r['attenuation_db']:+7.2f} dB  {r['model_error_median']:9.2f}  "
            f"{r['controller_error_median']:11.2f}  {gain:5.1f} dB / {phase:5.1f} deg"
        )
    extra = f" and {len(figures)} figures" if figures else ""
    print(f"\n  wrote {out / 'metrics.json'}{extra}")
    return 0


def _save_figures(res, out: Path) -> list[Path]:
    from .application.plots import save_all

    return save_all(res, out)


def cmd_drive(args: argparse.Namespace) -> int:
    from .library import drives
    from .library.drives.report import loop_report, plot_drive

    name = args.name or "benchmark"
    if name == "benchmark" or name.startswith("benchmark:"):
        case = int(name.split(":", 1)[1]) if ":" in name else args.case
        drive = drives.benchmark(case)
    elif Path(name).suffix == ".mat":
        drive = drives.from_mat(name)
    else:
        raise ValueError(
            f"drive {name!r}: use 'benchmark', 'benchmark:<case 1-9>' or a path to a Model.mat"
        )
    out = Path(args.out or Path("runs") / "drive")
    paths = plot_drive(drive, out)
    report = loop_report(drive)
    (out / "drive.json").write_text(json.dumps(report, indent=2, default=float) + "\n")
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
    print(f"  wrote {len(paths)} figures and drive.json to {out}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .benchmarks import run_all

    run_all(quick=args.quick, peers=not args.no_peers)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="freqsep",
        description="Frequency-separation adaptive feed-forward control (FREQ_SEPA) as "
        "block diagrams: run experiments, inspect drives, benchmark the core.",
        epilog="User mistakes print one 'freqsep: error: ...' line and exit 2; set "
        "FREQSEP_DEBUG=1 for the traceback.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser(
        "run",
        help="run FREQ_SEPA on a drive; write metrics.json and figures",
        description="Run FREQ_SEPA from a TOML config (default: the built-in "
        "dual-stage benchmark drive). Writes DIR/metrics.json (schema in "
        "DIR/metrics_schema.json) and PNG figures.",
    )
    r.add_argument("config", nargs="?", help="TOML configuration (see examples/*.toml)")
    r.add_argument("--out", metavar="DIR", help="output folder (default runs/<name>)")
    r.add_argument("--samples", type=int, metavar="N", help="samples to simulate")
    r.add_argument("--seed", type=int, metavar="S", help="random seed")
    r.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key, e.g. --set models.path=Model.mat (repeatable)",
    )
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)
    d = sub.add_parser("drive", help="plot a drive's P, S_D, R and baseline loop figures")
    d.add_argument("name", nargs="?", help="'benchmark', 'benchmark:<case>' or a Model.mat path")
    d.add_argument("--case", type=int, default=2, help="benchmark case 1..9 (default 2)")
    d.add_argument("--out", metavar="DIR", help="output folder (default runs/drive)")
    d.set_defaults(func=cmd_drive)
    b = sub.add_parser("bench", help="time graphs against hand-fused Numba kernels")
    b.add_argument("--quick", action="store_true", help="shorter runs")
    b.add_argument("--no-peers", action="store_true", help="skip bdsim/PathSim/python-control")
    b.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("freqsep: interrupted", file=sys.stderr)
        return 130
    except USER_ERRORS as exc:
        ours = type(exc).__module__.startswith("freqsep") or isinstance(exc, OSError)
        if os.environ.get("FREQSEP_DEBUG") or not ours:
            raise
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"freqsep: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
