"""Streaming simulators: run a model chunk by chunk, at the speed of its fastest accurate form.

``simulator(model).process(u_chunk) -> y_chunk`` carries the state from one call to the next,
so processing chunks one after another equals processing their concatenation; ``reset()``
returns to zero state. Forms:

==============================  ===========================================================
model                           ``method="auto"``
==============================  ===========================================================
:class:`DiscreteTF`             :func:`scipy.signal.lfilter` with its ``zi`` state
:class:`DiscreteSOS`            :func:`scipy.signal.sosfilt` with its ``zi`` state
SISO state space, > 8 states    modal (parallel second-order) form where accurate (the rule
                                of :mod:`~freqsep.library.lti.modalform`), O(n) per sample
:func:`series`/:func:`parallel` each factor in its own form, where the result reproduces the
result                          composed model's impulse responses by the same rule
MISO state space                one SISO simulator per input column, by the same rule
otherwise                       the dense recursion of :meth:`DiscreteStateSpace.simulate`
==============================  ===========================================================

``method="dense"`` always runs the model as realised (state space: the kernel of
:meth:`DiscreteStateSpace.simulate`, so its numbers are bit-identical to ``simulate``).

The modal bank runs in one Numba kernel (:func:`~freqsep.library.lti.kernels._parallel_sos_run`)
rather than one :func:`scipy.signal.sosfilt` call per section: scipy has no parallel-form
filter, and the per-section calls were measured 6.7x slower on the benchmark's 51-section R
(2e6 samples: 0.87 s against 0.13 s; one pass over the signal per section), same numbers.
"""

from __future__ import annotations

import copy
import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.signal

from .conversions import as_model
from .discrete import DiscreteSOS, DiscreteStateSpace, DiscreteTF
from .errors import LTIError
from .kernels import _parallel_sos_run, _ss_run
from .matrices import _block_starts
from .modalform import CHECK_SAMPLES, MODAL_MIN_STATES, accurate_modal_sections, reproduces

__all__ = [
    "Simulator",
    "LfilterSimulator",
    "SosfiltSimulator",
    "ModalSimulator",
    "DenseSimulator",
    "SeriesSimulator",
    "SumSimulator",
    "simulator",
]


class Simulator:
    """A model's state and the form it runs in; ``process`` one chunk after another.

    ``n_inputs``/``n_outputs`` give the shapes: ``process(u)`` takes ``(n,)`` for one input or
    ``(n, n_inputs)``, and returns ``(n,)`` for one output of a 1-D input, else
    ``(n, n_outputs)`` (the conventions of :meth:`DiscreteStateSpace.simulate`). ``form`` names
    what runs (``"lfilter"``, ``"sosfilt"``, ``"modal"``, ``"dense"``, ``"series"``, ``"sum"``).
    """

    form = "?"
    n_inputs = 1
    n_outputs = 1

    def process(self, u: Any) -> np.ndarray:
        """Output for the next chunk ``u`` of the input (state carried over)."""
        u = np.asarray(u, dtype=np.float64)
        one_d = u.ndim == 1
        U = u.reshape(-1, 1) if one_d else u
        if U.ndim != 2 or U.shape[1] != self.n_inputs:
            raise LTIError(
                f"process: u must have shape (n, {self.n_inputs}) (or (n,) for one input), "
                f"got {u.shape}"
            )
        Y = self._run(np.ascontiguousarray(U))
        return Y[:, 0] if one_d and self.n_outputs == 1 else Y

    def reset(self) -> None:  # pragma: no cover - abstract
        """Back to zero state."""
        raise NotImplementedError

    def fresh(self) -> Simulator:
        """An independent copy at zero state."""
        new = copy.deepcopy(self)
        new.reset()
        return new

    def describe(self) -> str:
        """The form, with the forms of the parts of a composed simulator."""
        return self.form

    def _run(self, U: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


class LfilterSimulator(Simulator):
    """``scipy.signal.lfilter(b, a)`` with its ``zi`` state (``b0 = 0``, leading zeros kept)."""

    form = "lfilter"

    def __init__(self, b: Any, a: Any):
        self.b = np.asarray(b, dtype=np.float64)
        self.a = np.asarray(a, dtype=np.float64)
        self.reset()

    def reset(self) -> None:
        """Back to zero state."""
        self._zi = np.zeros(max(self.a.size, self.b.size) - 1)

    def _run(self, U: np.ndarray) -> np.ndarray:
        if U.shape[0] == 0:
            return np.zeros((0, 1))
        y, self._zi = scipy.signal.lfilter(self.b, self.a, U[:, 0], zi=self._zi)
        return y.reshape(-1, 1)


class SosfiltSimulator(Simulator):
    """``scipy.signal.sosfilt(sos)`` with its ``zi`` state."""

    form = "sosfilt"

    def __init__(self, sos: Any):
        self.sos = np.asarray(sos, dtype=np.float64)
        self.reset()

    def reset(self) -> None:
        """Back to zero state."""
        self._zi = np.zeros((self.sos.shape[0], 2))

    def _run(self, U: np.ndarray) -> np.ndarray:
        if U.shape[0] == 0:
            return np.zeros((0, 1))
        y, self._zi = scipy.signal.sosfilt(self.sos, U[:, 0], zi=self._zi)
        return y.reshape(-1, 1)


class ModalSimulator(Simulator):
    """``y = direct u + sum_i S_i u``: parallel second-order sections (one Numba pass)."""

    form = "modal"

    def __init__(self, sections: Any, direct: float):
        self.sections = np.ascontiguousarray(sections, dtype=np.float64)
        self.direct = float(direct)
        self.reset()

    def reset(self) -> None:
        """Back to zero state."""
        self._z = np.zeros((self.sections.shape[0], 2))

    def _run(self, U: np.ndarray) -> np.ndarray:
        u = np.ascontiguousarray(U[:, 0])
        return _parallel_sos_run(self.sections, self.direct, u, self._z).reshape(-1, 1)


class DenseSimulator(Simulator):
    """The realisation ``(A, B, C, D)`` as it is (block by block when ``block_sizes`` is set)."""

    form = "dense"

    def __init__(self, model: DiscreteStateSpace):
        self.A, self.B, self.C, self.D = model.A, model.B, model.C, model.D
        self.n_inputs, self.n_outputs = model.n_inputs, model.n_outputs
        self._starts = _block_starts(model.block_sizes, model.n_states)
        self.reset()

    def reset(self) -> None:
        """Back to zero state."""
        self._x = np.zeros(self.A.shape[0])

    def _run(self, U: np.ndarray) -> np.ndarray:
        y, self._x, _ = _ss_run(self.A, self.B, self.C, self.D, self._starts, U, self._x, False)
        return y


class SeriesSimulator(Simulator):
    """Parts in signal order: each part's output is the next part's input."""

    form = "series"

    def __init__(self, parts: Sequence[Simulator]):
        self.parts = list(parts)
        self.n_inputs, self.n_outputs = self.parts[0].n_inputs, self.parts[-1].n_outputs

    def reset(self) -> None:
        """Back to zero state."""
        for p in self.parts:
            p.reset()

    def describe(self) -> str:
        """The form, with the forms of the parts."""
        return "series(" + ", ".join(p.describe() for p in self.parts) + ")"

    def _run(self, U: np.ndarray) -> np.ndarray:
        for p in self.parts:
            U = np.ascontiguousarray(p._run(U))
        return U


class SumSimulator(Simulator):
    """Outputs of the parts summed; ``split=False``: every part sees the whole input (parallel),
    ``split=True``: part ``i`` sees input column ``i`` (a MISO/MIMO model by columns)."""

    form = "sum"

    def __init__(self, parts: Sequence[Simulator], split: bool = False):
        self.parts = list(parts)
        self.split = bool(split)
        self.n_inputs = len(self.parts) if split else self.parts[0].n_inputs
        self.n_outputs = self.parts[0].n_outputs

    def reset(self) -> None:
        """Back to zero state."""
        for p in self.parts:
            p.reset()

    def describe(self) -> str:
        """The form, with the forms of the parts."""
        kind = "columns" if self.split else "parallel"
        return f"{kind}(" + ", ".join(p.describe() for p in self.parts) + ")"

    def _run(self, U: np.ndarray) -> np.ndarray:
        Y = np.zeros((U.shape[0], self.n_outputs))
        for i, p in enumerate(self.parts):
            Y += p._run(np.ascontiguousarray(U[:, i : i + 1]) if self.split else U)
        return Y


_AUTO: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def simulator(model: Any, method: str = "auto") -> Simulator:
    """A streaming :class:`Simulator` of ``model`` (anything :func:`as_model` accepts) at zero
    state.

    ``method="auto"`` chooses the form as in the table of this module's docstring; the choice
    (and its accuracy checks, an eigen-decomposition and a few thousand samples of the dense
    model) is made once per model object and reused. ``method="dense"`` runs the model as
    realised.
    """
    m = as_model(model)
    if method not in ("auto", "dense"):
        raise LTIError(f"simulator: method must be 'auto' or 'dense', got {method!r}")
    if isinstance(m, DiscreteTF):
        return LfilterSimulator(m.num, m.den)
    if isinstance(m, DiscreteSOS):
        return SosfiltSimulator(m.sos)
    if not isinstance(m, DiscreteStateSpace):
        raise LTIError(f"simulator: unsupported model {type(m).__name__}")
    if method == "dense":
        return DenseSimulator(m)
    proto = _AUTO.get(m)
    if proto is None:
        proto = _fast_form(m) or DenseSimulator(m)
        _AUTO[m] = proto
    return proto.fresh()


def _fast_form(m: DiscreteStateSpace) -> Simulator | None:
    """A faster simulator of ``m`` that passes the accuracy rule, or ``None``."""
    if m.n_states <= MODAL_MIN_STATES:
        return None
    if m.is_siso:
        sections = accurate_modal_sections(m)
        if sections is not None:
            return ModalSimulator(*sections)
    candidate: Simulator | None = None
    if m._parts is not None:
        kind, parts = m._parts
        subs = [simulator(p, "auto") for p in parts]
        candidate = SeriesSimulator(subs) if kind == "series" else SumSimulator(subs)
    elif m.n_outputs == 1 and m.n_inputs > 1:
        cols = [simulator(m.select(0, i), "auto") for i in range(m.n_inputs)]
        if all(c.form != "dense" for c in cols):
            candidate = SumSimulator(cols, split=True)
    if candidate is None or not _reproduces_impulses(candidate, m):
        return None
    candidate.reset()
    return candidate


def _reproduces_impulses(sim: Simulator, m: DiscreteStateSpace) -> bool:
    """The rule of :mod:`~freqsep.library.lti.modalform` for every input of ``m``."""
    H = m.markov(CHECK_SAMPLES)
    for i in range(m.n_inputs):
        U = np.zeros((CHECK_SAMPLES, m.n_inputs))
        U[0, i] = 1.0
        sim.reset()
        if not reproduces(sim._run(U).reshape(CHECK_SAMPLES, -1), H[:, :, i]):
            return False
    return True
