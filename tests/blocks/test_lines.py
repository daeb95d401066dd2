"""Delay lines: the mirrored ring and the dot product over it, against numpy."""

from __future__ import annotations

import numpy as np
import pytest

from freqsep.blocks.lines import line_dot, line_push, line_state


@pytest.mark.parametrize("taps", [1, 2, 3, 4, 5, 8, 9, 64, 127, 128])
def test_line_dot_is_the_dot_product_with_the_window(taps):
    rng = np.random.default_rng(taps)
    c = rng.standard_normal(taps)
    x = rng.standard_normal(3 * taps + 7)  # the ring wraps around several times
    line, head = line_state(taps - 1)
    for k in range(x.size):
        window = x[max(k - taps + 1, 0) : k + 1][::-1]  # x(k), x(k-1), ..., zeros before 0
        window = np.pad(window, (0, taps - window.size))
        got = line_dot(c, x[k], line, head)
        assert got == pytest.approx(float(c @ window), rel=1e-13, abs=1e-13)
        line_push(line, head, x[k])


def test_line_dot_sums_in_four_chains_of_taps():
    # taps j = 1 + 4m + r go to sum r; the four sums are added pairwise: one tap's weight
    # dwarfing the others shows which sum it went to (the others round away within it)
    c = np.zeros(9)
    c[0], c[5], c[2] = 1.0, 1e16, 1.0  # taps 0 and 5 in sum 0; tap 2 in sum 1
    line, head = line_state(8)
    for v in (1.0,) * 8:
        line_push(line, head, v)
    # (1 + 1e16) rounds to 1e16 in sum 0, then + sum 1 (1.0) rounds again: 1e16, where a
    # single chain 1 + 1 + 1e16 would give 1e16 + 2
    assert line_dot(c, 1.0, line, head) == 1e16
    assert 1.0 + 1.0 + 1e16 == 1e16 + 2


def _four_chains(c, x, past):
    # the documented order, in plain Python floats: sum r takes taps 1 + 4m + r, the rest
    # after the last group of four go to sum 0
    T = len(c)
    acc = [c[0] * x, 0.0, 0.0, 0.0]
    groups = (T - 1) // 4 if T > 4 else 0
    for m in range(groups):
        for r in range(4):
            j = 1 + 4 * m + r
            acc[r] += c[j] * past[j - 1]
    for j in range(1 + 4 * groups, T):
        acc[0] += c[j] * past[j - 1]
    return (acc[0] + acc[1]) + (acc[2] + acc[3])


@pytest.mark.parametrize("taps", [1, 2, 4, 5, 6, 7, 8, 9, 13, 16, 17, 63, 64, 65, 128, 130])
def test_line_dot_is_the_four_chain_sum_bit_for_bit(taps):
    """The vector lanes give exactly the scalar four-chain sums: values spread over 16
    decades, so that any other order or a fused multiply-add would show in the last bits."""
    rng = np.random.default_rng(100 + taps)
    line, head = line_state(taps - 1)
    past = []
    for _ in range(2 * taps + 5):
        c = rng.standard_normal(taps) * 10.0 ** rng.integers(-8, 8, taps)
        x = float(rng.standard_normal() * 10.0 ** rng.integers(-8, 8))
        window = (past[::-1] + [0.0] * taps)[: max(taps - 1, 0)]
        assert line_dot(c, x, line, head) == _four_chains(c, x, window)
        line_push(line, head, x)
        past.append(x)
