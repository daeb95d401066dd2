"""The graph-engine tests run on the inlined loop, the product's default (small graphs)."""

import pytest


@pytest.fixture(autouse=True)
def _engine_inlined(inlined):
    """Every test here compiles with inlined kernels (see ``tests/conftest.py``)."""
