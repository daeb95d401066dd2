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
