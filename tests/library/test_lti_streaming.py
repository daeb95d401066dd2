"""Streaming simulators (lti.simulator / simulate(method="auto")): chunked = whole, and accuracy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as sg

from freqsep.library import drives, lti

FS = 41_760.0


def _chunks(u: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    """``u`` cut at random points, with empty and one-sample chunks among them."""
    cuts = np.sort(rng.integers(0, u.shape[0], 12))
    cuts = np.concatenate([[0, 0, 1], cuts, [cuts[-1], u.shape[0]]])
    return [u[a:b] for a, b in zip(cuts[:-1], cuts[1:], strict=True)]


def _assert_chunked_equals_whole(model, u, method="auto"):
    rng = np.random.default_rng(0)
    whole = model.simulator(method).process(u)
    sim = model.simulator(method)
    parts = np.concatenate([sim.process(c) for c in _chunks(u, rng)])
    scale = np.sqrt(np.mean(whole**2))
    np.testing.assert_allclose(parts, whole, rtol=0, atol=1e-12 * scale)
    sim.reset()
    np.testing.assert_allclose(sim.process(u), whole, rtol=0, atol=1e-12 * scale)
    return whole


@pytest.fixture(scope="module")
def bench():
    return drives.benchmark()


# ----------------------------------------------------------------------- filters (TF, SOS)


@pytest.mark.parametrize(
    "b, a",
    [
        ([0.0, 0.0, 0.3, -0.2], [1.0, -0.9, 0.2]),  # two leading zeros, num longer than den
        ([0.0, 0.5], [1.0, -1.2, 0.5, -0.1]),  # b0 = 0, num shorter than den
        ([0.0, 0.0, 1.0], [1.0]),  # pure delay (FIR)
        ([2.0], [1.0]),  # pure gain: no state at all
    ],
)
def test_tf_simulator_is_lfilter_with_state(b, a):
    tf = lti.DiscreteTF(b, a, FS)
    sim = tf.simulator()
    assert sim.form == "lfilter"
    imp = np.zeros(64)
    imp[0] = 1.0
    np.testing.assert_allclose(sim.process(imp), sg.lfilter(b, a, imp), rtol=0, atol=1e-15)
    u = np.random.default_rng(1).standard_normal(5000)
    np.testing.assert_allclose(
        _assert_chunked_equals_whole(tf, u), sg.lfilter(b, a, u), rtol=0, atol=1e-13
    )


def test_sos_simulator_is_sosfilt_with_state():
    sos = sg.butter(6, [1000, 5000], btype="bandpass", fs=FS, output="sos")
    m = lti.DiscreteSOS(sos, FS)
    u = np.random.default_rng(2).standard_normal(5000)
    assert m.simulator().form == "sosfilt"
    np.testing.assert_allclose(_assert_chunked_equals_whole(m, u), sg.sosfilt(sos, u), atol=1e-13)


# ------------------------------------------------------------------------------ state space


def test_dense_simulator_chunks_are_bit_identical_to_simulate(bench):
    for m in (bench.S_D, bench.loop.closed_loop):
        U = np.random.default_rng(3).standard_normal((3000, m.n_inputs))
        U = U[:, 0] if m.n_inputs == 1 else U
        ref = m.simulate(U)
        sim = m.simulator("dense")
        got = np.concatenate([sim.process(c) for c in _chunks(U, np.random.default_rng(4))])
        assert np.array_equal(got, ref)
        assert np.array_equal(m.simulate(U, method="dense"), ref)


def test_auto_forms_on_the_benchmark_drive(bench):
    assert bench.R("vcm").simulator().form == "modal"
    assert bench.S_D.simulator().form == "dense"  # 6 states
    assert bench.loop.closed_loop.simulator().form == "dense"  # MIMO
    # P = series(delay, fan-out, loop): modal of the whole is inaccurate (defective z = 0),
    # factor by factor it is fast
    assert bench.P.simulator().describe() == "series(lfilter, dense, columns(modal, modal))"


@pytest.mark.parametrize("key", ["P", "R:vcm", "R:ma"])
def test_auto_is_accurate_and_streams(bench, key):
    m = bench.path(key)
    u = np.random.default_rng(5).standard_normal(20_000)
    dense = m.simulate(u)
    fast = _assert_chunked_equals_whole(m, u)
    assert np.max(np.abs(fast - dense)) <= 1e-7 * np.sqrt(np.mean(dense**2))
    np.testing.assert_array_equal(m.simulate(u, method="auto"), fast)


def test_modal_simulator_on_a_modal_plant():
    # flexible modes only (a rigid body's poles at z = 1 never decay)
    modes = [(f, 0.02, (-1.0) ** i) for i, f in enumerate(range(2000, 12000, 2000))]
    d = lti.modal(modes, gain=1e7).c2d(FS)
    dense = lti.DiscreteStateSpace(d.A, d.B, d.C, d.D, FS)  # hide block structure
    assert dense.simulator().form == "modal"
    u = np.random.default_rng(6).standard_normal(5000)
    ref = d.simulate(u)
    np.testing.assert_allclose(dense.simulate(u, method="auto"), ref, atol=1e-9 * np.abs(ref).max())


def test_miso_by_columns_and_parallel_composition(bench):
    to_e = bench.loop.closed_loop.select(0, [1, 4])  # e from d_head and df: 96 states, 2 inputs
    sim = to_e.simulator()
    assert sim.describe() == "columns(modal, modal)"
    U = np.random.default_rng(7).standard_normal((4000, 2))
    ref = to_e.simulate(U)
    np.testing.assert_allclose(sim.process(U)[:, 0], ref[:, 0], atol=1e-8 * np.abs(ref).max())
    both = lti.parallel(bench.P, bench.R("ma"))  # the whole has P's defective z = 0
    p_form = "series(lfilter, dense, columns(modal, modal))"
    assert both.simulator().describe() == f"parallel({p_form}, modal)"
    u = U[:, 0]
    ref = both.simulate(u)
    np.testing.assert_allclose(both.simulate(u, method="auto"), ref, atol=1e-8 * np.abs(ref).max())


def test_simulator_arguments_are_checked(bench):
    R = bench.R("vcm")
    with pytest.raises(lti.LTIError, match="method"):
        R.simulator("fast")
    with pytest.raises(lti.LTIError, match="method"):
        R.simulate(np.zeros(3), method="modal")
    with pytest.raises(lti.LTIError, match="x0 and return_state"):
        R.simulate(np.zeros(3), x0=np.zeros(R.n_states), method="auto")
    with pytest.raises(lti.LTIError, match=r"shape \(n, 1\)"):
        R.simulator().process(np.zeros((3, 2)))
    with pytest.raises(lti.LTIError, match="method"):
        lti.DiscreteTF([1.0], [1.0], FS).simulate(np.zeros(3), method="modal")
    # each call gives an independent simulator at zero state
    a, b = R.simulator(), R.simulator()
    a.process(np.ones(100))
    assert np.all(b.process(np.zeros(10)) == 0.0)
