"""The optional joint phase on the paper's models reaches the structure's least-squares bound."""

from pathlib import Path

import pytest

from freqsep.application.config import load_config
from freqsep.application.experiment import run_experiment

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / ".." / "shared" / "data" / "aafc" / "Model.mat"


def test_joint_phase_reaches_the_structure_bound():
    if not MODEL.exists():
        pytest.fail(f"missing {MODEL}: this test needs the authors' Model.mat", pytrace=False)
    overrides = {
        "models.path": str(MODEL),
        "samples": 800_000,
        "schedule.warmup": 50_000,
        "schedule.min_dwell": 30_000,
        "schedule.max_dwell": 30_000,
        "schedule.joint_dwell": 400_000,
        "schedule.reference_taps": 128,
        "schedule.p0_joint": 100.0,
    }
    res = run_experiment(load_config(ROOT / "examples" / "paper.toml", overrides=overrides))
    m = res.metrics
    # the joint phase ran to its end and the evaluation starts after it
    assert res.events.shape == (5, 2)
    assert res.events[4, 1] - res.events[4, 0] == 400_000
    assert m["schedule"]["evaluated_from"] == res.events[4, 1]
    bound = m["bounds_db"]["structure"]
    # measured 2026-12-16: 5.48 dB against a 5.40 dB bound (101 %); the same short schedule
    # without the joint phase ends at 3.56 dB (66 %)
    assert 0.95 * bound <= m["attenuation_db"]["total"] <= bound + 0.2
    w0 = m["regions"][0]
    assert w0["controller_gain_error_db_max"] < 1.0
    assert w0["controller_phase_error_deg_max"] < 8.0
