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
    # measured (README, 2026-12-24; the robust default: the joint tracking, automatic
    # excitation, supervisors): 4.75 dB total, 99.8 % of the 4.76 dB structure bound; regions
    # 5.29 / 1.07 / 0.56 / 0.16 dB (the per-region tracking before it: 4.62 dB, 97.5 %;
    # Algorithm 1 with the old fixed levels: 4.32 dB, 91 %, the MA regions -2.50 / -1.19 dB);
    # model error medians 0.31 / 0.28 / 0.10 / 0.33. One seed: tolerances of a few tenths of a
    # dB; no band may end worse than no control by > 0.5 dB.
    assert 4.5 <= m["attenuation_db"]["total"] <= m["bounds_db"]["structure"] + 0.1
    assert 0.97 <= m["fraction_of_structure_bound"] <= 1.0 + 1e-3
    per_band = m["attenuation_db"]["per_band"]
    assert per_band[0] >= 4.8 and per_band[1] >= 0.9
    assert per_band[2] >= -0.5 and per_band[3] >= -0.5
    for r, hi in zip(m["regions"], (0.36, 0.33, 0.15, 0.36), strict=True):
        assert r["model_error_median"] <= hi
    assert m["supervisor"]["events"] == sum(r["reverts"] for r in m["supervisor"]["regions"])
    for name in ("bank", "models", "controllers", "pes_spectra", "pes_trace", "coefficients"):
        png = out / f"{name}.png"
        assert png.exists() and png.stat().st_size > 10_000
    assert "PES reduction" in proc.stdout
