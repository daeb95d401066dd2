"""Arithmetic blocks: Gain (scalar, elementwise, matrix) and Sum (signs) against NumPy."""

from __future__ import annotations

import numpy as np
import pytest

from freqsep import blocks
from freqsep.blocks import BlockError

N = 300


def _x(shape, seed=0):
    return np.random.default_rng(seed).standard_normal(shape)


# -- Gain ------------------------------------------------------------------------------------


def test_gain_scalar(run_block):
    u = _x(N)
    y = run_block(blocks.Gain(-2.5), {"in": u}, N)["out"]
    assert np.array_equal(y, -2.5 * u)


def test_gain_scalar_acts_elementwise_on_a_vector(run_block):
    u = _x((N, 3))
    y = run_block(blocks.Gain(0.75, width=3), {"in": u}, N)["out"]
    assert np.array_equal(y, 0.75 * u)


@pytest.mark.parametrize("shape", [(3, 2), (1, 4), (3, 1), (1, 1)])
def test_gain_matrix(run_block, shape):
    K = _x(shape, seed=5)
    u = _x((N, shape[1]), seed=6)
    y = run_block(blocks.Gain(K), {"in": u if shape[1] > 1 else u[:, 0]}, N)["out"]
    ref = u @ K.T
    np.testing.assert_allclose(y, ref[:, 0] if shape[0] == 1 else ref, rtol=1e-14, atol=1e-14)


# -- Sum -------------------------------------------------------------------------------------


@pytest.mark.parametrize("signs", ["+", "+-", "-+-"])
def test_sum_signs(run_block, signs):
    xs = {f"in{j}": _x(N, seed=j) for j in range(len(signs))}
    y = run_block(blocks.Sum(signs), xs, N)["out"]
    ref = sum((1.0 if c == "+" else -1.0) * xs[f"in{j}"] for j, c in enumerate(signs))
    np.testing.assert_allclose(y, ref, rtol=1e-14, atol=1e-14)


def test_sum_of_vectors(run_block):
    xs = {"in0": _x((N, 2), 1), "in1": _x((N, 2), 2), "in2": _x((N, 2), 3)}
    y = run_block(blocks.Sum("-++", width=2), xs, N)["out"]
    np.testing.assert_allclose(y, -xs["in0"] + xs["in1"] + xs["in2"], rtol=1e-14, atol=1e-14)


# -- contract --------------------------------------------------------------------------------

ARITHMETIC_CASES = {
    "gain": (lambda: blocks.Gain(1.5), {"in": _x(400)}),
    "gain_elementwise": (lambda: blocks.Gain(1.5, width=2), {"in": _x((400, 2))}),
    "gain_matrix": (lambda: blocks.Gain(_x((3, 2), 9)), {"in": _x((400, 2))}),
    "gain_row": (lambda: blocks.Gain(_x((1, 4), 9)), {"in": _x((400, 4))}),
    "sum": (lambda: blocks.Sum("+-"), {"in0": _x(400, 1), "in1": _x(400, 2)}),
    "sum_vec": (
        lambda: blocks.Sum("+-", width=3),
        {"in0": _x((400, 3), 1), "in1": _x((400, 3), 2)},
    ),
}


@pytest.mark.parametrize("case", sorted(ARITHMETIC_CASES))
def test_arithmetic_contract(case, check_contract):
    make, inputs = ARITHMETIC_CASES[case]
    check_contract(make, inputs)


# -- parameter validation --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "kind", "param"),
    [
        (lambda: blocks.Gain(np.ones((2, 2, 2))), "Gain", "k"),
        (lambda: blocks.Gain([1.0, 2.0]), "Gain", "k"),
        (lambda: blocks.Gain(np.nan), "Gain", "k"),
        (lambda: blocks.Gain(1.0, width=0), "Gain", "width"),
        (lambda: blocks.Gain(np.ones((2, 3)), width=2), "Gain", "width"),
        (lambda: blocks.Sum("+x"), "Sum", "signs"),
        (lambda: blocks.Sum(""), "Sum", "signs"),
        (lambda: blocks.Sum(2), "Sum", "signs"),
        (lambda: blocks.Sum("++", width=1.5), "Sum", "width"),
    ],
)
def test_arithmetic_parameter_errors_name_block_and_parameter(make, kind, param):
    with pytest.raises(blocks.BlockError) as info:
        make()
    assert isinstance(info.value, ValueError)
    assert kind in str(info.value) and f"'{param}'" in str(info.value)


def test_revised_sum_sums_again_only_when_the_revision_changes(run_block):
    """``Sum(revised=True)``: the signed sum at every sample where ``revision`` differs from the
    sample before (and at the first), else the last sum, whatever the inputs did."""
    n, w = 60, 3
    rng = np.random.default_rng(4)
    u0, u1 = rng.standard_normal((n, w)), rng.standard_normal((n, w))
    revision = np.repeat(np.arange(n // 4), 4).astype(float)  # changes every 4th sample
    out = run_block(
        blocks.Sum("+-", width=w, revised=True), {"in0": u0, "in1": u1, "revision": revision}, n
    )["out"]
    last = np.maximum.accumulate(np.where(np.r_[True, np.diff(revision) != 0], np.arange(n), 0))
    np.testing.assert_array_equal(out, (u0 - u1)[last])


def test_revised_sum_contract_and_arguments(check_contract):
    """The contract, with a revision at every sample; the perturbed revision is the one that
    does not change at the checked sample (n // 2), so the output stays the last sum there."""
    n = 400
    rng = np.random.default_rng(5)
    revision = np.arange(n, dtype=float)
    held = revision.copy()
    held[n // 2] = held[n // 2 - 1]
    check_contract(
        lambda: blocks.Sum("++", width=2, revised=True),
        {
            "in0": rng.standard_normal((n, 2)),
            "in1": rng.standard_normal((n, 2)),
            "revision": revision,
        },
        n=n,
        perturb={"revision": held},
    )
    with pytest.raises(BlockError, match="'revised'"):
        blocks.Sum("++", revised=True)  # scalars: nothing to save
    with pytest.raises(BlockError, match="'revised'"):
        blocks.Sum("++", width=2, revised=1)
