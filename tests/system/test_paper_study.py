"""The paper's study (examples/paper.toml) on the authors' models, measured like `freqsep run`."""

from pathlib import Path

import numpy as np
import pytest

from freqsep.application.config import load_config
from freqsep.application.experiment import run_experiment

ROOT = Path(__file__).resolve().parents[2]
NOTES_STRUCTURE_BOUND_DB = (5.3, 5.4)  # shared/NOTES.md, Creusere-Mitra bank, 3 seeds


def paper(mat, seed: int, **overrides):
    cfg = load_config(
        ROOT / "examples" / "paper.toml", {"models.path": str(mat), "seed": seed, **overrides}
    )
    return run_experiment(cfg)


@pytest.fixture(scope="module")
def seed0(model_mat):
    return paper(model_mat, 0)


# Measured on seeds 0-4 (README, 2026-12-16): total 4.63-4.70 dB, 85.5-85.8 % of the structure
# bound; bands 4.51-4.61 / 5.02-5.14 / 0.03-0.30 / 1.27-1.65 dB; model error medians
# 0.206-0.209 / 0.376-0.388 / 0.154-0.164 / 0.060-0.068. The tolerances below are the spread
# over those seeds plus about as much again, so a seed not measured passes and a change that
# costs a tenth of a dB anywhere fails.
TOTAL_DB = (4.55, 4.80)
FRACTION_OF_BOUND = (0.83, 0.89)
BAND_DB = [(4.40, 4.75), (4.90, 5.25), (-0.15, 0.45), (1.10, 1.80)]
MODEL_ERROR = [(0.19, 0.23), (0.35, 0.41), (0.14, 0.18), (0.05, 0.08)]


def check_paper_figures(m):
    lo, hi = TOTAL_DB
    assert lo <= m["attenuation_db"]["total"] <= hi
    lo, hi = FRACTION_OF_BOUND
    assert lo <= m["fraction_of_structure_bound"] <= hi
    for band, (lo, hi) in zip(m["attenuation_db"]["per_band"], BAND_DB, strict=True):
        assert lo <= band <= hi, m["attenuation_db"]["per_band"]
    for r, (lo, hi) in zip(m["regions"], MODEL_ERROR, strict=True):
        assert lo <= r["model_error_median"] <= hi, [x["model_error_median"] for x in m["regions"]]
    # the identification check: every region's model good enough to adapt through, and its
    # online error (against the cross-correlation model G_i) close to the one against the true R
    for r, s in zip(m["regions"], m["supervisor"]["regions"], strict=True):
        assert not s["poorly_identified"]
        assert abs(s["model_error_online"] - r["model_error_median"]) < 0.1, (r, s)


def test_schedule_completes_and_reaches_the_measured_figures(seed0):
    m = seed0.metrics
    assert m["schedule"]["done_at"] > 0
    assert m["samples"] - m["schedule"]["done_at"] >= 300_000, "too short an evaluation window"
    check_paper_figures(m)


def test_structure_bound_matches_the_notes(seed0):
    lo, hi = NOTES_STRUCTURE_BOUND_DB
    assert lo - 0.5 <= seed0.metrics["bounds_db"]["structure"] <= hi + 0.5
    # and the adaptive loop cannot beat the bound by more than estimation noise
    assert seed0.metrics["attenuation_db"]["total"] <= seed0.metrics["bounds_db"]["structure"] + 0.3


def test_metrics_have_the_documented_schema(seed0):
    m = seed0.metrics
    for key in ("attenuation_db", "bounds_db", "regions", "samples", "samples_per_second"):
        assert key in m
    assert len(m["attenuation_db"]["per_band"]) == 4
    assert set(m["bounds_db"]) >= {"structure", "fullband_causal"}
    from freqsep.application.experiment import METRICS_SCHEMA

    assert set(m) >= set(METRICS_SCHEMA)
    for r in m["regions"]:
        assert set(r) == set(METRICS_SCHEMA["regions"][0])
    assert [r["actuator"] for r in m["regions"]] == ["vcm", "vcm", "ma", "ma"]


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_no_divergence_over_more_than_two_million_samples(model_mat, seed):
    res = paper(model_mat, seed)
    done = res.metrics["schedule"]["done_at"]
    assert done > 0
    assert res.metrics["schedule"]["evaluated_from"] == done
    peak = res.metrics["pes_peak"]
    assert np.isfinite(peak["with"]) and peak["with"] < 1.5 * peak["without"]
    check_paper_figures(res.metrics)


def test_joint_phase_reaches_the_structure_optimum(model_mat):
    """examples/paper_joint.toml: Algorithm 1 followed by the joint phase.

    Measured over seeds 0-4 (2026-12-14): 99.8-100 % of the structure bound; W_0 within
    0.5 dB / 2.1 deg and W_1 within 2.6 dB / 22.5 deg of W_i* over the inner half of their bands.
    """
    cfg = load_config(ROOT / "examples" / "paper_joint.toml", {"models.path": str(model_mat)})
    m = run_experiment(cfg).metrics
    bound = m["bounds_db"]["structure"]
    # without the joint phase the same run is 0.78 dB short (85 %): 97 % tells them apart
    assert m["attenuation_db"]["total"] >= 0.97 * bound
    w0, w1 = m["regions"][0], m["regions"][1]
    assert w0["controller_gain_error_db_max"] <= 3.0
    assert w0["controller_phase_error_deg_max"] <= 30.0
    assert w1["controller_gain_error_db_max"] <= 3.0
    assert w1["controller_phase_error_deg_max"] <= 30.0
