"""freqsep: adaptive feed-forward vibration control as block diagrams.

``from freqsep import blocks, graphs`` gives the block families and the graph compiler;
``freqsep.library`` holds filter-bank design, models, drives and evaluation.
"""

import os as _os

# Numba's on-disk caches go to the user's cache folder, not beside the installed sources (an
# installed package's folder may be read-only, and cache files left there outlive `pip
# uninstall`). Set NUMBA_CACHE_DIR yourself to choose another place.
if "NUMBA_CACHE_DIR" not in _os.environ:
    _root = _os.environ.get("FREQSEP_CACHE_DIR") or _os.path.join(
        _os.path.expanduser("~"), ".cache", "freqsep"
    )
    _os.environ["NUMBA_CACHE_DIR"] = _os.path.join(_root, "numba")

from . import blocks, graphs  # noqa: E402

__version__ = "0.1.0"

__all__ = ["blocks", "graphs", "__version__"]
