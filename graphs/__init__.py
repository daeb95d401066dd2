"""freqsep graphs, the engine: building, validating and compiling block diagrams.

Modules, each importing only those before it: ``errors`` <- ``diagram`` (blocks and wires)
<- ``validation`` (flat, ordered :class:`Plan`) <- ``compiler`` (one generated Numba loop) <-
``simulation`` (state, chunks, results) <- ``graph`` (:class:`Graph`: build, validate, compile).
"""

from .diagram import Connection
from .errors import GraphError, NonFiniteError
from .graph import Graph
from .simulation import Simulation
from .validation import Plan

__all__ = ["Graph", "Connection", "GraphError", "NonFiniteError", "Plan", "Simulation"]
