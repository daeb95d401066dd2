"""The FREQ_SEPA application: the experiment description, the diagram builder, TOML
configuration, the experiment runner and its figures.

Layers (each imports only those before it): ``blocks`` <- ``graphs`` (engine) <- ``library``
(filter banks, models, drives, scenarios, evaluation) <- ``application`` <- the CLI.
"""

from .builder import FreqSepGraph, frequency_separation, region_filters
from .compare import compare
from .spec import FreqSepSpec, RegionSpec, ScheduleSpec, SpecError, check_spec

__all__ = [
    "FreqSepGraph",
    "FreqSepSpec",
    "RegionSpec",
    "ScheduleSpec",
    "SpecError",
    "check_spec",
    "compare",
    "frequency_separation",
    "region_filters",
]
