"""freqsep graphs: building, validating and compiling block diagrams."""

from .frequency_separation import FreqSepGraph, frequency_separation, region_filters
from .graph import Connection, Graph
from .simulation import NonFiniteError, Simulation
from .spec import FreqSepSpec, RegionSpec, ScheduleSpec, SpecError
from .validation import GraphError

__all__ = [
    "Graph",
    "Connection",
    "GraphError",
    "Simulation",
    "NonFiniteError",
    "FreqSepSpec",
    "RegionSpec",
    "ScheduleSpec",
    "SpecError",
    "FreqSepGraph",
    "frequency_separation",
    "region_filters",
]
