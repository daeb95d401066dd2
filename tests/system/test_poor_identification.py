"""The identification check on a run (examples/paper.toml on the authors' models): under-modelled
regions (nA = nB = 1) are told apart from a well-modelled one by the online model error, which
agrees with the error against the true R, and are not adapted through.

Measured (seed 0, 2026-12-24): true in-band errors 0.98 / 1.00 / 0.27 / 0.95, online 0.98 /
1.00 / 0.29 / 0.95; with the check the run ends at -0.00 dB (region 2 alone adapts: +0.75 dB in
its band, band 3 -0.90 dB from its spill); without it (schedule.poor_model_error = 0) at
-21.2 dB, bands 0-1 18-22 dB worse than no control, and no supervisor reverted region 0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from freqsep.application.config import load_config
from freqsep.application.experiment import run_experiment
from freqsep.application.notes import strict_metrics

ROOT = Path(__file__).resolve().parents[2]
THRESHOLD = 0.8  # blocks.identification_check.POOR_MODEL_ERROR, the default


@pytest.fixture(scope="module")
def under_modelled(model_mat):
    cfg = load_config(
        ROOT / "examples" / "paper.toml",
        {"models.path": str(model_mat), "regions.n_a": 1, "regions.n_b": 1},
    )
    assert cfg.spec.schedule.poor_model_error == THRESHOLD
    return run_experiment(cfg).metrics


def test_online_model_error_agrees_with_the_true_one(under_modelled):
    m = under_modelled
    for r, s in zip(m["regions"], m["supervisor"]["regions"], strict=True):
        assert abs(s["model_error_online"] - r["model_error_median"]) < 0.1, (r, s)


def test_poor_regions_are_not_adapted_and_the_run_is_not_made_worse(under_modelled):
    m = under_modelled
    sup = m["supervisor"]["regions"]
    poor = [i for i, s in enumerate(sup) if s["poorly_identified"]]
    true_error = [r["model_error_median"] for r in m["regions"]]
    assert poor == [i for i, e in enumerate(true_error) if e > THRESHOLD] == [0, 1, 3]
    for i in poor:
        assert np.all(np.asarray(m["regions"][i]["theta_q"]) == 0.0)
    assert np.any(np.asarray(m["regions"][2]["theta_q"]) != 0.0)
    assert m["attenuation_db"]["per_band"][2] > 0.3
    assert m["attenuation_db"]["total"] > -0.1
    # the spill of region 2 into its neighbour's band stays within the supervisors' 1 dB
    assert min(m["attenuation_db"]["per_band"]) > -1.5


def test_metrics_notes_say_which_regions_and_what_to_change(under_modelled):
    notes = strict_metrics(under_modelled)["notes"]
    for i in (0, 1, 3):
        (line,) = [n for n in notes if n.startswith(f"Region {i} was poorly identified")]
        assert "regions.excitation" in line and "regions.n_a" in line
    assert not [n for n in notes if n.startswith("Region 2 was poorly")]
    # a W_i left at zero for that reason is explained as such
    assert any("region 1 was poorly identified, so not adapted" in n for n in notes)
