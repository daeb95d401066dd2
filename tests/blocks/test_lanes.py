"""The four-lane intrinsics against the scalar sums they stand for, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from freqsep.blocks.lanes import lane_axpy4, lane_axpy16, lane_dot4, transposed_times


@njit
def _dot4(init, c, c0, x, x0, groups):
    return lane_dot4(init, c, c0, x, x0, groups)


@njit
def _axpy4(init, a, a0, stride, x, x0, count):
    return lane_axpy4(init, a, a0, stride, x, x0, count)


@njit
def _axpy16(init, a, a0, stride, x, x0, count):
    return lane_axpy16(init, a, a0, stride, x, x0, count)


def _spread(rng, n):
    return rng.standard_normal(n) * 10.0 ** rng.integers(-8, 8, n)


@pytest.mark.parametrize("groups", [0, 1, 2, 3, 16, 33])
def test_lane_dot4_is_four_scalar_sums(groups):
    rng = np.random.default_rng(groups)
    for _ in range(20):
        c, x = _spread(rng, 4 * groups + 9), _spread(rng, 4 * groups + 11)
        c0, x0 = int(rng.integers(0, 6)), int(rng.integers(0, 8))
        init = tuple(float(v) for v in _spread(rng, 4))
        want = list(init)
        for g in range(groups):
            for r in range(4):
                want[r] += c[c0 + 4 * g + r] * x[x0 + 4 * g + r]
        assert _dot4(init, c, c0, x, x0, groups) == tuple(want)


@pytest.mark.parametrize("count", [0, 1, 2, 5, 63, 64])
@pytest.mark.parametrize(("width", "stride"), [(4, 4), (4, 8), (4, 12), (16, 16), (16, 20)])
def test_lane_axpy_is_width_scalar_sums(width, count, stride):
    axpy = {4: _axpy4, 16: _axpy16}[width]
    rng = np.random.default_rng(count * 100 + stride + width)
    for _ in range(8):
        a0 = int(rng.integers(0, stride - width + 1))
        a = _spread(rng, a0 + max(count, 1) * stride + width)
        x = _spread(rng, count + 7)
        x0 = int(rng.integers(0, 7))
        init = tuple(float(v) for v in _spread(rng, width))
        want = list(init)
        for j in range(count):
            for r in range(width):
                want[r] += a[a0 + j * stride + r] * x[x0 + j]
        assert axpy(init, a, a0, stride, x, x0, count) == tuple(want)


@njit
def _transposed_times(A, x, out):
    transposed_times(A, x, out)


@pytest.mark.parametrize(
    ("m", "n"),
    [(1, 1), (3, 2), (16, 16), (16, 4), (5, 17), (64, 16), (16, 64), (7, 23), (128, 128)],
)
def test_transposed_times_is_the_column_sums_in_order(m, n):
    # out_i = ((0 + A[0, i] x_0) + A[1, i] x_1) + ..., lanes of 16, then 4, then the rest
    rng = np.random.default_rng(m * 1000 + n)
    A, x = _spread(rng, m * n).reshape(m, n), _spread(rng, m)
    want = [0.0] * n
    for i in range(n):
        for j in range(m):
            want[i] += float(A[j, i]) * float(x[j])
    out = np.full(n, np.nan)
    _transposed_times(A, x, out)
    assert out.tolist() == want


def test_lanes_round_as_separate_multiply_and_add():
    # a fused multiply-add would keep c*x exact before the add: (1 + 2^-30)^2 - 1 differs
    eps = 2.0**-30
    c = np.full(4, 1.0 + eps)
    init = (-1.0,) * 4
    want = (1.0 + eps) * (1.0 + eps) - 1.0
    assert _dot4(init, c, 0, c, 0, 1) == (want,) * 4
    assert _axpy4(init, c, 0, 4, c, 0, 1) == (want,) * 4
    c16 = np.full(16, 1.0 + eps)
    assert _axpy16((-1.0,) * 16, c16, 0, 16, c16, 0, 1) == (want,) * 16


def test_lanes_refuse_arrays_they_cannot_read_as_flat():
    # the codegen reads the data as one flat C-contiguous float64 block: anything else must not
    # compile (rather than read the wrong elements)
    from numba.core.errors import TypingError

    a = np.zeros((8, 32))
    with pytest.raises(TypingError):
        _axpy4((0.0,) * 4, a[:, ::2], 0, 16, np.zeros(8), 0, 8)
    with pytest.raises(TypingError):
        _axpy16((0.0,) * 16, a, 0, 32, np.zeros(16, dtype=np.float32), 0, 8)
    with pytest.raises(TypingError):
        _dot4((0.0,) * 4, np.zeros(8), 0, a[0, ::2], 0, 2)
