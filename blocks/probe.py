"""Probe: a sink that records the signal on one port into the simulation's result."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .base import Block, Port, kernel, whole


@kernel
def _record_scalar(k, p, s, u):
    p.record[k - p.first[0]] = u


@kernel
def _record_vector(k, p, s, u):
    row = p.record[k - p.first[0]]
    for q in range(u.shape[0]):
        row[q] = u[q]


@kernel
def _probe_scalar(k, p, s, u):
    if s.countdown[0] == 0:
        p.record[s.index[0]] = u
        s.index[0] += 1
        s.countdown[0] = p.decimation[0]
    s.countdown[0] -= 1


@kernel
def _probe_vector(k, p, s, u):
    if s.countdown[0] == 0:
        row = p.record[s.index[0]]
        for q in range(u.shape[0]):
            row[q] = u[q]
        s.index[0] += 1
        s.countdown[0] = p.decimation[0]
    s.countdown[0] -= 1


class Probe(Block):
    """Record ``u(k)`` at the samples ``k`` with ``k % decimation == 0``.

    ``record[j] = u(k0 + j)`` in a run from ``k0`` (decimation 1), or ``u(m * decimation)``
    for the recorded ``m`` of the run.

    Ports: input ``in`` (any width: taken from the port it is connected to; no feedthrough); no
    outputs. ``Simulation.run(n)`` returns the record under the probe's name, shape (m,) for
    width 1 or (m, width), m the number of recorded samples in the run.
    """

    update_kernel = _probe_scalar

    def __init__(self, decimation: int = 1) -> None:
        self.decimation = whole(self, "decimation", decimation, 1)
        super().__init__(
            inputs=[Port("in", None, feedthrough=False)],
            params={
                "record": np.empty(0),
                "decimation": np.array([self.decimation], dtype=np.int64),
                "first": np.zeros(1, dtype=np.int64),
            },
            state={"countdown": np.zeros(1, np.int64), "index": np.zeros(1, np.int64)},
        )

    def bind_widths(self, widths: Mapping[str, int]) -> None:
        super().bind_widths(widths)
        self.width = widths["in"]
        if self.decimation == 1:
            self.update_kernel = _record_scalar if self.width == 1 else _record_vector
        else:
            self.update_kernel = _probe_scalar if self.width == 1 else _probe_vector

    def prepare(self, n, k0, params, state, runtime) -> None:
        dec = self.decimation
        first = -(-k0 // dec)
        m = -(-(k0 + n) // dec) - first
        params["record"] = np.empty(m if self.width == 1 else (m, self.width))
        params["first"] = np.array([k0], dtype=np.int64)
        state["countdown"][0] = first * dec - k0
        state["index"][0] = 0
        runtime["checked"] = 0

    def non_finite(self, params, state, runtime, k) -> str | None:
        """A vector record's rows written since the last check (and the state) must be finite
        (a scalar input is an output the loop checks at every sample)."""
        if self.width == 1:
            return super().non_finite(params, state, runtime, k)
        rec = params["record"]
        rows = k - int(params["first"][0]) if self.decimation == 1 else int(state["index"][0])
        rows = min(max(rows, 0), rec.shape[0])
        done = runtime.get("checked", 0)
        runtime["checked"] = rows
        if rows > done and not np.isfinite(rec[done:rows]).all():
            return "record"
        return super().non_finite(params, state, runtime, k)

    def result(self, params, state, runtime) -> np.ndarray:
        return params["record"]
