"""Recursive least squares with forgetting: the generic RLS block."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, float_array, kernel, positive_float, whole
from .lanes import transposed_times
from .values import as_array

_DEN_FLOOR = 1e-300


@kernel(inline=False)
def rls_step(theta, P, phi, e, lam, trace_max, Pphi):
    """One symmetric RLS update in place (``e`` is the a-priori error); returns trace(P).

    The step is skipped (and -1.0 returned) when the denominator is not above 1e-300, which
    only happens if P has lost positive definiteness or phi is not finite.
    """
    n = theta.shape[0]
    # P is symmetric (every update below keeps it so, bit for bit), so P phi = P' phi is
    # accumulated column by column, sixteen or four columns at a time in vector lanes
    # (transposed_times), with no reduction inside a sum's chain; the whole square is updated
    transposed_times(P, phi, Pphi)
    den = lam
    for i in range(n):
        den += phi[i] * Pphi[i]
    if not den > _DEN_FLOOR:
        return -1.0
    g = e / den
    for i in range(n):
        theta[i] += Pphi[i] * g
    inv = 1.0 / den
    il = 1.0 / lam
    for i in range(n):
        pi = Pphi[i]
        for j in range(n):
            P[i, j] = (P[i, j] - pi * Pphi[j] * inv) * il
    tr = 0.0
    for i in range(n):
        tr += P[i, i]
    if tr > trace_max:
        c = trace_max / tr
        for i in range(n):
            for j in range(n):
                P[i, j] *= c
        tr = trace_max
    return tr


def rls_settings(block, lam, p0, trace_max) -> tuple[float, float, float]:
    """``(lam, p0, trace_max)`` of an RLS-adapted block, checked: ``lam`` in (0, 1], ``p0``
    positive, ``trace_max`` positive or ``None`` (no bound: inf). Errors name the block."""
    lam = positive_float(block, "lam", lam)
    if lam > 1.0:
        raise fail(block, "lam", "in (0, 1]", lam)
    p0 = positive_float(block, "p0", p0)
    tmax = np.inf if trace_max is None else positive_float(block, "trace_max", trace_max)
    return lam, p0, tmax


@kernel
def _rls_output(k, p, s, phi, target):
    theta = s.theta
    v = as_array(phi, s.phi)
    out = s.theta_out
    acc = 0.0
    for i in range(theta.shape[0]):
        acc += theta[i] * v[i]
        out[i] = theta[i]
    return (out, target - acc)


@kernel
def _rls_output_scalar(k, p, s, phi, target):
    theta = s.theta
    return (theta[0], target - theta[0] * phi)


@kernel
def _rls_update(k, p, s, phi, target):
    theta = s.theta
    v = as_array(phi, s.phi)
    acc = 0.0
    for i in range(theta.shape[0]):
        acc += theta[i] * v[i]
    rls_step(theta, s.P, v, target - acc, p.lam[0], p.trace_max[0], s.Pphi)


@kernel
def _rls_update_gated(k, p, s, phi, target, enable):
    if enable > 0.5:
        _rls_update(k, p, s, phi, target)


class RLS(Block):
    """Recursive least squares with exponential forgetting.

    Model ``d(k) = theta^T phi(k) + eps(k)``. With the a-priori error
    ``e(k) = d(k) - theta(k-1)^T phi(k)``::

        g(k)     = P(k-1) phi(k) / (lambda + phi^T(k) P(k-1) phi(k))
        theta(k) = theta(k-1) + g(k) e(k)
        P(k)     = (P(k-1) - g(k) phi^T(k) P(k-1)) / lambda      (kept exactly symmetric)

    and ``P`` scaled down whenever ``trace(P) > trace_max``; a step whose denominator is not
    above 1e-300 (P no longer positive definite, or a non-finite phi) is skipped.

    Ports: inputs ``phi`` (width n, feedthrough), ``target`` (feedthrough), and with
    ``gated=True`` ``enable`` (adapts when > 0.5, else holds; no feedthrough); outputs ``theta``
    (``theta(k-1)``, width n) and ``error`` (the a-priori error ``e(k)``).
    """

    def __init__(
        self,
        n_params: int,
        *,
        lam: float = 1.0,
        p0: float | np.ndarray = 1e3,
        trace_max: float | None = None,
        theta0=None,
        gated: bool = False,
        fs=None,
    ) -> None:
        n = whole(self, "n_params", n_params, 1)
        lam = positive_float(self, "lam", lam)
        if lam > 1.0:
            raise fail(self, "lam", "in (0, 1]", lam)
        P0 = float_array(self, "p0", p0)
        if P0.ndim == 0:
            if P0 <= 0:
                raise fail(self, "p0", "a positive number or a positive-definite matrix", p0)
            P0 = np.eye(n) * float(P0)
        elif P0.shape != (n, n) or not np.allclose(P0, P0.T):
            raise fail(self, "p0", f"a symmetric ({n}, {n}) matrix", P0.shape)
        elif np.linalg.eigvalsh(P0).min() <= 0:
            raise fail(self, "p0", "a positive-definite matrix", np.linalg.eigvalsh(P0))
        tmax = np.inf if trace_max is None else positive_float(self, "trace_max", trace_max)
        th = np.zeros(n) if theta0 is None else float_array(self, "theta0", theta0, ndim=1)
        if th.shape != (n,):
            raise fail(self, "theta0", f"a vector of length {n}", th.shape)
        self.output_kernel = _rls_output if n > 1 else _rls_output_scalar
        self.update_kernel = _rls_update_gated if gated else _rls_update
        inputs = [Port("phi", n), Port("target", 1)]
        if gated:
            inputs.append(Port("enable", 1, feedthrough=False))
        super().__init__(
            inputs=inputs,
            outputs=[Port("theta", n), Port("error", 1)],
            params={"lam": np.array([lam]), "trace_max": np.array([tmax])},
            state={
                "theta": th.copy(),
                "P": P0.copy(),
                "theta_out": np.zeros(n),
                "phi": np.zeros(1),
                "Pphi": np.zeros(n),
            },
            fs=fs,
        )
