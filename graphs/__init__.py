"""freqsep graphs: building, validating and compiling block diagrams."""

from .graph import Connection, Graph
from .simulation import NonFiniteError, Simulation
from .validation import GraphError

_LAZY = {
    "FreqSepGraph": "builder",
    "frequency_separation": "builder",
    "region_filters": "builder",
    "FreqSepSpec": "spec",
    "RegionSpec": "spec",
    "ScheduleSpec": "spec",
    "SpecError": "spec",
}


def __getattr__(name: str):
    # The FREQ_SEPA builder needs scipy and the library; load it on first use only, so that
    # `from freqsep import blocks, graphs` stays quick.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
