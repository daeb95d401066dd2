"""The modal (parallel second-order) form of a SISO state-space model, and when to use it.

A dense ``n``-state realisation costs ``O(n^2)`` per sample; its modal form
``H(z) = d + sum_i S_i(z)`` (one first- or second-order section per real pole / conjugate pair)
costs ``O(n)``. The eigen-decomposition behind it can be ill-conditioned (defective poles such
as a pure delay's ``z = 0``, near pole-zero cancellations, badly scaled states), so the form is
used only where it is checked to be accurate. The one rule, used by
:func:`freqsep.library.lti.plant_block` and by the streaming simulators
(:mod:`~freqsep.library.lti.streaming`):

    *Use the modal form of a SISO state-space model with more than* :data:`MODAL_MIN_STATES`
    *states when it reproduces the dense model's first* :data:`CHECK_SAMPLES` *impulse-response
    samples to* :data:`CHECK_RTOL` *relative (max abs error over max abs response).*

python-control's ``modal_form`` needs slycot (not a dependency); this is the plain
eigenvector version plus the check.
"""

from __future__ import annotations

import numpy as np

from .discrete import DiscreteStateSpace, DiscreteTF
from .errors import LTIError

__all__ = [
    "CHECK_RTOL",
    "CHECK_SAMPLES",
    "MODAL_MIN_STATES",
    "accurate_modal_sections",
    "modal_sections",
    "reproduces",
]

#: models with at most this many states run dense (the modal form would gain little)
MODAL_MIN_STATES = 8
#: impulse-response samples compared by the accuracy rule
CHECK_SAMPLES = 4096
#: relative tolerance of the accuracy rule (max abs error / max abs response)
CHECK_RTOL = 1e-8


def reproduces(h: np.ndarray, h_ref: np.ndarray, rtol: float = CHECK_RTOL) -> bool:
    """The accuracy rule on two responses: ``max|h - h_ref| <= rtol * max|h_ref|``."""
    return bool(np.max(np.abs(h - h_ref)) <= rtol * np.max(np.abs(h_ref)))


def modal_sections(model: DiscreteStateSpace) -> tuple[np.ndarray, float]:
    """Parallel (modal) form of a SISO model: ``H(z) = d + sum_i S_i(z)``.

    From the eigen-decomposition ``A = V diag(lambda) V^-1`` with residues
    ``r_i = (C V)_i (V^-1 B)_i``: a real pole gives ``r z^-1 / (1 - lambda z^-1)``, a
    conjugate pair ``(2 Re r z^-1 - 2 Re(r conj(lambda)) z^-2) / (1 - 2 Re(lambda) z^-1 +
    |lambda|^2 z^-2)``. Returns (SOS rows (n, 6), d). Exact up to the conditioning of V;
    O(n) per sample instead of O(n^2) for the dense realisation. Raises
    ``numpy.linalg.LinAlgError`` (singular ``V``) or ``StopIteration`` (unpaired complex pole)
    where the decomposition breaks down.
    """
    if not model.is_siso:
        raise LTIError("modal_sections: only SISO models")
    lam, V = np.linalg.eig(model.A)
    left = np.linalg.solve(V, model.B[:, 0])
    res = (model.C[0] @ V) * left
    rows, used = [], np.zeros(lam.size, dtype=bool)
    order = np.argsort(-np.abs(lam.imag))
    for i in order:
        if used[i]:
            continue
        used[i] = True
        li, ri = lam[i], res[i]
        if abs(li.imag) > 1e-12 * max(1.0, abs(li)):
            j = next(j for j in order if not used[j] and abs(lam[j] - np.conj(li)) < 1e-9)
            used[j] = True
            rows.append(
                [
                    0.0,
                    2 * ri.real,
                    -2 * (ri * np.conj(li)).real,
                    1.0,
                    -2 * li.real,
                    abs(li) ** 2,
                ]
            )
        else:
            rows.append([0.0, ri.real, 0.0, 1.0, -li.real, 0.0])
    return np.array(rows), float(model.D[0, 0])


def accurate_modal_sections(model: DiscreteStateSpace) -> tuple[np.ndarray, float] | None:
    """:func:`modal_sections` of ``model`` where the rule of this module says to use them.

    ``None`` when ``model`` is not SISO, has at most :data:`MODAL_MIN_STATES` states, the
    decomposition fails, or the modal form (run as the parallel connection of its sections)
    misses the dense model's first :data:`CHECK_SAMPLES` impulse-response samples by more than
    :data:`CHECK_RTOL` relative.
    """
    from .composition import parallel

    if not (isinstance(model, DiscreteStateSpace) and model.is_siso):
        return None
    if model.n_states <= MODAL_MIN_STATES:
        return None
    try:
        rows, direct = modal_sections(model)
    except (np.linalg.LinAlgError, StopIteration):
        return None
    fs = model.fs
    modal = parallel(*[DiscreteTF(r[:3], r[3:], fs) for r in rows], DiscreteTF([direct], [1.0], fs))
    if reproduces(modal.impulse(CHECK_SAMPLES), model.impulse(CHECK_SAMPLES)):
        return rows, direct
    return None
