"""Probe: records, decimation across runs, widths, debug mode."""

from __future__ import annotations

import numpy as np
import pytest

from freqsep import blocks, graphs


def _probe_graph(x: np.ndarray, decimation: int) -> graphs.Graph:
    g = graphs.Graph(fs=1000.0)
    g.add("x", blocks.ArraySource(x))
    g.add("p", blocks.Probe(decimation))
    g.add("full", blocks.Probe())
    g.connect("x", "p")
    g.connect("x", "full")
    return g


@pytest.mark.parametrize("shape", [(40,), (40, 3)], ids=["scalar", "vector"])
@pytest.mark.parametrize("debug", [False, True], ids=["jit", "debug"])
def test_probe_decimation_across_uneven_runs(shape, debug):
    x = np.random.default_rng(0).standard_normal(shape)
    sim = _probe_graph(x, 3).compile(debug=debug)
    recs = [sim.run(m) for m in (5, 7, 1, 2, 25)]
    dec = np.concatenate([r["p"] for r in recs])
    full = np.concatenate([r["full"] for r in recs])
    assert np.array_equal(dec, x[::3])  # samples k with k % 3 == 0
    assert np.array_equal(full, x)
    assert [r["p"].shape[0] for r in recs] == [2, 2, 1, 0, 9]
    sim.reset()
    assert np.array_equal(sim.run(40)["p"], x[::3])


def test_probe_takes_its_width_from_the_driving_port():
    x = np.random.default_rng(1).standard_normal((10, 4))
    rec = _probe_graph(x, 1).compile().run(10)
    assert rec["p"].shape == (10, 4)
    assert blocks.Probe().inputs[0].width is None  # inferred from the driver
    assert not blocks.Probe().inputs[0].feedthrough


def test_run_of_zero_samples_records_nothing():
    sim = _probe_graph(np.arange(6.0), 2).compile()
    rec = sim.run(0)
    assert rec["p"].shape == (0,) and rec["full"].shape == (0,)
    assert np.array_equal(sim.run(6)["p"], [0.0, 2.0, 4.0])


@pytest.mark.parametrize("bad", [0, -2, 1.5, "3"])
def test_probe_decimation_must_be_a_positive_whole_number(bad):
    with pytest.raises(blocks.BlockError) as info:
        blocks.Probe(bad)
    assert "Probe" in str(info.value) and "'decimation'" in str(info.value)
