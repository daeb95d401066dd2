"""RecordedExcitation: the identification excitation played from a recorded sequence (a file's
array, memory-mapped), read run by run so that memory stays flat."""

from __future__ import annotations

import numpy as np

from .base import BlockError, fail
from .excitation import Excitation


class RecordedExcitation(Excitation):
    """:class:`~freqsep.blocks.Excitation` whose unit sequence ``w`` is ``source``, a 1-D
    array-like (a NumPy array or a memory map of a file's array) played from sample 0:
    ``u_E(k) = level(k) w(k)``, or band-limited by ``taps`` as :class:`Excitation` does.

    Unlike ``Excitation(sequence=...)``, which copies the whole sequence into the block, each
    run reads only its samples ``source[k0 : k0 + n]``, so a long recorded excitation costs
    memory of one chunk. A run past the end of ``source`` is an error, and so is a NaN or Inf in
    it (the message gives the sample). Ports as :class:`Excitation`.
    """

    def __init__(self, source, *, taps=None, unit_output: bool = False, fs=None) -> None:
        super().__init__(taps=taps, unit_output=unit_output, fs=fs)
        try:
            length = len(source)
            ndim = getattr(source, "ndim", 1)
        except TypeError:
            raise fail(self, "source", "a 1-D array of samples", source) from None
        if ndim != 1 or length < 1:
            raise fail(self, "source", "a non-empty 1-D array of samples", source)
        self.source = source
        self.length = int(length)

    def prepare(self, n, k0, params, state, runtime) -> None:
        if k0 + n > self.length:
            raise fail(self, "source", f"at least {k0 + n} samples for this run", self.length)
        w = np.array(self.source[k0 : k0 + n], dtype=np.float64)
        if not np.all(np.isfinite(w)):
            bad = int(np.flatnonzero(~np.isfinite(w))[0])
            raise BlockError(
                f"{self.kind}: parameter 'source' must be finite, sample {k0 + bad} is {w[bad]}"
            )
        params["w"] = w if n else np.zeros(1)
        params["start"] = np.array([k0], dtype=np.int64)
