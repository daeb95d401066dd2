"""Composition of discrete models in state space: :func:`series`, :func:`parallel`,
:func:`feedback`, and the pure :func:`delay`.

Each result is a :class:`~freqsep.library.lti.DiscreteStateSpace` whose ``freqresp`` evaluates
the factors (more accurate and faster than solving with the composed state matrix); series and
parallel results also remember the factors so that a streaming simulator can run each factor in
its own fast form (:mod:`~freqsep.library.lti.streaming`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .conversions import as_model
from .discrete import DiscreteLTI, DiscreteStateSpace, DiscreteTF
from .errors import LTIError
from .matrices import _parallel_abcd, _same_fs, _series_abcd

__all__ = ["series", "parallel", "feedback", "delay"]


def _ss_of(model: Any, fs: float | None = None) -> DiscreteStateSpace:
    m = as_model(model, fs=fs)
    return m.to_ss()


def _response_of(model: DiscreteLTI, f: np.ndarray) -> np.ndarray:
    """``(n_f, p, m)`` response of any model (polynomials for TF/SOS, factors for SS)."""
    if isinstance(model, DiscreteStateSpace):
        return model.response_matrix(f)
    return model.freqresp(f).reshape(-1, 1, 1)


def _common_fs(models: Sequence[DiscreteStateSpace], who: str) -> float:
    fs = models[0].fs
    for m in models[1:]:
        if not _same_fs(m.fs, fs):
            raise LTIError(f"{who}: sample rates differ ({fs:g} Hz and {m.fs:g} Hz)")
    return fs


def _abcd(m: DiscreteStateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return m.A, m.B, m.C, m.D


def series(*models: Any) -> DiscreteStateSpace:
    """``y = G_n(...G_2(G_1 u))``: models in signal order (first model sees the input)."""
    if not models:
        raise LTIError("series: need at least one model")
    originals = [as_model(m) for m in models]
    ss = [m.to_ss() for m in originals]
    fs = _common_fs(ss, "series")
    out = ss[0]
    for g in ss[1:]:
        if g.n_inputs != out.n_outputs:
            raise LTIError(f"series: {g.n_inputs} inputs cannot follow {out.n_outputs} outputs")
        out = DiscreteStateSpace(*_series_abcd(_abcd(out), _abcd(g)), fs)

    def resp(f, parts=tuple(originals)):
        h = _response_of(parts[0], f)
        for part in parts[1:]:
            h = _response_of(part, f) @ h
        return h

    result = DiscreteStateSpace(out.A, out.B, out.C, out.D, fs, None, resp)
    result._parts = ("series", tuple(originals))
    return result


def parallel(*models: Any) -> DiscreteStateSpace:
    """``y = G_1 u + G_2 u + ...`` (same input, outputs summed)."""
    if not models:
        raise LTIError("parallel: need at least one model")
    originals = [as_model(m) for m in models]
    ss = [m.to_ss() for m in originals]
    fs = _common_fs(ss, "parallel")
    m0, p0 = ss[0].n_inputs, ss[0].n_outputs
    for g in ss:
        if (g.n_inputs, g.n_outputs) != (m0, p0):
            raise LTIError("parallel: every model needs the same numbers of inputs and outputs")
    A, B, C, D, sizes = _parallel_abcd([_abcd(g) for g in ss], [g.block_sizes for g in ss])

    def resp(f, parts=tuple(originals)):
        return sum(_response_of(part, f) for part in parts)

    result = DiscreteStateSpace(A, B, C, D, fs, sizes, resp)
    result._parts = ("parallel", tuple(originals))
    return result


def feedback(G: Any, H: Any = None, sign: float = -1.0) -> DiscreteStateSpace:
    """Closed loop ``y = G (r + sign * H y)``, i.e. ``G / (1 - sign G H)``; ``H = 1`` if omitted.

    The loop ``G H`` must not be algebraic: ``I - sign * D_G D_H`` must be invertible.
    """
    g = _ss_of(G)
    h = (
        _ss_of(H, fs=g.fs)
        if H is not None
        else DiscreteStateSpace(
            np.zeros((0, 0)),
            np.zeros((0, g.n_outputs)),
            np.zeros((g.n_inputs, 0)),
            np.eye(g.n_inputs, g.n_outputs),
            g.fs,
        )
    )
    _common_fs([g, h], "feedback")
    if h.n_inputs != g.n_outputs or h.n_outputs != g.n_inputs:
        raise LTIError("feedback: H must map the outputs of G back to its inputs")
    # u = r + s*(Ch xh + Dh y); y = Cg xg + Dg u
    M = np.eye(g.n_inputs) - sign * h.D @ g.D
    try:
        Mi = np.linalg.inv(M)
    except np.linalg.LinAlgError:
        raise LTIError("feedback: algebraic loop (I - sign*D_H*D_G singular)") from None
    # u = Mi (r + s Ch xh + s Dh Cg xg)
    Ux_g = Mi @ (sign * h.D @ g.C)
    Ux_h = Mi @ (sign * h.C)
    Ur = Mi
    A = np.block(
        [
            [g.A + g.B @ Ux_g, g.B @ Ux_h],
            [h.B @ (g.C + g.D @ Ux_g), h.A + h.B @ g.D @ Ux_h],
        ]
    )
    B = np.vstack([g.B @ Ur, h.B @ g.D @ Ur])
    C = np.hstack([g.C + g.D @ Ux_g, g.D @ Ux_h])
    D = g.D @ Ur

    def resp(f, g=g, h=h, sign=float(sign)):
        Gf, Hf = _response_of(g, f), _response_of(h, f)
        eye = np.eye(g.n_outputs)[None]
        # y = G u, u = r + s H y  =>  y = (I - s G H)^-1 G r
        return np.linalg.solve(eye - sign * (Gf @ Hf), Gf)

    return DiscreteStateSpace(A, B, C, D, g.fs, None, resp)


def delay(n: int, fs: float) -> DiscreteTF:
    """Pure delay ``z^-n``."""
    n = int(n)
    if n < 0:
        raise LTIError(f"delay: n must be >= 0 samples, got {n}")
    return DiscreteTF([0.0] * n + [1.0], [1.0], fs)
