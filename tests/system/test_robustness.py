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

import numpy as np
import pytest
from scipy import signal

from freqsep.application import robustness as rb
from freqsep.application.api import run
from freqsep.application.builder import region_filters
from freqsep.application.config import from_table
from freqsep.library import lti

ROOT = Path(__file__).resolve().parents[2]
ROBUST = rb.ROBUST_DEFAULT

CASES = [
    ("fan", "paper"),
    ("broadband", "paper"),
    ("boundary", "paper"),
    ("level0.1", "paper"),
    ("level10", "paper"),
    ("drift", "paper"),
    ("apart", "paper"),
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


def test_a_region_without_vibration_filters_through_its_actuators_pooled_model():
    """The "apart" case leaves region 1 (the VCM's upper region, 5.2-10.4 kHz) without
    vibration, so its automatic excitation is tiny. A model of R from region 1's own
    identification alone was noise (about 2 times the true R off in band, noise ratio 7.6),
    and on this seed the joint FxRLS through it drove region 1's taps to 18 times their
    optimum and the run ended at -0.09 dB against a bound of 4.41. The actuator's model,
    pooled over regions 0 and 1, is close to the true R in region 1's band, its check finds it
    significant, and the run meets its targets."""
    table = rb.case_table("apart", "paper", 6, root=ROOT, overrides=ROBUST)
    cfg = from_table(table, base=ROOT / "examples", source="<test apart>")
    res = run(cfg, save_signals=True)
    r = rb.judge("apart", "paper", 6, cfg.spec, res.signals, res.metrics)
    assert r.failures() == [], rb.row(r)
    spec = cfg.spec
    _, edges = region_filters(spec)
    act = spec.actuator_names[spec.region_actuator_index()[1]]
    state = res.experiment.simulation.state(f"xcorr:{act}")
    g = state["c"] / state["sww"][0]
    lo, hi = edges[1]
    f = np.linspace(lo, hi, 64)
    _, G = signal.freqz(g, [1.0], f, fs=spec.fs)
    R = np.asarray(lti.as_model(spec.actuators[act], spec.fs).freqresp(f)).ravel()
    assert np.median(np.abs(G - R) / np.abs(R)) < 0.2
    regions = res.metrics["supervisor"]["regions"]
    assert all(x["model_significant"] for x in regions)
    assert all(x["model_noise_ratio"] < 1.0 for x in regions)


@pytest.mark.parametrize("case", [*rb.CASES, *rb.HELD_OUT])
def test_every_case_is_a_valid_config_on_both_drives(case):
    """The study's cases and the held-out ones (``study.py --held-out``) give configs that check,
    with the vibration components their description names; the drifting ones are judged on
    the last quarter."""
    for drive in rb.DRIVES:
        table = rb.case_table(case, drive, 5, root=ROOT, overrides=ROBUST)
        cfg = from_table(table, base=ROOT / "examples", source=f"<{case} {drive}>")
        comps = table["vibration"]["components"]
        assert comps and cfg.spec.seed == 5
        drifting = any(c["type"] == "drift" for c in comps)
        assert drifting == (case in rb.DRIFTING)
    assert not set(rb.CASES) & set(rb.HELD_OUT)
