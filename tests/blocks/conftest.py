"""Fixtures of the per-block tests, on the public test kit :mod:`freqsep.testing`.

* ``run_block(block, inputs, n, debug=False) -> {output port: array}``
* ``make_rig(block, debug=False) -> Rig`` (``rig.run(n, inputs)``, ``rig.reset()``,
  ``rig.state()``)
* ``check_contract(make_block, inputs, ...)``: :func:`freqsep.testing.check_block`.
"""

from __future__ import annotations

import pytest

from freqsep.testing import FS, Rig, check_block, run_block

__all__ = ["FS"]


@pytest.fixture
def make_rig():
    """``make_rig(block, debug=False, fs=FS) -> Rig``."""
    return Rig


@pytest.fixture(name="run_block")
def _run_block():
    """``run_block(block, inputs: {port: array}, n, debug=False) -> {output port: array}``."""
    return run_block


@pytest.fixture
def check_contract():
    """``check_contract(make_block, inputs, n=400, ...)``: :func:`freqsep.testing.check_block`."""
    return check_block
