"""lti.plant_block: the block kind that the modal rule picks, and its numbers, on drive models."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.signal as sg

from freqsep import blocks, graphs
from freqsep.library import drives, lti

MODEL_MAT = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "aafc" / "Model.mat"
N = 3000


def _run_block(block, u: np.ndarray, fs: float) -> np.ndarray:
    g = graphs.Graph(fs=fs)
    g.add("u", blocks.ArraySource(u))
    g.add("H", block)
    g.add("y", blocks.Probe())
    g.chain("u", "H", "y")
    return g.compile().run(u.size)["y"]


def _impulse(n: int) -> np.ndarray:
    u = np.zeros(n)
    u[0] = 1.0
    return u


@pytest.fixture(scope="module")
def bench():
    return drives.benchmark()


@pytest.fixture(scope="module")
def mat():
    if not MODEL_MAT.is_file():
        pytest.fail(f"missing authors' data file {MODEL_MAT} (../shared beside the repository)")
    return drives.from_mat(MODEL_MAT)


@pytest.mark.parametrize(
    "key, kind, form",
    [
        ("R:vcm", blocks.IIR, "parallel"),  # 96 states, modal form accurate
        ("R:ma", blocks.IIR, "parallel"),
        ("P", blocks.StateSpace, None),  # 134 states: the 30-sample delay makes modal inaccurate
        ("S_D", blocks.StateSpace, None),  # 6 states: dense
    ],
)
def test_plant_block_kind_and_impulse_on_benchmark(bench, key, kind, form):
    m = bench.path(key)
    block = lti.plant_block(m, bench.fs)
    assert type(block) is kind and getattr(block, "form", None) == form
    h = _run_block(block, _impulse(N), bench.fs)
    h0 = m.simulate(_impulse(N))
    tol = 1e-8 if form == "parallel" else 1e-12
    np.testing.assert_allclose(h, h0, rtol=0, atol=tol * np.max(np.abs(h0)))


@pytest.mark.parametrize("key", ["P", "S_D", "R:vcm", "R:ma"])
def test_plant_block_of_a_transfer_function_is_lfilter(mat, key):
    m = mat.path(key)
    block = lti.plant_block(m, mat.fs)
    assert type(block) is blocks.IIR and block.form == "direct"
    h = _run_block(block, _impulse(N), mat.fs)
    ref = sg.lfilter(m.num, m.den, _impulse(N))
    np.testing.assert_allclose(h, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))


def test_plant_block_accepts_what_as_model_accepts_and_delegating_methods(bench):
    R = bench.R("vcm")
    b, a = [0.0, 0.2, 0.1], [1.0, -0.5, 0.06]
    assert lti.plant_block((b, a), 41_760.0).form == "direct"
    modal = R.to_modal_block()
    chosen = lti.plant_block(R, bench.fs)
    assert modal.params.keys() == chosen.params.keys()
    for k in modal.params:
        assert np.array_equal(modal.params[k], chosen.params[k])
    assert type(R.to_block()) is blocks.StateSpace  # the realisation as it is
    with pytest.raises(lti.LTIError, match="requested"):
        lti.plant_block(R, 2 * bench.fs)


def test_modal_rule_rejects_small_mimo_and_inaccurate_models(bench):
    assert lti.accurate_modal_sections(bench.S_D) is None  # 6 states
    assert lti.accurate_modal_sections(bench.loop.closed_loop) is None  # MIMO
    assert lti.accurate_modal_sections(bench.P) is None  # defective z = 0 of the delay
    rows, direct = lti.accurate_modal_sections(bench.R("vcm"))
    assert rows.shape[1] == 6 and np.all(rows[:, 0] == 0.0) and direct == 0.0
