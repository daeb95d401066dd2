"""Suite-wide setting: graphs compile with their kernels called, not inlined.

``FREQSEP_INLINE=0`` (see :func:`freqsep.graphs.compiler.compile_plan`) makes every kernel a
separately compiled function, cached on disk once per signature and shared by every graph
structure the suite builds. A new FREQ_SEPA structure then compiles in 15-41 s instead of
60-95 s, for a loop about 2x slower; the results are the same bit for bit, which
``tests/system/test_inline_modes.py`` checks on a two-region built-in run. The tests that
must see the inlined loop, the product's default, request the ``inlined`` fixture (that
equality test sets the variable itself; the graph-engine tests). Set ``FREQSEP_INLINE``
yourself to override. Subprocesses (the CLI tests) inherit the setting.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("FREQSEP_INLINE", "0")


@pytest.fixture
def inlined(monkeypatch):
    """Compile this test's graphs with their kernels inlined (the product's default)."""
    monkeypatch.setenv("FREQSEP_INLINE", "1")


def pytest_xdist_auto_num_workers(config) -> int:
    """``-n auto``: the cores this process may use (CPU affinity and a cgroup CPU quota, as
    ``dask.system`` counts them; a container sees the host's count in ``os.cpu_count()``),
    at most 4 (each test process may hold 1-2 GB)."""
    from dask.system import CPU_COUNT

    return max(1, min(CPU_COUNT, 4))


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers",
        "alone: a timing test; no other test of the suite runs while the tests of its module "
        "do (an exclusive lock against the shared lock every other test holds, across the "
        "test processes)",
    )


def _locks(tmp_path_factory) -> tuple[Path, Path]:
    folder = tmp_path_factory.getbasetemp().parent  # the same for every test process of a run
    return folder / "freqsep-alone.gate", folder / "freqsep-alone.lock"


_holding_alone: list[bool] = []


@pytest.fixture(scope="module")
def _alone_module(tmp_path_factory):
    """An exclusive lock for the module's ``alone`` tests, taken once for all of them.

    First the gate, exclusively: from then on other tests wait at the gate instead of taking
    the shared lock again, so the exclusive request waits only for the tests running now (a
    plain ``flock`` lets new shared holders in first, and the ``alone`` process sat idle for
    minutes while the other process went from test to test)."""
    import fcntl

    gate, lock = _locks(tmp_path_factory)
    with open(gate, "a") as g, open(lock, "a") as f:
        fcntl.flock(g, fcntl.LOCK_EX)
        fcntl.flock(f, fcntl.LOCK_EX)
        _holding_alone.append(True)
        try:
            yield
        finally:
            _holding_alone.clear()
            fcntl.flock(f, fcntl.LOCK_UN)
            fcntl.flock(g, fcntl.LOCK_UN)


@pytest.fixture(autouse=True)
def _alone_or_shared(request, tmp_path_factory):
    """Tests marked ``alone`` run under :func:`_alone_module`'s exclusive lock; every other test
    holds a shared one, taken through the gate, on files all test processes of this run see:
    with the suite on several processes, a timing test (Ctrl-C within a second) does not share
    the CPU with a compiling neighbour."""
    import fcntl

    if request.node.get_closest_marker("alone"):
        request.getfixturevalue("_alone_module")
    if _holding_alone:  # this process has the exclusive lock (a test of that module)
        yield
        return
    gate, lock = _locks(tmp_path_factory)
    with open(gate, "a") as g, open(lock, "a") as f:
        fcntl.flock(g, fcntl.LOCK_SH)  # waits while an `alone` module has the gate
        fcntl.flock(f, fcntl.LOCK_SH)
        fcntl.flock(g, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
