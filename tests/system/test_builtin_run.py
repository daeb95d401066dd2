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
    # measured (README, 2026-12-16): 4.32 dB total, 91 % of the 4.75 dB structure bound; regions
    # 4.80 / 1.18 / -2.50 / -1.19 dB (the MA regions hold under 1 % of the PES power); model
    # error medians 0.31 / 0.27 / 0.11 / 0.33. One seed: tolerances of a few tenths of a dB.
    assert 4.1 <= m["attenuation_db"]["total"] <= m["bounds_db"]["structure"] + 0.1
    assert 0.86 <= m["fraction_of_structure_bound"] <= 0.96
    per_band = m["attenuation_db"]["per_band"]
    assert per_band[0] >= 4.5 and per_band[1] >= 0.9
    assert per_band[2] >= -3.0 and per_band[3] >= -1.6
    for r, hi in zip(m["regions"], (0.36, 0.32, 0.15, 0.38), strict=True):
        assert r["model_error_median"] <= hi
    for name in ("bank", "models", "controllers", "pes_spectra", "pes_trace", "coefficients"):
        png = out / f"{name}.png"
        assert png.exists() and png.stat().st_size > 10_000
    assert "PES reduction" in proc.stdout
