"""StateSpace against scipy.signal.dlsim (SISO and MIMO)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs

N = 2000
DT = 1.0 / 41_760.0


def _x(shape, seed=0):
    return np.random.default_rng(seed).standard_normal(shape)


def _stable(n: int, m: int, q: int, seed: int):
    """A random stable (A, B, C, D) with spectral radius 0.95."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 0.95 / np.max(np.abs(np.linalg.eigvals(A)))
    return A, rng.standard_normal((n, m)), rng.standard_normal((q, n)), rng.standard_normal((q, m))


def _dlsim(A, B, C, D, u, x0=None):
    return signal.dlsim((A, B, C, D, DT), u, x0=x0)[1]


@pytest.mark.parametrize("with_d", [True, False], ids=["D", "D0"])
def test_siso_equals_dlsim(run_block, with_d):
    A, B, C, D = _stable(4, 1, 1, seed=1)
    if not with_d:
        D = np.zeros((1, 1))
    blk = blocks.StateSpace(A, B, C, D)
    assert blk.input("in").feedthrough == with_d
    u = _x(N)
    y = run_block(blk, {"in": u}, N)["out"]
    np.testing.assert_allclose(y, _dlsim(A, B, C, D, u)[:, 0], rtol=1e-11, atol=1e-12)


def test_initial_state_and_default_d(run_block):
    A, B, C, _ = _stable(3, 1, 1, seed=2)
    x0 = np.array([1.0, -2.0, 0.5])
    blk = blocks.StateSpace(A, B[:, 0], C, x0=x0)
    assert not blk.input("in").feedthrough
    u = _x(N)
    y = run_block(blk, {"in": u}, N)["out"]
    ref = _dlsim(A, B, C, np.zeros((1, 1)), u, x0=x0)[:, 0]
    np.testing.assert_allclose(y, ref, rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("with_d", [True, False], ids=["D", "D0"])
def test_mimo_2_in_3_out_with_vector_ports(run_block, with_d):
    A, B, C, D = _stable(5, 2, 3, seed=3)
    if not with_d:
        D = np.zeros((3, 2))
    u = _x((N, 2))
    y = run_block(blocks.StateSpace(A, B, C, D), {"in": u}, N)["out"]
    np.testing.assert_allclose(y, _dlsim(A, B, C, D, u), rtol=1e-11, atol=1e-12)


def test_mimo_2_in_3_out_through_mux_and_demux():
    A, B, C, D = _stable(5, 2, 3, seed=4)
    u = _x((N, 2))
    g = graphs.Graph(fs=1.0 / DT)
    g.add("u0", blocks.ArraySource(u[:, 0]))
    g.add("u1", blocks.ArraySource(u[:, 1]))
    g.add("mux", blocks.Mux((1, 1)))
    g.add("ss", blocks.StateSpace(A, B, C, D))
    g.add("dmx", blocks.Demux((1, 1, 1)))
    g.connect("u0", "mux.in0")
    g.connect("u1", "mux.in1")
    g.chain("mux", "ss", "dmx")
    for j in range(3):
        g.add(f"y{j}", blocks.Probe())
        g.connect(f"dmx.out{j}", f"y{j}")
    rec = g.compile().run(N)
    ref = _dlsim(A, B, C, D, u)
    for j in range(3):
        np.testing.assert_allclose(rec[f"y{j}"], ref[:, j], rtol=1e-11, atol=1e-12)


def test_single_input_two_outputs(run_block):
    A, B, C, D = _stable(2, 1, 2, seed=5)
    u = _x(N)
    y = run_block(blocks.StateSpace(A, B, C, D), {"in": u}, N)["out"]
    np.testing.assert_allclose(y, _dlsim(A, B, C, D, u), rtol=1e-11, atol=1e-12)


def test_state_space_closes_a_loop_when_d_is_zero():
    # u = r - y with y = ss(u), D = 0 -> closed loop A - B C, B, C
    A, B, C, _ = _stable(3, 1, 1, seed=6)
    r = _x(N)
    g = graphs.Graph(fs=1.0 / DT)
    g.add("r", blocks.ArraySource(r))
    g.add("e", blocks.Sum("+-"))
    g.add("ss", blocks.StateSpace(A, B, C))
    g.add("y", blocks.Probe())
    g.connect("r", "e.in0")
    g.connect("ss", "e.in1")
    g.chain("e", "ss", "y")
    y = g.compile().run(N)["y"]
    ref = _dlsim(A - B @ C, B, C, np.zeros((1, 1)), r)[:, 0]
    np.testing.assert_allclose(y, ref, rtol=1e-10, atol=1e-11)


# -- contract --------------------------------------------------------------------------------


def _case(n, m, q, with_d, seed):
    A, B, C, D = _stable(n, m, q, seed)
    return lambda: blocks.StateSpace(A, B, C, D if with_d else None)


SS_CASES = {
    "siso": (_case(3, 1, 1, True, 7), 1),
    "siso_delayed": (_case(3, 1, 1, False, 7), 1),
    "mimo": (_case(3, 2, 3, True, 8), 2),
    "mimo_delayed": (_case(3, 2, 3, False, 8), 2),
    "miso_delayed": (_case(3, 2, 1, False, 9), 2),
}


@pytest.mark.parametrize("case", sorted(SS_CASES))
def test_statespace_contract(case, check_contract):
    make, m = SS_CASES[case]
    check_contract(make, {"in": _x(400 if m == 1 else (400, m), 10)})


# -- parameter validation --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "param"),
    [
        (lambda: blocks.StateSpace(np.ones((2, 3)), np.ones((2, 1)), np.ones((1, 2))), "A"),
        (lambda: blocks.StateSpace(np.eye(2) * 0.5, [], np.ones((1, 2))), "B"),
        (lambda: blocks.StateSpace(np.eye(2) * 0.5, np.ones((3, 2)), np.ones((1, 2))), "B"),
        (lambda: blocks.StateSpace(np.eye(2) * 0.5, np.ones(3), np.ones((1, 2))), "B"),
        (lambda: blocks.StateSpace(np.eye(2) * 0.5, np.ones((2, 1)), np.ones((1, 2, 1))), "C"),
        (lambda: blocks.StateSpace(np.eye(2) * 0.5, np.ones((2, 1)), np.ones((1, 3))), "C"),
        (
            lambda: blocks.StateSpace(np.eye(2) * 0.5, np.ones((2, 1)), np.ones((1, 2)), [1, 2]),
            "D",
        ),
        (
            lambda: blocks.StateSpace(np.eye(2) * 0.5, np.ones((2, 1)), np.ones((1, 2)), x0=[1.0]),
            "x0",
        ),
        (lambda: blocks.StateSpace(np.eye(2) * np.nan, np.ones((2, 1)), np.ones((1, 2))), "A"),
    ],
)
def test_statespace_parameter_errors_name_block_and_parameter(make, param):
    with pytest.raises(blocks.BlockError) as info:
        make()
    assert isinstance(info.value, ValueError)
    assert "StateSpace" in str(info.value) and f"'{param}'" in str(info.value)
