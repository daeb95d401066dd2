"""Ctrl-C stops ``freqsep run`` within a second in any phase: exit 130, one line, no traceback.

Each case starts ``python -m freqsep run`` on the built-in drive, waits until the run has
printed the marker of a phase on stderr, sends SIGINT and checks the exit. A phase is chosen by
its marker: add a row to PHASES for each marker the run prints (e.g. a phase banner).

The exit takes 0.02-0.12 s after the signal, also with both cores busy (measured 2026-12-17,
two CPU-bound processes beside it), so the 1 s bound holds with the suite running alongside.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = 1_500_000

# phase -> (regex on stderr that shows the run is in that phase, metrics.json may exist then)
PHASES = {
    # the header line comes just before the signals, graph build and compile (or cache load)
    "start": (r"(?m)^freqsep run: ", False),
    # the progress bar: "[###   ]    262,144/1,500,000 samples  1.00 M/s"
    "signals": (r"preparing the signals", False),
    "compile": (r"compiling the graph", False),
    "simulation": (r"/[\d,]+ samples", False),
    # evaluation is short: the run may have written a complete metrics.json by then
    "evaluation": (r"evaluating against the true models", True),
}


def _env(cache: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "FREQSEP_DEBUG")}
    env["FREQSEP_CACHE_DIR"] = str(cache)
    return env


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory) -> Path:
    """The suite's cache folder, warmed by one short run, so that the interrupted runs do not
    compile (the built-in graph is usually there already: other tests run it)."""
    from freqsep.graphs.cache import cache_root

    cache = cache_root()
    out = tmp_path_factory.mktemp("warm")
    done = subprocess.run(
        [sys.executable, "-m", "freqsep", "run", "--samples", "20000", "--no-figures"]
        + ["--out", str(out)],
        env=_env(cache),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    return cache


def _interrupt_at(marker: str, cache: Path, out: Path, wait: float = 120.0):
    """Start the run, SIGINT it once ``marker`` is on stderr; (exit code, seconds, stderr)."""
    with open(out.parent / "stdout.txt", "wb") as stdout:
        proc = subprocess.Popen(
            [sys.executable, "-m", "freqsep", "run", "--samples", str(SAMPLES)]
            + ["--out", str(out)],
            env=_env(cache),
            cwd=ROOT,
            stdout=stdout,
            stderr=subprocess.PIPE,
        )
    fd = proc.stderr.fileno()
    os.set_blocking(fd, False)
    err = b""

    def read() -> None:
        nonlocal err
        try:
            while chunk := os.read(fd, 65536):
                err += chunk
        except BlockingIOError:
            pass

    try:
        deadline = time.monotonic() + wait
        while not re.search(marker, err.decode(errors="replace")):
            read()
            if proc.poll() is not None:
                read()
                pytest.fail(f"the run ended ({proc.returncode}) before {marker!r}:\n{err.decode()}")
            if time.monotonic() > deadline:
                pytest.fail(f"no {marker!r} on stderr after {wait} s:\n{err.decode()}")
            time.sleep(0.005)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        while proc.poll() is None and time.monotonic() - t0 < 10.0:
            time.sleep(0.002)
        elapsed = time.monotonic() - t0
        read()
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        read()
        proc.stderr.close()
    return proc.returncode, elapsed, err.decode(errors="replace")


@pytest.mark.parametrize("phase", list(PHASES))
def test_sigint_stops_the_run_within_a_second(phase, warm_cache, tmp_path):
    marker, metrics_may_exist = PHASES[phase]
    out = tmp_path / "out"
    code, elapsed, err = _interrupt_at(marker, warm_cache, out)
    assert code == 130, err
    assert elapsed <= 1.0, f"stopped {elapsed:.2f} s after SIGINT\n{err}"
    # on a line of its own: after a newline even when a progress bar ("\r[##  ] ...") was there
    assert err.split("\n").count("freqsep: interrupted") == 1, repr(err[-300:])
    assert "Traceback" not in err and "Exception ignored" not in err, err
    metrics = out / "metrics.json"
    if metrics_may_exist and metrics.exists():
        json.loads(metrics.read_text())  # complete, never partial
    else:
        assert not metrics.exists()
