"""The robustness test set (freqsep.application.robustness, examples/robustness/study.py): the
robust default (the joint tracking, automatic excitation, supervisors) on vibration the configs
were not tuned on, seed 0, judged from the saved signals against an independent least-squares
optimum. The whole study (both drives, 5 seeds) is ``python examples/robustness/study.py``.

Every case must meet every target of the robustness issue: no stop, no judged band below its
floor, 80 % of the structure bound (stationary) or 70 % of the last quarter's bound on that
quarter (drifting).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from freqsep.application import robustness as rb

ROOT = Path(__file__).resolve().parents[2]
ROBUST = rb.ROBUST_DEFAULT

CASES = [
    ("fan", "paper"),
    ("broadband", "paper"),
    ("boundary", "paper"),
    ("level0.1", "paper"),
    ("level10", "paper"),
    ("drift", "paper"),
    ("fan", "builtin"),
    ("boundary", "builtin"),
    ("drift", "builtin"),
]


@pytest.fixture(scope="module", autouse=True)
def _paper_models():
    path = ROOT / rb.PAPER_MODELS
    assert path.is_file(), f"the authors' Model.mat is missing at {path} (../shared/data/aafc)"


@pytest.mark.parametrize(("case", "drive"), CASES)
def test_robust_default_on_the_test_set(case, drive):
    r = rb.run_case(case, drive, 0, root=ROOT, overrides=ROBUST)
    assert r.stopped is None, r.stopped
    assert all(map(lambda x: x == x, r.per_band_db))  # finite figures (no NaN)
    assert r.worst_band_margin_db >= 0.0, rb.row(r)
    target = rb.DRIFT_FRACTION if r.drifting else rb.STATIONARY_FRACTION
    assert r.fraction >= target, rb.row(r)


def test_the_judge_fails_a_run_worse_than_no_control():
    """The criteria can fail: a band 1 dB worse than no control where the optimum gains there,
    and a run at 50 % of its bound."""
    r = rb.CaseResult("fan", "paper", 0, total_db=1.0, bound_db=2.0)
    r.per_band_db, r.optimum_band_db, r.band_share = [-1.0, 3.0], [0.5, 3.2], [0.3, 0.7]
    fails = r.failures()
    assert any("below its floor" in f for f in fails) and any("50 %" in f for f in fails)
    r.per_band_db = [-0.4, 3.0]
    r.total_db = 1.7
    assert r.failures() == []
    r.per_band_db, r.optimum_band_db = [-1.4, 3.0], [-1.0, 3.2]  # the optimum loses there too
    assert r.failures() == []
    r.per_band_db = [-1.6, 3.0]
    assert r.failures() != []
