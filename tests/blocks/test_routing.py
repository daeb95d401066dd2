"""Routing blocks: Delay, TappedDelay, Mux, Demux against NumPy shifts and slices."""

from __future__ import annotations

import numpy as np
import pytest

from freqsep import blocks, graphs

N = 300


def _x(shape, seed=0):
    return np.random.default_rng(seed).standard_normal(shape)


def _shift(u: np.ndarray, n: int, initial: float) -> np.ndarray:
    """``y(k) = u(k - n)``, ``initial`` for k < n (NumPy reference)."""
    y = np.full_like(u, initial)
    y[n:] = u[: u.shape[0] - n]
    return y


# -- Delay -----------------------------------------------------------------------------------


@pytest.mark.parametrize(("n", "initial"), [(0, 0.0), (1, 0.0), (1, -3.0), (5, 2.5)])
def test_delay_scalar(run_block, n, initial):
    u = _x(N)
    y = run_block(blocks.Delay(n, initial=initial), {"in": u}, N)["out"]
    assert np.array_equal(y, _shift(u, n, initial))


@pytest.mark.parametrize("n", [0, 3])
def test_delay_vector(run_block, n):
    u = _x((N, 3))
    y = run_block(blocks.Delay(n, width=3, initial=1.0), {"in": u}, N)["out"]
    assert np.array_equal(y, _shift(u, n, 1.0))


def test_delay_breaks_an_algebraic_loop():
    # y = u + 0.5 y(k-1)  ->  lfilter([1], [1, -0.5], u)
    from scipy.signal import lfilter

    u = _x(N)
    g = graphs.Graph(fs=1000.0)
    g.add("u", blocks.ArraySource(u))
    g.add("s", blocks.Sum("++"))
    g.add("z", blocks.Delay(1))
    g.add("k", blocks.Gain(0.5))
    g.add("y", blocks.Probe())
    g.chain("s", "z", "k")
    g.connect("u", "s.in0")
    g.connect("k", "s.in1")
    g.connect("s", "y")
    y = g.compile().run(N)["y"]
    np.testing.assert_allclose(y, lfilter([1.0], [1.0, -0.5], u), rtol=1e-13, atol=1e-13)


# -- TappedDelay -----------------------------------------------------------------------------


@pytest.mark.parametrize("n", [2, 3])
def test_tapped_delay_with_current_sample(run_block, n):
    u = _x(N)
    y = run_block(blocks.TappedDelay(n), {"in": u}, N)["out"]
    ref = np.column_stack([_shift(u, j, 0.0) for j in range(n)])
    assert np.array_equal(y, ref)


@pytest.mark.parametrize("n", [1, 3])
def test_tapped_delay_without_current_sample(run_block, n):
    u = _x(N)
    y = run_block(blocks.TappedDelay(n, include_current=False), {"in": u}, N)["out"]
    ref = np.column_stack([_shift(u, j, 0.0) for j in range(1, n + 1)])
    assert np.array_equal(y.reshape(N, n), ref)


# -- Mux / Demux -----------------------------------------------------------------------------


def test_mux_concatenates(run_block):
    xs = {"in0": _x(N, 1), "in1": _x((N, 2), 2), "in2": _x(N, 3)}
    y = run_block(blocks.Mux((1, 2, 1)), xs, N)["out"]
    assert np.array_equal(y, np.column_stack([xs["in0"], xs["in1"], xs["in2"]]))


def test_demux_splits(run_block):
    u = _x((N, 4))
    y = run_block(blocks.Demux((2, 1, 1)), {"in": u}, N)
    assert np.array_equal(y["out0"], u[:, :2])
    assert np.array_equal(y["out1"], u[:, 2])
    assert np.array_equal(y["out2"], u[:, 3])


def test_mux_demux_round_trip():
    xs = [_x(N, 1), _x((N, 3), 2), _x(N, 3)]
    g = graphs.Graph(fs=1000.0)
    g.add("m", blocks.Mux((1, 3, 1)))
    g.add("d", blocks.Demux((1, 3, 1)))
    g.connect("m", "d")
    for j, x in enumerate(xs):
        g.add(f"x{j}", blocks.ArraySource(x))
        g.connect(f"x{j}", f"m.in{j}")
        g.add(f"y{j}", blocks.Probe())
        g.connect(f"d.out{j}", f"y{j}")
    rec = g.compile().run(N)
    for j, x in enumerate(xs):
        assert np.array_equal(rec[f"y{j}"], x)


# -- contract --------------------------------------------------------------------------------

ROUTING_CASES = {
    "delay0": (lambda: blocks.Delay(0), {"in": _x(400)}, None),
    "delay1": (lambda: blocks.Delay(1), {"in": _x(400)}, 1),
    "delay3_vec": (lambda: blocks.Delay(3, width=3), {"in": _x((400, 3))}, 3),
    "taps": (lambda: blocks.TappedDelay(3), {"in": _x(400)}, 1),
    "taps_delayed": (lambda: blocks.TappedDelay(3, include_current=False), {"in": _x(400)}, 1),
    "taps_delayed1": (lambda: blocks.TappedDelay(1, include_current=False), {"in": _x(400)}, 1),
    "mux": (
        lambda: blocks.Mux((1, 2, 1)),
        {"in0": _x(400, 1), "in1": _x((400, 2), 2), "in2": _x(400, 3)},
        None,
    ),
    "demux": (lambda: blocks.Demux((2, 1, 1)), {"in": _x((400, 4))}, None),
}


@pytest.mark.parametrize("case", sorted(ROUTING_CASES))
def test_routing_contract(case, check_contract):
    make, inputs, lag = ROUTING_CASES[case]
    check_contract(make, inputs, later_effect=lag)


# -- parameter validation --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "kind", "param"),
    [
        (lambda: blocks.Delay(-1), "Delay", "n"),
        (lambda: blocks.Delay(1.5), "Delay", "n"),
        (lambda: blocks.Delay(True), "Delay", "n"),
        (lambda: blocks.Delay(1, width=0), "Delay", "width"),
        (lambda: blocks.Delay(1, initial="x"), "Delay", "initial"),
        (lambda: blocks.Delay(2, initial=np.nan), "Delay", "initial"),
        (lambda: blocks.TappedDelay(1), "TappedDelay", "n"),
        (lambda: blocks.TappedDelay(0, include_current=False), "TappedDelay", "n"),
        (lambda: blocks.Mux(()), "Mux", "widths"),
        (lambda: blocks.Mux((1, 0)), "Mux", "widths"),
        (lambda: blocks.Mux(3), "Mux", "widths"),
        (lambda: blocks.Mux((1,)), "Mux", "widths"),
        (lambda: blocks.Demux((1,)), "Demux", "widths"),
    ],
)
def test_routing_parameter_errors_name_block_and_parameter(make, kind, param):
    with pytest.raises(blocks.BlockError) as info:
        make()
    assert isinstance(info.value, ValueError)
    assert kind in str(info.value) and f"'{param}'" in str(info.value)
