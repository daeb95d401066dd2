"""``freqsep.application.compare``: FREQ_SEPA and the full-band baselines on one draw of the
built-in drive's signals (no model file needed).

One comparison of all five algorithms (60,000 samples, module fixture; FREQ_SEPA with two
regions, one per actuator, which compiles in about half the time of the built-in four) feeds
most tests; the helpers are checked on synthetic curves against values computed by hand.
"""

from __future__ import annotations

import importlib
import json
import math

import numpy as np
import pytest

from freqsep.application.builder import region_filters
from freqsep.application.compare import (
    ALGORITHMS,
    CONVERGE_WINDOW,
    CompareError,
    compare,
    converge_samples,
    fullband_parameters,
    load_compare_config,
    running_attenuation_db,
)
from freqsep.application.config import ConfigError
from freqsep.application.delayless import band_basis

SAMPLES = 60_000
OVERRIDES = {"regions.count": 2, "regions.actuator": ["vcm", "ma"]}
KEYS = {"attenuation_db", "bounds_db", "ns_per_sample", "adapted_parameters", "converge_samples"}
BOUND_KEYS = {"structure", "fullband_causal_16", "fullband_causal_64"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    result = compare(None, algorithms=ALGORITHMS, out=out, samples=SAMPLES, overrides=OVERRIDES)
    cfg, _ = load_compare_config(None, {"samples": SAMPLES, **OVERRIDES})
    return result, out, cfg


def test_json_has_exactly_the_documented_keys(run):
    result, out, cfg = run
    written = json.loads((out / "compare.json").read_text())
    assert written == result
    assert set(written) == {"algorithms"}
    assert list(written["algorithms"]) == list(ALGORITHMS)
    n_bands = len(cfg.spec.regions)
    for name, row in written["algorithms"].items():
        assert set(row) == KEYS, name
        assert set(row["attenuation_db"]) == {"total", "per_band"}
        assert set(row["bounds_db"]) == BOUND_KEYS
        assert isinstance(row["adapted_parameters"], int)
        assert isinstance(row["converge_samples"], int)
        assert len(row["attenuation_db"]["per_band"]) == n_bands
        values = [row["attenuation_db"]["total"], *row["attenuation_db"]["per_band"]]
        values += [*row["bounds_db"].values(), row["ns_per_sample"]]
        assert all(isinstance(v, float) and math.isfinite(v) for v in values), name
        assert row["ns_per_sample"] > 0
        assert min(CONVERGE_WINDOW, SAMPLES) - 1 <= row["converge_samples"] < SAMPLES
    assert (out / "compare.png").stat().st_size > 10_000


def test_bounds_are_the_same_for_every_algorithm_and_ordered(run):
    rows = run[0]["algorithms"]
    first = rows["freqsep"]["bounds_db"]
    for name, row in rows.items():
        assert row["bounds_db"] == first, name
    assert first["fullband_causal_64"] >= first["fullband_causal_16"] - 1e-9
    assert first["structure"] > 0 and first["fullband_causal_64"] > 0


def test_oracle_fxrls_reaches_its_64_tap_bound(run):
    """FxRLS through the true paths (64 taps per actuator) ends, over the last quarter of the
    run, within 1 dB of the least-squares optimum of the same structure on that window."""
    row = run[0]["algorithms"]["fxrls_oracle"]
    bound = row["bounds_db"]["fullband_causal_64"]
    assert abs(row["attenuation_db"]["total"] - bound) < 1.0, (row, bound)


def test_adapted_parameters_follow_the_formula(run):
    result, _, cfg = run
    rows = result["algorithms"]
    spec = cfg.spec
    n_act = len(spec.actuator_names)
    # the identifiers and W_i, and the joint tracking's cross-correlation FIR models G_i
    assert spec.schedule.joint_tracking
    assert (
        rows["freqsep"]["adapted_parameters"]
        == sum(r.n_a + r.n_b + r.n_m + r.n_q for r in spec.regions)
        + len(spec.regions) * spec.schedule.reference_taps
    )
    assert rows["fxrls_oracle"]["adapted_parameters"] == n_act * 64
    # the identifiers', and each region part's band-basis coefficients (RLS)
    filters = region_filters(spec)[0]
    assert rows["delayless"]["adapted_parameters"] == sum(
        r.n_a + r.n_b + r.n_m + band_basis(filters, i, 64).shape[1]
        for i, r in enumerate(spec.regions)
    )
    for name in ("fxrls", "fxlms"):  # 64 controller taps + 64 model taps, the first fixed at 0
        assert rows[name]["adapted_parameters"] == n_act * 64 + n_act * (64 - 1)
    assert fullband_parameters("fxrls", 3, n_taps=8, model_taps=10, model_delay=2) == 24 + 24


def test_converge_samples_of_a_hand_made_curve():
    samples = np.arange(8) + 99
    curve = np.array([0.0, 5.0, 9.0, 10.5, 9.2, 10.1, 9.9, 10.0])
    # final 10.0; |r - 10| > 1 only at indices 0 and 1, so it converged at index 2
    assert converge_samples(samples, curve) == 101
    late = np.array([0.0, 9.5, 10.0, 11.5, 10.2, 10.0, 9.9, 10.0])  # leaves at index 3
    assert converge_samples(samples, late) == 103
    assert converge_samples(samples, np.full(8, 3.0)) == 99
    assert converge_samples(samples, np.array([1, 2, np.nan, 3, 3, 3, 3, 3.0])) == 102


def test_running_attenuation_and_convergence_of_a_step_by_hand():
    """d = 1, e = 1 before sample m and 1/2 from m on: with j = k - m + 1 samples of the
    window after the step, r(k) = 10 log10(W / (W - 3 j / 4)); the final value is
    10 log10(4) and the curve stays within 1 dB of it from the first j with
    W / (W - 3 j / 4) >= 10^((10 log10(4) - 1) / 10)."""
    W, m, n = 100, 500, 1000
    d = np.ones(n)
    e = np.where(np.arange(n) < m, 1.0, 0.5)
    k, r = running_attenuation_db(d, e, window=W)
    assert k[0] == W - 1 and k[-1] == n - 1
    brute = [
        10 * np.log10(np.sum(d[i - W + 1 : i + 1] ** 2) / np.sum(e[i - W + 1 : i + 1] ** 2))
        for i in range(W - 1, n)
    ]
    np.testing.assert_allclose(r, brute, rtol=0, atol=1e-9)
    target = 10 ** ((10 * np.log10(4.0) - 1.0) / 10)
    j = next(j for j in range(W + 1) if W / (W - 0.75 * j) >= target)
    assert converge_samples(k, r) == m + j - 1


def test_option_and_name_mistakes_are_config_errors_naming_the_key():
    with pytest.raises(
        CompareError, match="unknown algorithm 'fxrls_magic'.*freqsep, fxrls_oracle"
    ):
        compare(None, algorithms="freqsep,fxrls_magic", samples=30_000)
    with pytest.raises(ConfigError, match="compare.n_tapz"):
        load_compare_config(None, {"compare.n_tapz": 3})
    with pytest.raises(ConfigError, match="compare.model_mu"):
        load_compare_config(None, {"compare.model_mu": 2.5})
    with pytest.raises(ConfigError, match="compare.n_taps"):
        load_compare_config(None, {"compare.n_taps": 1.5})
    with pytest.raises(ConfigError, match="compare.delayless_update must be one of 'rls', 'nlms'"):
        load_compare_config(None, {"compare.delayless_update": "lms"})
    with pytest.raises(ConfigError, match="compare.delayless_lam must be in \\(0, 1\\]"):
        load_compare_config(None, {"compare.delayless_lam": 1.5})
    with pytest.raises(ConfigError, match="compare.delayless_every"):
        load_compare_config(None, {"compare.delayless_every": 0})
    _, dl = load_compare_config(
        None, {"compare.delayless_update": "nlms", "compare.delayless_mu": 0.01}
    )
    assert (dl["delayless_update"], dl["delayless_mu"]) == ("nlms", 0.01)
    cfg, opts = load_compare_config(None, {"compare.excitation": {"vcm": 0.5, "ma": 0.2}})
    assert opts["excitation"] == {"vcm": 0.5, "ma": 0.2}


def test_repeats_time_the_same_runs_again_without_changing_a_result(run):
    """``repeats``: ns_per_sample is the median of the timed runs; every other figure is the
    first run's (the fixture's rows, equal to the last bit)."""
    said = []
    rows = compare(
        None,
        algorithms="freqsep,delayless",
        samples=SAMPLES,
        overrides={**OVERRIDES, "compare.repeats": 2},  # the [compare] table's key
        say=said.append,
    )["algorithms"]
    assert "timing: 1 more runs of each algorithm, interleaved ..." in said
    assert sum(line.startswith("  freqsep: ") for line in said) == 1
    for name, row in rows.items():
        first = run[0]["algorithms"][name]
        assert {k: v for k, v in row.items() if k != "ns_per_sample"} == {
            k: v for k, v in first.items() if k != "ns_per_sample"
        }, name
        assert row["ns_per_sample"] > 0
    with pytest.raises(ConfigError, match="repeats must be a whole number >= 1, got 0"):
        compare(None, algorithms="fxlms", samples=30_000, repeats=0)
    with pytest.raises(ConfigError, match="compare.repeats"):
        load_compare_config(None, {"compare.repeats": 0})


def test_repeat_rounds_alternate_their_order_and_rerun_from_the_start():
    cm = importlib.import_module("freqsep.application.compare")  # the package exports the function
    calls = []

    class Sim:
        def __init__(self, name):
            self.name = name

        def reset(self):
            calls.append(("reset", self.name))

        def run(self, n, inputs=None):
            calls.append(("run", self.name, n, inputs))

    sims = {"x": (Sim("x"), None), "y": (Sim("y"), {"a": 1})}
    ns = cm._repeat_timings(sims, ["x", "y"], 7, 3)
    assert [c[1] for c in calls if c[0] == "run"] == ["x", "y", "y", "x", "x", "y"]
    assert calls[:2] == [("reset", "x"), ("run", "x", 7, None)]
    assert ("run", "y", 7, {"a": 1}) in calls
    assert {k: len(v) for k, v in ns.items()} == {"x": 3, "y": 3}
