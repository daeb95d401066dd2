"""Arithmetic blocks: Gain (scalar or matrix) and Sum (signed sum)."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, flag, float_array, kernel, whole
from .values import as_array


@kernel
def _gain_scalar(k, p, s, u):
    return (p.k[0, 0] * u,)


@kernel
def _gain_elementwise(k, p, s, u):
    g = p.k[0, 0]
    y = s.out
    for i in range(y.shape[0]):
        y[i] = g * u[i]
    return (y,)


@kernel
def _gain_matrix_vec(k, p, s, u):
    K = p.k
    x = as_array(u, s.tmp)
    y = s.out
    for i in range(K.shape[0]):
        acc = 0.0
        for j in range(K.shape[1]):
            acc += K[i, j] * x[j]
        y[i] = acc
    return (y,)


@kernel
def _gain_matrix_scalar(k, p, s, u):
    K = p.k
    x = as_array(u, s.tmp)
    acc = 0.0
    for j in range(K.shape[1]):
        acc += K[0, j] * x[j]
    return (acc,)


class Gain(Block):
    """Gain ``y(k) = K u(k)``: a scalar ``K`` acts elementwise, a matrix ``K`` (m x n) maps
    width n to width m.

    Ports: input ``in`` (feedthrough), output ``out``.
    """

    update_kernel = None

    def __init__(self, k, *, width: int | None = None, fs=None) -> None:
        K = float_array(self, "k", k)
        if K.ndim == 0:
            w = 1 if width is None else whole(self, "width", width, 1)
            n_in = n_out = w
            self.output_kernel = _gain_scalar if w == 1 else _gain_elementwise
            K = K.reshape(1, 1)
        elif K.ndim == 2:
            n_out, n_in = K.shape
            if width is not None and whole(self, "width", width, 1) != n_in:
                raise fail(self, "width", f"{n_in} (columns of k)", width)
            self.output_kernel = _gain_matrix_scalar if n_out == 1 else _gain_matrix_vec
        else:
            raise fail(self, "k", "a scalar or a 2-D matrix", k)
        super().__init__(
            inputs=[Port("in", n_in)],
            outputs=[Port("out", n_out)],
            params={"k": K},
            state={"out": np.zeros(n_out), "tmp": np.zeros(1)},
            fs=fs,
        )


@kernel
def _sum_scalar(k, p, s, u):
    sg = p.signs
    acc = 0.0
    for j in range(len(u)):
        if sg[j] > 0.0:
            acc += u[j]
        else:
            acc -= u[j]
    return (acc,)


@kernel
def _sum_pp(k, p, s, u):
    return (u[0] + u[1],)


@kernel
def _sum_pm(k, p, s, u):
    return (u[0] - u[1],)


@kernel
def _sum_mp(k, p, s, u):
    return (u[1] - u[0],)


@kernel
def _sum_vector(k, p, s, u):
    sg = p.signs
    y = s.out
    y[:] = 0.0
    for j in range(len(u)):
        x = u[j]
        g = sg[j]
        for i in range(y.shape[0]):
            y[i] += g * x[i]
    return (y,)


@kernel
def _sum_vector_revised(k, p, s, u, revision):
    # out is an output-buffer cache: summed again only when the inputs' revision changed
    if revision != s.revision[0]:
        s.revision[0] = revision
        _sum_vector(k, p, s, u)
    return (s.out,)


class Sum(Block):
    """Signed sum ``y(k) = sum_j sign_j u_j(k)``, signs given as a string such as ``"+-"``.

    With ``revised=True`` (vectors only) the block also reads ``revision``, a number that its
    driver changes whenever any of the inputs may have changed (a sum of the producers'
    change counters, for example :class:`~freqsep.blocks.DelaylessRegionFxRLS`'s ``revision``
    outputs), and sums again only at the samples where it differs from the last one seen: the
    same ``y``, for inputs that change at a few samples only (adaptive taps).

    Ports: inputs ``in0``, ``in1``, ... (feedthrough, all of ``width``) and, revised,
    ``revision`` (feedthrough); output ``out``.
    """

    update_kernel = None
    packed_inputs = True

    def __init__(
        self, signs: str = "++", *, width: int = 1, revised: bool = False, fs=None
    ) -> None:
        if not isinstance(signs, str) or not signs or set(signs) - {"+", "-"}:
            raise fail(self, "signs", "a non-empty string of '+' and '-' such as '+-'", signs)
        w = whole(self, "width", width, 1)
        self.revised = flag(self, "revised", revised)
        if self.revised and w == 1:
            raise fail(self, "revised", "False for scalar inputs (width 1)", revised)
        self.signs = signs
        two = {"++": _sum_pp, "+-": _sum_pm, "-+": _sum_mp}
        if w == 1:
            self.output_kernel = two.get(signs, _sum_scalar)
        else:
            self.output_kernel = _sum_vector_revised if self.revised else _sum_vector
        state = {"out": np.zeros(w)}
        if self.revised:
            self.packed_count = len(signs)
            state["revision"] = np.array([-1.0])  # before any revision: sum at the first sample
        super().__init__(
            inputs=[Port(f"in{j}", w) for j in range(len(signs))]
            + ([Port("revision", 1)] if self.revised else []),
            outputs=[Port("out", w)],
            params={"signs": np.array([1.0 if c == "+" else -1.0 for c in signs])},
            state=state,
            fs=fs,
        )
