"""Peer-tool benchmark on loop (a): rows, python-control exactness, semantics classification."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from scipy import signal

from freqsep.benchmarks import peers

B = np.array([0.0, 0.5, 0.2])
A = np.array([1.0, -1.2, 0.5])
FULL_ROW = {"tool", "us_per_step", "ratio_to_freqsep", "max_abs_error", "timing_semantics"}


@pytest.fixture(scope="module")
def rows() -> dict[str, dict]:
    return {r["tool"]: r for r in peers.bench_peers(n=300, repeats=1, freqsep_n=2_000)}


def _loop_by_recursion(x: np.ndarray, feedback_delay: int) -> np.ndarray:
    """Loop (a) by its difference equations; the gain sees y[k - feedback_delay]."""
    y = np.zeros(len(x))
    e = np.zeros(len(x))
    for k in range(len(x)):
        y[k] = sum(B[i] * e[k - i] - A[i] * y[k - i] for i in (1, 2) if k - i >= 0)
        fb = y[k - feedback_delay] if k - feedback_delay >= 0 else 0.0
        e[k] = x[k] - 0.5 * fb
    return y


def test_python_control_row_is_exact(rows: dict[str, dict]) -> None:
    row = rows["python-control"]
    assert set(row) == FULL_ROW
    assert row["max_abs_error"] < 1e-9
    assert row["timing_semantics"] == "exact"
    assert row["us_per_step"] > 0 and row["ratio_to_freqsep"] > 0


def test_python_control_loop_matches_closed_form() -> None:
    x = np.random.default_rng(5).standard_normal(200)
    y = peers.python_control_loop(x)
    np.testing.assert_allclose(y, signal.lfilter(B, A + 0.5 * B, x), rtol=0, atol=1e-12)


@pytest.mark.parametrize("tool, module", [("bdsim", "bdsim"), ("pathsim", "pathsim")])
def test_optional_peer_row_shape(rows: dict[str, dict], tool: str, module: str) -> None:
    row = rows[tool]
    if importlib.util.find_spec(module) is None:
        assert set(row) == {"tool", "status"} and row["status"].startswith("not installed")
        return
    assert set(row) == FULL_ROW, row
    assert row["us_per_step"] > 0 and np.isfinite(row["max_abs_error"])
    assert isinstance(row["timing_semantics"], str) and row["timing_semantics"]


def test_classify_recognises_each_semantics() -> None:
    x = np.random.default_rng(6).standard_normal(120)
    exact = _loop_by_recursion(x, feedback_delay=0)
    loop_delayed = _loop_by_recursion(x, feedback_delay=1)
    x0 = x.copy()
    x0[0] = 0.0
    first_dropped = _loop_by_recursion(x0, feedback_delay=0)

    err, sem = peers.classify_timing(x, exact)
    assert err < 1e-12 and sem == "exact"
    err, sem = peers.classify_timing(x, loop_delayed)
    assert err > 1e-3 and sem.startswith("adds one sample of delay inside the loop")
    err, sem = peers.classify_timing(x, first_dropped)
    assert err > 1e-3 and sem.startswith("drops the first input sample")
    err, sem = peers.classify_timing(x, np.r_[0.0, exact[:-1]])
    assert err > 1e-3 and sem == "delays the output by one sample"
    _, sem = peers.classify_timing(x, exact + 0.1)
    assert sem.startswith("unknown")


def test_failing_peer_gives_failed_row(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(x: np.ndarray) -> np.ndarray:
        raise RuntimeError("boom")

    monkeypatch.setattr(peers, "PEERS", (("broken-tool", "numpy", broken),))
    (row,) = peers.bench_peers(n=50, repeats=1, freqsep_n=1_000)
    assert row == {"tool": "broken-tool", "status": "failed: RuntimeError: boom"}


def test_bench_rejects_bad_n() -> None:
    with pytest.raises(ValueError, match="n must be"):
        peers.bench_peers(n=1)
