"""Discrete state-space block ``x(k+1) = A x(k) + B u(k)``, ``y(k) = C x(k) + D u(k)``."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, float_array, kernel
from .values import as_array


@kernel
def _ss_output_vec(k, p, s, u):
    C, D = p.C, p.D
    x = s.x
    v = as_array(u, s.u)
    y = s.out
    for i in range(C.shape[0]):
        acc = 0.0
        for j in range(C.shape[1]):
            acc += C[i, j] * x[j]
        for j in range(D.shape[1]):
            acc += D[i, j] * v[j]
        y[i] = acc
    return (y,)


@kernel
def _ss_output_scalar(k, p, s, u):
    C, D = p.C, p.D
    x = s.x
    v = as_array(u, s.u)
    acc = 0.0
    for j in range(C.shape[1]):
        acc += C[0, j] * x[j]
    for j in range(D.shape[1]):
        acc += D[0, j] * v[j]
    return (acc,)


@kernel
def _ss_output_vec_delayed(k, p, s):
    C = p.C
    x = s.x
    y = s.out
    for i in range(C.shape[0]):
        acc = 0.0
        for j in range(C.shape[1]):
            acc += C[i, j] * x[j]
        y[i] = acc
    return (y,)


@kernel
def _ss_output_scalar_delayed(k, p, s):
    C = p.C
    x = s.x
    acc = 0.0
    for j in range(C.shape[1]):
        acc += C[0, j] * x[j]
    return (acc,)


@kernel
def _ss_update(k, p, s, u):
    A, B = p.A, p.B
    x = s.x
    v = as_array(u, s.u)
    xn = s.x_next
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        for j in range(B.shape[1]):
            acc += B[i, j] * v[j]
        xn[i] = acc
    for i in range(A.shape[0]):
        x[i] = xn[i]


class StateSpace(Block):
    """Discrete linear system ``x(k+1) = A x(k) + B u(k)``, ``y(k) = C x(k) + D u(k)``.

    Equals ``scipy.signal.dlsim``. Ports: input ``in`` (width m = B columns; feedthrough iff
    D != 0), output ``out`` (width p = C rows). ``x0`` sets the initial state.
    """

    update_kernel = _ss_update

    def __init__(self, A, B, C, D=None, *, x0=None, fs=None) -> None:
        A = np.atleast_2d(float_array(self, "A", A))
        n = A.shape[0]
        if A.shape != (n, n):
            raise fail(self, "A", "a square matrix", A.shape)
        if not np.size(B):
            raise fail(self, "B", f"a matrix with {n} rows", B)
        B = float_array(self, "B", B)
        if B.ndim < 2 and B.size == n:  # a scalar (n = 1) or a vector of length n: one input
            B = B.reshape(n, 1)
        if B.ndim != 2 or B.shape[0] != n:
            raise fail(self, "B", f"a matrix with {n} rows", B.shape)
        C = np.atleast_2d(float_array(self, "C", C))
        if C.ndim != 2 or C.shape[1] != n:
            raise fail(self, "C", f"a matrix with {n} columns", C.shape)
        m, q = B.shape[1], C.shape[0]
        D = np.zeros((q, m)) if D is None else np.atleast_2d(float_array(self, "D", D))
        if D.shape != (q, m):
            raise fail(self, "D", f"a ({q}, {m}) matrix", D.shape)
        x = np.zeros(n) if x0 is None else float_array(self, "x0", x0, ndim=1)
        if x.shape != (n,):
            raise fail(self, "x0", f"a vector of length {n}", x.shape)
        ft = bool(np.any(D != 0.0))
        if q == 1:
            self.output_kernel = _ss_output_scalar if ft else _ss_output_scalar_delayed
        else:
            self.output_kernel = _ss_output_vec if ft else _ss_output_vec_delayed
        super().__init__(
            inputs=[Port("in", m, feedthrough=ft)],
            outputs=[Port("out", q)],
            params={"A": A, "B": B, "C": C, "D": D},
            state={"x": x, "out": np.zeros(q), "u": np.zeros(m), "x_next": np.zeros(n)},
            fs=fs,
        )
