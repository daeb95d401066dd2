"""Errors of the graph engine."""

from __future__ import annotations


class GraphError(ValueError):
    """An invalid graph; the message names the blocks and ports involved."""


class NonFiniteError(FloatingPointError):
    """A block produced NaN or Inf; the message names the block, the port and the sample."""
