"""Errors of the graph engine."""

from __future__ import annotations


class GraphError(ValueError):
    """An invalid graph; the message names the blocks and ports involved."""


class NonFiniteError(FloatingPointError):
    """A block produced NaN or Inf; the message names the block, the port and the sample.

    ``block``, ``port`` and ``sample`` hold them for callers that explain the cause.
    """

    def __init__(
        self, message: str, *, block: str | None = None, port: str | None = None, sample: int = -1
    ) -> None:
        super().__init__(message)
        self.block, self.port, self.sample = block, port, sample
