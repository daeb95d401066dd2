"""Probe: records the signal on one port into the simulation's result."""

from __future__ import annotations

from .base import Block, Port, whole


class Probe(Block):
    """Record ``u(k)`` at the samples ``k`` with ``k % decimation == 0``.

    Ports: input ``in`` (any width: taken from the port it is connected to; no feedthrough).
    ``Simulation.run(n)`` returns the record under the probe's name, shape (m,) for width 1 or
    (m, width), m the number of recorded samples in the run.
    """

    def __init__(self, decimation: int = 1) -> None:
        self.decimation = whole(self, "decimation", decimation, 1)
        super().__init__(inputs=[Port("in", 0, feedthrough=False)])
