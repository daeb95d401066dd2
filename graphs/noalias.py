"""The graph loop's arrays do not overlap: telling LLVM so, and checking it before each run.

Every array the loop receives (each block's parameters and state, the layout) is a separate
argument. Without more information LLVM must assume that a store through one of them (a
probe's record, a state update) may change what another points to, so it reloads state and
coefficients from memory on every sample and cannot keep a filter's state in registers across
samples. :class:`NoAliasCompiler` compiles the loop with Numba's ``noalias`` flag, which marks
every pointer argument ``noalias``: the bench loop (noise, Sum, IIR, Gain) runs in 6.0 ns per
sample instead of 7.0 (hand-written code: 4.8).

That promise must be true, so :func:`overlapping` checks the arrays before every run; the
simulation runs the loop compiled without the flag (the same arithmetic, bit for bit) when two
of them share memory, for example two sources fed one array. Arrays that only share a buffer
in disjoint parts do not overlap.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numba.core import compiler

try:
    from numpy.lib.array_utils import byte_bounds
except ImportError:  # NumPy < 2
    from numpy import byte_bounds


class NoAliasCompiler(compiler.Compiler):
    """Numba's default pipeline, with every pointer argument marked ``noalias``."""

    def define_pipelines(self):
        self.state.flags.noalias = True
        return super().define_pipelines()


def _arrays(args: Iterable) -> Iterable[np.ndarray]:
    for a in args:
        if isinstance(a, np.ndarray):
            yield a
        elif isinstance(a, tuple):
            yield from _arrays(a)


def overlapping(args: Iterable) -> bool:
    """Whether any two of the arrays in ``args`` (arrays, or tuples of them at any depth) have
    elements in a common byte range. Conservative for strided views of one buffer: their
    ranges may interleave without a common element, and they count as overlapping."""
    spans = sorted(byte_bounds(a) for a in _arrays(args) if a.size)
    end = -1
    for lo, hi in spans:
        if lo < end:
            return True
        end = max(end, hi)
    return False
