"""freqsep: adaptive feed-forward vibration control as block diagrams.

``from freqsep import blocks, graphs`` gives the block families and the graph compiler;
``freqsep.library`` holds filter-bank design, models, drives and evaluation.
"""

from . import blocks, graphs

__version__ = "0.1.0"

__all__ = ["blocks", "graphs", "__version__"]
