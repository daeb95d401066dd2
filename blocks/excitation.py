"""Excitation: the identification signal u_E, white or band-limited to the active region."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, float_array, kernel, whole
from .lines import line_push, line_state


@kernel
def _white_output(k, p, s, level):
    return (level * p.w[k - p.start[0]],)


@kernel
def _white_output_w(k, p, s, level):
    w = p.w[k - p.start[0]]
    return (level * w, w)


@kernel
def _band_value(p, s, level, band, w):
    H = p.taps
    b = int(band)
    if b < 0 or b >= H.shape[0] or level == 0.0:
        return 0.0
    line, h = s.line, s.head
    acc = H[b, 0] * w
    for j in range(1, H.shape[1]):
        acc += H[b, j] * line[np.uint64(h[0] + j - 1)]
    return level * acc


@kernel
def _band_output(k, p, s, level, band):
    return (_band_value(p, s, level, band, p.w[k - p.start[0]]),)


@kernel
def _band_output_w(k, p, s, level, band):
    w = p.w[k - p.start[0]]
    return (_band_value(p, s, level, band, w), w)


@kernel
def _band_update(k, p, s, level, band):
    line_push(s.line, s.head, p.w[k - p.start[0]])


@kernel
def _no_update(k, p, s, level, band):
    pass


class Excitation(Block):
    """Identification excitation ``u_E(k) = level(k) w(k)``, or band-limited to the region
    ``band(k)``: ``u_E(k) = level(k) sum_j H[band, j] w(k-j)`` (0 when ``band`` is outside the
    bank, i.e. after the last region).

    ``w`` is a unit white sequence: ``sequence`` if given (played from sample 0; a run past its
    end is an error), else ``np.random.default_rng(seed).standard_normal`` drawn run by run.
    Ports: inputs ``level`` and ``band`` (from the RegionScheduler; feedthrough, ``band`` only
    when band-limited: white excitation does not read it), output ``out``
    (u_E) and, with ``unit_output=True``, a second output ``w``: the unit sequence w(k) itself
    (for a cross-correlation identifier, :class:`~freqsep.blocks.CrossCorrelationIdentifier`).
    """

    def __init__(
        self, *, seed: int = 0, sequence=None, taps=None, unit_output: bool = False, fs=None
    ) -> None:
        self.seed = whole(self, "seed", seed, 0)
        self.sequence = None if sequence is None else float_array(self, "sequence", sequence, 1)
        if taps is None:
            self.output_kernel = _white_output_w if unit_output else _white_output
            self.update_kernel = _no_update
            H = np.zeros((1, 1))
        else:
            H = float_array(self, "taps", taps, ndim=2)
            self.output_kernel = _band_output_w if unit_output else _band_output
            self.update_kernel = _band_update
        line, head = line_state(H.shape[1] - 1)
        super().__init__(
            inputs=[Port("level", 1), Port("band", 1, feedthrough=taps is not None)],
            outputs=[Port("out", 1)] + ([Port("w", 1)] if unit_output else []),
            params={
                "w": self.sequence if self.sequence is not None else np.zeros(1),
                "start": np.zeros(1, dtype=np.int64),
                "taps": H,
            },
            state={"line": line, "head": head},
            fs=fs,
        )

    def prepare(self, n, k0, params, state, runtime) -> None:
        if self.sequence is not None:
            if k0 + n > self.sequence.size:
                raise fail(
                    self, "sequence", f"at least {k0 + n} samples for this run", self.sequence.size
                )
            return
        rng = runtime.setdefault("rng", np.random.default_rng(self.seed))
        params["w"] = rng.standard_normal(n)
        params["start"] = np.array([k0], dtype=np.int64)
