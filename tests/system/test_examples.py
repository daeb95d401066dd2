"""The example script runs and its figure is written."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_closed_loop_example(tmp_path):
    out = tmp_path / "loop.png"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "closed_loop.py"), str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    err = float(proc.stdout.split("closed form:")[1].split()[0])
    assert err < 1e-12
    assert out.stat().st_size > 10_000
