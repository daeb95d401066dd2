"""freqsep: adaptive feed-forward vibration control as block diagrams.

``from freqsep import blocks, graphs`` gives the block families and the graph compiler;
``freqsep.library`` holds filter-bank design, models, drives and evaluation.
"""

import os as _os
import sys as _sys

# One BLAS thread unless the user says otherwise: freqsep's numerical work outside the compiled
# loop is on tall, skinny matrices (chunked QR of the bounds), where BLAS threads only contend
# with the simulation and with other processes (measured: evaluation 5.8 s with two OpenBLAS
# threads on a loaded 2-core machine, 1.3 s with one). Only effective if NumPy is not imported yet.
if "numpy" not in _sys.modules:
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        _os.environ.setdefault(_var, "1")


def _cache_module():
    """``freqsep.graphs.cache``, loaded without importing ``freqsep.graphs`` (which imports Numba).

    It uses only the standard library, and it is registered under its own name, so the graph
    compiler shares it (and its once-per-process warning).
    """
    import importlib.machinery
    import importlib.util
    import sys

    name = f"{__name__}.graphs.cache"
    if name not in sys.modules:
        folder = importlib.util.find_spec(f"{__name__}.graphs").submodule_search_locations
        spec = importlib.machinery.PathFinder.find_spec(name, list(folder))
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


# Numba's on-disk caches go to the per-user cache folder (freqsep.graphs.cache), not beside the
# installed sources (an installed package's folder may be read-only, and cache files left there
# outlive `pip uninstall`). Numba reads NUMBA_CACHE_DIR when it is imported, so this runs first.
# If that folder is not usable (not ours, writable by others, ...), NUMBA_CACHE_DIR stays unset:
# Numba then caches beside the sources if it can write there, else in its own per-user folder
# ($XDG_CACHE_HOME/numba or ~/.cache/numba); never in a shared one. Set NUMBA_CACHE_DIR yourself
# to choose another place.
if "NUMBA_CACHE_DIR" not in _os.environ:
    _numba_dir = _cache_module().numba_cache_dir()
    if _numba_dir is not None:
        _os.environ["NUMBA_CACHE_DIR"] = str(_numba_dir)

from . import blocks, graphs  # noqa: E402

graphs.cache = _cache_module()  # the import above found it loaded, so did not bind the name

__version__ = "0.1.0"

_API = ("run", "evaluate", "Result")
"""Loaded on first use (:mod:`freqsep.application.api`), so ``import freqsep`` stays quick."""


def __getattr__(name: str):
    if name in _API:
        from .application import api

        return getattr(api, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))


__all__ = ["blocks", "graphs", "run", "evaluate", "Result", "__version__"]
