"""FilteredReference(hold=True): no filtering while held, a clean restart on release; and why
the joint tracking may hold it (a band-watching follower reads no x_i in the joint phase)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks
from freqsep.blocks.base import BlockError
from freqsep.testing import run_block

N_A, N_B, N_M = 2, 2, 1
MODEL = np.array([1.2, -0.5, 0.3, 0.1, 0.0])  # A = 1 - 1.2 z^-1 + 0.5 z^-2, B = 0.3 z^-1 + 0.1 z^-2
B_POLY, A_POLY = [0.0, 0.3, 0.1], [1.0, -1.2, 0.5]


def _held_run(a, hold):
    n = a.size
    blk = blocks.FilteredReference(N_A, N_B, N_M, hold=True)
    assert blk.input("hold") is not None and blk.input("hold").feedthrough
    return run_block(blk, {"a": a, "theta": np.tile(MODEL, (n, 1)), "hold": hold}, n)["x"]


def test_held_the_reference_is_zero_and_released_it_restarts_from_zero_lines():
    n, h0, h1 = 900, 300, 600
    a = np.random.default_rng(3).standard_normal(n)
    hold = np.zeros(n)
    hold[h0:h1] = 1.0
    x = _held_run(a, hold)
    np.testing.assert_allclose(x[:h0], signal.lfilter(B_POLY, A_POLY, a)[:h0], rtol=1e-12)
    assert np.all(x[h0:h1] == 0.0)
    # from the release on: the filter started at h1 from zero lines, a(k) = 0 before h1
    restarted = signal.lfilter(B_POLY, A_POLY, np.where(np.arange(n) >= h1, a, 0.0))
    np.testing.assert_allclose(x[h1:], restarted[h1:], rtol=1e-12, atol=1e-15)
    # ... which is not what the unheld filter gives there (its past is not that of sample 0)
    assert not np.allclose(x[h1 : h1 + 5], signal.lfilter(B_POLY, A_POLY, a)[h1 : h1 + 5])


def test_never_held_it_is_the_plain_filtered_reference():
    n = 500
    a = np.random.default_rng(4).standard_normal(n)
    plain = run_block(
        blocks.FilteredReference(N_A, N_B, N_M), {"a": a, "theta": np.tile(MODEL, (n, 1))}, n
    )["x"]
    np.testing.assert_array_equal(_held_run(a, np.zeros(n)), plain)


def test_hold_must_be_a_bool():
    with pytest.raises(BlockError, match=r"hold.*true or false"):
        blocks.FilteredReference(N_A, N_B, N_M, hold="yes")


def test_a_band_watching_follower_reads_no_x_in_the_joint_phase():
    """Two x inputs that differ only from the joint phase's start on give the same follower,
    output for output: so its filtered reference can be held there (the joint tracking)."""
    n, start, n_q = 5_000, 3_000, 3
    rng = np.random.default_rng(5)
    joint = (np.arange(n) >= start).astype(float)
    inputs = {
        "a": rng.standard_normal(n),
        "x": rng.standard_normal(n),
        "e": rng.standard_normal(n),
        "enable": np.where(np.arange(n) < 2_500, 1.0, 0.0),
        "excited": np.zeros(n),
        "bands": rng.standard_normal((n, 2)),
        "command": np.zeros(n),
        "region": np.full(n, 2.0),
        "theta_joint": rng.standard_normal((n, n_q)),
        "joint": joint,
    }

    def follower():
        return blocks.FxRLSFollower(
            n_q, lam=0.99, supervisor_window=1_001, supervisor_bands=2, supervisor_slot=0
        )

    first = run_block(follower(), inputs, n)
    other = dict(inputs, x=np.where(joint > 0.5, 1e3 * rng.standard_normal(n), inputs["x"]))
    second = run_block(follower(), other, n)
    for port in ("u", "theta"):
        np.testing.assert_array_equal(first[port], second[port])
    # the same change before the joint phase does reach it
    early = dict(inputs, x=inputs["x"] + (np.arange(n) < 2_000))
    assert not np.array_equal(run_block(follower(), early, n)["theta"], first["theta"])
