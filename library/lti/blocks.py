"""freqsep blocks of the models: :func:`to_block`, :func:`modal_block` and :func:`plant_block`.

The library sits on top of :mod:`freqsep.blocks` (layers: blocks <- graphs <- library).
"""

from __future__ import annotations

from typing import Any

from freqsep import blocks as _blocks

from .conversions import as_model
from .discrete import DiscreteLTI, DiscreteSOS, DiscreteStateSpace, DiscreteTF
from .errors import LTIError
from .modalform import accurate_modal_sections, modal_sections

__all__ = ["modal_block", "plant_block", "to_block"]


def to_block(model: DiscreteLTI) -> _blocks.Block:
    """The model's own realisation as a block.

    ``DiscreteTF`` -> ``IIR.from_tf(num, den)`` (cascade sections), ``DiscreteSOS`` ->
    ``IIR.from_sos(sos)``, ``DiscreteStateSpace`` -> ``StateSpace(A, B, C, D)``; all at the
    model's ``fs``.
    """
    if isinstance(model, DiscreteTF):
        return _blocks.IIR.from_tf(model.num, model.den, fs=model.fs)
    if isinstance(model, DiscreteSOS):
        return _blocks.IIR.from_sos(model.sos, fs=model.fs)
    if isinstance(model, DiscreteStateSpace):
        return _blocks.StateSpace(model.A, model.B, model.C, model.D, fs=model.fs)
    raise LTIError(f"to_block: not a model of freqsep.library.lti: {type(model).__name__}")


def modal_block(
    model: DiscreteStateSpace, sections: Any = None, *, fs: float | None = None
) -> _blocks.Block:
    """``IIR.from_modes`` (parallel form) of a SISO model's modal sections.

    ``sections`` is a ``(rows, direct)`` pair from
    :func:`~freqsep.library.lti.modalform.modal_sections` (computed when omitted); ``fs``
    defaults to the model's. No accuracy check: :func:`plant_block` applies the rule.
    """
    rows, direct = modal_sections(model) if sections is None else sections
    return _blocks.IIR.from_modes(rows, fs=model.fs if fs is None else fs, direct=direct)


def plant_block(model: Any, fs: float) -> _blocks.Block:
    """The block that simulates ``model`` (anything :func:`~freqsep.library.lti.as_model`
    accepts, at ``fs``) fastest without losing accuracy.

    * A transfer function runs in direct form (``IIR.from_tf(..., form="direct")``, the
      recursion of :func:`scipy.signal.lfilter`, so a block diagram reproduces ``lfilter``).
    * A SISO state-space model with more than 8 states runs in modal (parallel second-order)
      form, ``IIR.from_modes``, O(n) per sample instead of O(n^2), when that form reproduces
      the dense model's first 4096 impulse-response samples to 1e-8 relative (the rule of
      :mod:`~freqsep.library.lti.modalform`); otherwise, and for SOS, MIMO or small models, the
      model's own realisation (:func:`to_block`: ``IIR.from_sos`` / ``StateSpace``).
    """
    m = as_model(model, fs=fs)
    if isinstance(m, DiscreteTF):
        return _blocks.IIR.from_tf(m.num, m.den, fs=fs, form="direct")
    if isinstance(m, DiscreteStateSpace):
        sections = accurate_modal_sections(m)
        if sections is not None:
            return modal_block(m, sections, fs=fs)
    return to_block(m)
