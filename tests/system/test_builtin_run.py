"""`freqsep run` with no config: FREQ_SEPA on the built-in benchmark drive, metrics and figures."""

import json
import subprocess
import sys


def test_builtin_run_writes_metrics_and_figures(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "freqsep", "run", "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["schedule"]["done_at"] > 0
    assert m["attenuation_db"]["total"] >= 2.0
    assert m["attenuation_db"]["total"] <= m["bounds_db"]["structure"] + 0.3
    for name in ("bank", "models", "controllers", "pes_spectra", "pes_trace", "coefficients"):
        png = out / f"{name}.png"
        assert png.exists() and png.stat().st_size > 10_000
    assert "PES reduction" in proc.stdout
