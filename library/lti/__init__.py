"""Small discrete-time LTI models used across freqsep.

Every model is single-rate, discrete-time at a sample rate ``fs`` [Hz] and gives

* ``freqresp(f_hz) -> complex ndarray``: ``H(exp(j 2 pi f / fs))``,
* ``impulse(n)`` and ``simulate(u)`` (zero initial state; ``simulate(u, method="auto")`` runs
  the fastest accurate form),
* ``simulator(method="auto")``: a streaming simulator, ``.process(u_chunk)`` / ``.reset()``,
* ``to_block()``: the equivalent freqsep block; :func:`plant_block` the fastest accurate one,
* ``to_ss()``: a :class:`DiscreteStateSpace` realisation.

Modules
-------
:mod:`~.discrete`
    :class:`DiscreteLTI` and its realisations :class:`DiscreteTF` (lfilter coefficients,
    ``b0 = 0`` kept), :class:`DiscreteSOS`, :class:`DiscreteStateSpace` (MIMO allowed).
:mod:`~.continuous`
    :class:`ContinuousStateSpace`, the modal builder :func:`modal` (one 2 x 2 block per mode)
    and the mode-by-mode zero-order hold ``c2d``.
:mod:`~.composition`
    :func:`series`, :func:`parallel`, :func:`feedback`, :func:`delay`.
:mod:`~.conversions`
    :func:`as_model`: python-control / scipy systems, ``(b, a)`` tuples, SOS arrays.
:mod:`~.modalform`
    the modal (parallel second-order) form and the one rule for when to use it.
:mod:`~.blocks`
    :func:`plant_block`, :func:`to_block`, :func:`modal_block`.
:mod:`~.streaming`
    :func:`simulator` and the streaming simulator classes.
:mod:`~.kernels`, :mod:`~.matrices`, :mod:`~.errors`
    Numba kernels; shared checks and interconnection formulas; :class:`LTIError`.
"""

from __future__ import annotations

from .blocks import modal_block, plant_block, to_block
from .composition import delay, feedback, parallel, series
from .continuous import ContinuousStateSpace, modal
from .conversions import as_model
from .discrete import DiscreteLTI, DiscreteSOS, DiscreteStateSpace, DiscreteTF
from .errors import LTIError
from .modalform import accurate_modal_sections, modal_sections
from .streaming import Simulator, simulator

__all__ = [
    "LTIError",
    "DiscreteLTI",
    "DiscreteTF",
    "DiscreteSOS",
    "DiscreteStateSpace",
    "ContinuousStateSpace",
    "modal",
    "series",
    "parallel",
    "feedback",
    "delay",
    "as_model",
    "plant_block",
    "to_block",
    "modal_block",
    "modal_sections",
    "accurate_modal_sections",
    "simulator",
    "Simulator",
]

# private helpers of the former single module lti.py, still importable from here
from .composition import _common_fs, _response_of, _ss_of  # noqa: E402, F401
from .continuous import _expm, _zoh_pair  # noqa: E402, F401
from .conversions import _ACCEPTED, _check_dt, _descending_to_ascending  # noqa: E402, F401
from .kernels import _parallel_sos_run, _ss_run  # noqa: E402, F401
from .matrices import (  # noqa: E402, F401
    _as_matrices,
    _check_blocks,
    _check_fs,
    _freqresp_ss,
    _omega,
    _same_fs,
)
