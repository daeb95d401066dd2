"""freqsep graphs: building, validating and compiling block diagrams."""

from .graph import Connection, Graph
from .simulation import NonFiniteError, Simulation
from .validation import GraphError

__all__ = ["Graph", "Connection", "GraphError", "Simulation", "NonFiniteError"]
