"""AutoExcitation (blocks/autolevel.py): the excitation level that puts the excitation's in-band
PES a given ratio above the vibration's, measured in the listening phase."""

from __future__ import annotations

import numpy as np
import pytest

from freqsep import blocks, graphs

LISTEN, EVERY, SETTLE = 4_000, 2_000, 40_000


def _loop(auto, n, gain, sigma, gate, region=0.0, seed=0):
    """Two bands: e_0 = d_0 + gain u (u = level w, w unit white), e_1 = d_1 (no excitation);
    d_i white of std sigma_i."""
    rng = np.random.default_rng(seed)
    g = graphs.Graph(fs=1.0)
    g.add("gate", blocks.ArraySource(gate))
    g.add("region", blocks.Constant(region))
    g.add("auto", auto)
    g.add("exc", blocks.Excitation(seed=seed + 1))
    g.add("band", blocks.Constant(0.0))
    g.add("g", blocks.Gain(gain))
    g.add("d0", blocks.ArraySource(sigma[0] * rng.standard_normal(n)))
    g.add("d1", blocks.ArraySource(sigma[1] * rng.standard_normal(n)))
    g.add("e0", blocks.Sum("++"))
    g.add("mux", blocks.Mux([1, 1]))
    g.connect("gate", "auto.gate")
    g.connect("region", "auto.region")
    g.connect("auto", "exc.level")
    g.connect("band", "exc.band")
    g.chain("exc.out", "g", "e0.in1")
    g.connect("d0", "e0.in0")
    g.connect("e0", "mux.in0")
    g.connect("d1", "mux.in1")
    g.connect("mux", "auto.e")
    g.add("lv", blocks.Probe())
    g.connect("auto", "lv")
    sim = g.compile()
    out = sim.run(n)
    return out["lv"], sim.state("auto")


def _auto(**kw):
    args = {"ratio_db": 10.0, "listen": LISTEN, "settle": SETTLE, "every": EVERY}
    return blocks.AutoExcitation([True, False], 0.01, **{**args, **kw})


@pytest.mark.parametrize(("gain", "sigma"), [(3.0, 2.0), (0.05, 0.5), (40.0, 1e-3)])
def test_level_settles_where_the_excitation_is_ratio_above_the_vibration(gain, sigma):
    """Closed form: gain^2 level^2 = ratio sigma^2, level = sqrt(10) sigma / gain (to the
    estimation noise of 2,000-sample power estimates)."""
    n = LISTEN + SETTLE + 5_000
    gate = np.r_[np.zeros(LISTEN), np.ones(n - LISTEN)]
    lv, st = _loop(_auto(), n, gain, (sigma, 7.0), gate)
    assert np.all(lv[:LISTEN] == 0.0)
    assert st["base"][0] == pytest.approx(sigma**2, rel=0.1)
    target = np.sqrt(10.0) * sigma / gain
    assert lv[-1] == pytest.approx(target, rel=0.1)
    assert np.all(lv[LISTEN + SETTLE + 1 :] == lv[-1])  # held after `settle` samples
    assert st["level"][1] == 0.01  # region 1 is not this actuator's: never touched


def test_level_stays_within_the_actuator_limit_and_passes_other_regions_gate():
    n = LISTEN + SETTLE
    gate = np.r_[np.zeros(LISTEN), np.ones(n - LISTEN)]
    lv, _ = _loop(_auto(limit=0.05), n, 0.01, (1.0, 1.0), gate)
    assert lv.max() == pytest.approx(0.05)
    lv, _ = _loop(_auto(), n, 1.0, (1.0, 1.0), 2.5 * gate, region=1.0)
    assert np.all(lv == 2.5 * gate)  # region 1 has an explicit level: passed through


def test_auto_excitation_contract(check_contract):
    n = 400
    rng = np.random.default_rng(3)
    gate = np.r_[np.zeros(100), np.ones(300)]
    check_contract(
        lambda: blocks.AutoExcitation([True, True, False], 0.5, listen=100, settle=200, every=20),
        {"gate": gate, "region": np.ones(n), "e": rng.standard_normal((n, 3))},
        perturb={"gate": np.r_[gate[:200], np.zeros(200)]},
        later_effect={"gate": 0, "region": 0, "e": None},  # e acts at the next adjustment only
    )


def test_parameters_are_checked():
    with pytest.raises(blocks.BlockError, match="start"):
        blocks.AutoExcitation([True], 0.0)
    with pytest.raises(blocks.BlockError, match="settle"):
        blocks.AutoExcitation([True], 1.0, settle=10, every=100)
    with pytest.raises(blocks.BlockError, match="max_step"):
        blocks.AutoExcitation([True], 1.0, max_step=1.0)
