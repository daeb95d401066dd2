"""The delayless controller on the robustness study's drifting peak (7 kHz drifting to 7.7 kHz,
and 13 kHz, on the authors' models, Model.mat read from ../shared): with its default
supervision (band watch, probes, rechecks, PlantWatch) it never ends worse than no control, in
total or in any band; unwatched it does (measured 2026-12-18: -1.01 dB, band 1 -1.32 dB), so
the criterion can fail."""

from __future__ import annotations

from pathlib import Path

import pytest

from freqsep.application import robustness as rb
from freqsep.application.compare import compare
from freqsep.application.config import from_table

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def drift_config(model_mat):  # model_mat: fails loudly when ../shared lacks Model.mat
    table = rb.case_table("drift", "paper", 0, root=ROOT, overrides=rb.ROBUST_DEFAULT)
    return from_table(table, base=ROOT, source="<drift>")


def _delayless(cfg, **options):
    return compare(cfg, ["delayless"], options=options, figure=False)["algorithms"]["delayless"]


def test_the_supervised_default_never_ends_worse_than_no_control(drift_config):
    att = _delayless(drift_config)["attenuation_db"]
    assert att["total"] >= -0.05, att
    assert min(att["per_band"]) >= -0.5, att


def test_unwatched_it_ends_worse_than_no_control(drift_config):
    att = _delayless(drift_config, delayless_watch=False)["attenuation_db"]
    assert att["total"] < -0.5, att
