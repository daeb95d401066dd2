"""The ``freqsep`` command line: ``run``, ``drive`` and ``bench``."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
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
    _check_writable(out)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    say(
        f"freqsep run: {spec.name} ({cfg.source}), {len(spec.regions)} regions, "
        f"{spec.samples:,} samples at {spec.fs:g} Hz"
    )
    phases = {
        "compile": "compiling the graph (or loading it from the cache) ...",
        "evaluation": "evaluating against the true models ...",
    }
    res = run_experiment(
        cfg, progress=not args.quiet, on_phase=lambda name: name in phases and say(phases[name])
    )
    m = res.metrics
    t0 = time.perf_counter()
    if not args.no_figures:
        say("writing figures ...")
    figures = [] if args.no_figures else _save_figures(res, out)
    m["figure_seconds"] = time.perf_counter() - t0
    _write_atomic(out / "metrics.json", json.dumps(m, indent=2) + "\n")
    _write_atomic(out / "metrics_schema.json", json.dumps(METRICS_SCHEMA, indent=2) + "\n")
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
        (
            "time [s]",
            "  ".join(
                f"{k} {m[f'{k}_seconds']:.2f}"
                for k in ("compile", "signal", "simulation", "evaluation", "figure")
            ),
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


def _check_writable(out: Path) -> None:
    """Fail before the run if the results could not be written to ``out``."""
    import tempfile

    if out.exists() and not out.is_dir():
        raise OSError(f"--out {out}: exists and is not a folder; give a folder for the results")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise OSError(f"--out {out}: cannot write results there ({exc.strerror})") from None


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


def _write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a new file beside it and a rename: ``path`` is never
    partial (an interrupted run leaves the previous file or none)."""
    import secrets

    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def main(argv: list[str] | None = None) -> int:
    """The ``freqsep`` command; returns the exit status.

    Ctrl-C (SIGINT) ends a command in any phase with status 130 and one stderr line,
    ``freqsep: interrupted`` (after a newline if a progress bar is on the line), never a
    traceback. The first SIGINT raises KeyboardInterrupt, later ones do nothing; one that library
    code swallows (in a finalizer or a C callback) is raised again, and any exception that
    escapes after a SIGINT counts as the interrupt. Run as the command (``argv`` None), a
    watchdog thread ends the process if it has not stopped 0.4 s after the SIGINT; inside
    Numba's compiler or cache loader the KeyboardInterrupt is not raised at all (raised inside
    one of its C callbacks it can leave a broken function behind, then a segfault), the
    watchdog ends the process instead. SIGINT is ignored once the command is done, so one
    arriving while the process exits prints nothing. A compiled call that holds the GIL (a
    Numba kernel) is interrupted only when it returns.
    """
    import _thread
    import signal
    import threading
    import time

    class LineTracker:  # sys.stderr, remembering whether what was written so far ends a line
        def __init__(self, stream):
            self.stream, self.at_line_start = stream, True

        def write(self, text):
            if text:
                self.at_line_start = text.endswith("\n")
            return self.stream.write(text)

        def __getattr__(self, name):
            return getattr(self.stream, name)

    command = argv is None
    err = LineTracker(sys.stderr)
    interrupted, done = threading.Event(), threading.Event()  # a SIGINT came; ended without
    pending, raised = threading.Event(), threading.Event()  # not raised yet; raised
    said = threading.Lock()

    def say(raw: bool = False) -> None:
        if not said.acquire(blocking=False):
            return
        text = ("" if err.at_line_start else "\n") + "freqsep: interrupted\n"
        try:
            if raw:  # from the watchdog: no Python-level buffer (its lock may be held)
                os.write(err.stream.fileno(), text.encode())
            else:
                err.stream.write(text)
                err.stream.flush()
        except (OSError, ValueError, AttributeError):
            pass

    def stopped() -> int:
        say()
        try:
            sys.stdout.flush()
        except (OSError, ValueError):
            pass
        return 130

    def in_numba(frame) -> bool:
        while frame is not None:
            if frame.f_globals.get("__name__", "").startswith(("numba.", "llvmlite.")):
                return True
            frame = frame.f_back
        return False

    def on_sigint(signum, frame):
        if raised.is_set() and not pending.is_set():
            return  # another Ctrl-C while stopping
        interrupted.set()
        pending.set()
        if wakeup is not None and in_numba(frame):
            return  # the watchdog signals again until it lands outside Numba, or ends the process
        pending.clear()
        raised.set()
        raise KeyboardInterrupt

    def unraisable(info) -> None:
        if isinstance(info.exc_value, KeyboardInterrupt):  # swallowed where it was raised
            pending.set()
            _thread.interrupt_main(signal.SIGINT)
        else:
            old_hook(info)

    def watchdog(fd: int) -> None:
        try:
            while True:
                data = os.read(fd, 64)  # signal numbers, from the C-level handler
                if not data:  # closed: the command is done
                    os.close(fd)
                    return
                if signal.SIGINT in data:  # fd stays open: interrupt_main() writes to it too
                    break
        except OSError:
            return
        deadline = time.monotonic() + 0.4
        while not done.wait(0.02):
            if time.monotonic() > deadline:
                say(raw=True)
                os._exit(130)
            if pending.is_set():
                _thread.interrupt_main(signal.SIGINT)

    old_hook = sys.unraisablehook
    main_thread = threading.current_thread() is threading.main_thread()  # else: no handling
    old_sigint = signal.getsignal(signal.SIGINT) if main_thread else None
    wakeup = None
    if main_thread:
        sys.stderr, sys.unraisablehook = err, unraisable
        signal.signal(signal.SIGINT, on_sigint)
        if command:
            r, w = os.pipe()
            try:
                os.set_blocking(w, False)
                wakeup = (w, signal.set_wakeup_fd(w, warn_on_full_buffer=False))
            except (OSError, ValueError):  # (Windows wants a socket): no watchdog
                os.close(r)
                os.close(w)
            else:
                watcher = threading.Thread(target=watchdog, args=(r,), daemon=True)
                watcher.start()
    try:
        args = build_parser().parse_args(argv)
        status = args.func(args)
        return stopped() if interrupted.is_set() else status
    except KeyboardInterrupt:
        return stopped()
    except USER_ERRORS as exc:
        if interrupted.is_set():
            return stopped()
        ours = type(exc).__module__.startswith("freqsep") or isinstance(exc, OSError)
        if os.environ.get("FREQSEP_DEBUG") or not ours:
            raise
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"freqsep: error: {msg}", file=sys.stderr)
        return 2
    except BaseException:
        if interrupted.is_set():
            return stopped()
        raise
    finally:
        if not interrupted.is_set():
            done.set()
        if main_thread:
            if sys.stderr is err:
                sys.stderr = err.stream
            sys.unraisablehook = old_hook
            signal.signal(signal.SIGINT, signal.SIG_IGN if command else old_sigint)
            if wakeup is not None:
                signal.set_wakeup_fd(wakeup[1])
                os.close(wakeup[0])


if __name__ == "__main__":
    raise SystemExit(main())
