"""The SISO (VCM only, 2 regions) and 8-region configurations run and reduce the PES."""

from pathlib import Path

import numpy as np
import pytest

from freqsep.application.config import load_config
from freqsep.application.experiment import run_experiment

ROOT = Path(__file__).resolve().parents[2]
# fraction of the structure bound reached, measured 2026-12-16 (seed 0): siso_vcm 1.65 of
# 3.39 dB (49 %), eight_regions 5.37 of 7.10 dB (76 %); one seed, so a margin of ~10 points
FRACTION = {"siso_vcm": 0.40, "eight_regions": 0.66}


@pytest.mark.parametrize(
    "name, n_regions, actuators",
    [("siso_vcm", 2, {"vcm"}), ("eight_regions", 8, {"vcm", "ma"})],
)
def test_example_config_runs(model_mat, name, n_regions, actuators):
    cfg = load_config(ROOT / "examples" / f"{name}.toml", {"models.path": str(model_mat)})
    res = run_experiment(cfg)
    m = res.metrics
    assert len(m["regions"]) == n_regions
    assert {r["actuator"] for r in m["regions"]} == actuators
    assert m["schedule"]["done_at"] > 0
    assert np.isfinite(res.metrics["pes_peak"]["with"])
    assert FRACTION[name] * m["bounds_db"]["structure"] <= m["attenuation_db"]["total"]
    assert m["attenuation_db"]["total"] <= m["bounds_db"]["structure"] + 0.2
