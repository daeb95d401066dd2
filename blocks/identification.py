"""Subband plant identification: the SubbandIdentifier block (the paper's eq. error:ap - sys:fs)."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, float_array, kernel, positive_float, whole
from .lines import line_push, line_state
from .rls import rls_settings, rls_step


@kernel
def _regressor(s, a_now):
    # s.phi <- phi_S(k) = [e_i(k-1..k-nA), u_i(k-1..k-nB), a_i(k..k-nM+1)]. Returns nothing:
    # compiled on its own (debug mode calls it from plain Python) Numba cannot return an array
    # that came inside the record s
    el, eh, ul, uh, al, ah = s.e_line, s.e_head, s.u_line, s.u_head, s.a_line, s.a_head
    phi = s.phi
    nA, nB, nM = s.n_a[0], s.n_b[0], s.n_m[0]
    for j in range(nA):
        phi[j] = el[np.uint64(eh[0] + j)]
    for j in range(nB):
        phi[nA + j] = ul[np.uint64(uh[0] + j)]
    phi[nA + nB] = a_now
    for j in range(nM - 1):
        phi[nA + nB + 1 + j] = al[np.uint64(ah[0] + j)]


@kernel
def _copy_theta_out(s):
    # s.theta_out <- s.theta, the output theta(k-1), in a buffer the update does not modify.
    # Returns nothing: compiled on its own, Numba cannot return an array that came inside the
    # record s
    out, theta = s.theta_out, s.theta
    for i in range(theta.shape[0]):
        out[i] = theta[i]


@kernel
def _prediction_error(s, e, a):
    # s.phi <- phi_S(k); returns the a-priori error eps(k) = e(k) - theta(k-1)^T phi_S(k)
    _regressor(s, a)
    theta, phi = s.theta, s.phi
    acc = 0.0
    for i in range(theta.shape[0]):
        acc += theta[i] * phi[i]
    return e - acc


@kernel
def _ident_output(k, p, s, e, a):
    # s.phi and s.eps (the a-priori error) stay for the update kernel of the same sample, which
    # gets the same e and a
    s.eps[0] = _prediction_error(s, e, a)
    _copy_theta_out(s)
    return (s.theta_out, s.eps[0])


@kernel
def _ident_update(k, p, s, e, u, a, enable):
    if enable > 0.5:
        rls_step(s.theta, s.P, s.phi, s.eps[0], p.lam[0], p.trace_max[0], s.Pphi)
    line_push(s.e_line, s.e_head, e)
    line_push(s.u_line, s.u_head, u)
    line_push(s.a_line, s.a_head, a)


@kernel
def _ident_theta_output(k, p, s):
    _copy_theta_out(s)
    return (s.theta_out,)


@kernel
def _ident_update_lazy(k, p, s, e, u, a, enable):
    # without the error output, the regressor and the a-priori error are computed here, and only
    # while the region identifies
    if enable > 0.5:
        eps = _prediction_error(s, e, a)
        rls_step(s.theta, s.P, s.phi, eps, p.lam[0], p.trace_max[0], s.Pphi)
    line_push(s.e_line, s.e_head, e)
    line_push(s.u_line, s.u_head, u)
    line_push(s.a_line, s.a_head, a)


class SubbandIdentifier(Block):
    """RLS identification of a region's ARX model with a disturbance term.

    Model (the paper's eq. suberror with R = B/A)::

        e_i(k) = theta_A^T [e_i(k-1) .. e_i(k-nA)] + theta_B^T [u_i(k-1) .. u_i(k-nB)]
               + theta_M^T [a_i(k) .. a_i(k-nM+1)] + m(k)

    so that ``R_hat_i(z) = B(z^-1) / A(z^-1)``, ``A = 1 - sum_j theta_A,j z^-j``,
    ``B = sum_j theta_B,j z^-j``, and M is the causal part of P / S_D. theta is adapted by
    :func:`~freqsep.blocks.rls.rls_step` (eq. sys:ap - sys:fs: forgetting factor lambda_S,
    symmetric covariance update, trace(P) bounded by ``trace_max``) while ``enable > 0.5``;
    ``u_i`` is the region's share of the actuator injection u = u_A + u_E.

    Ports: inputs ``e`` (e_i, feedthrough), ``u`` (u_i, no feedthrough), ``a`` (a_i,
    feedthrough), ``enable`` (no feedthrough); outputs ``theta`` ([theta_A, theta_B, theta_M] at
    k-1, width nA+nB+nM) and ``error`` (the a-priori error eps_i(k)).

    ``error_output=False`` drops the ``error`` port: ``e`` and ``a`` are then not feedthrough,
    and the regressor and eps_i(k) are computed in the update, only while ``enable`` is on (the
    same arithmetic, so the same theta bit for bit). A graph of many regions, one identifying at
    a time, then spends nothing on the others' identifiers but their delay lines.
    """

    output_kernel = _ident_output
    update_kernel = _ident_update

    def __init__(
        self,
        n_a: int = 5,
        n_b: int = 5,
        n_m: int = 6,
        *,
        lam: float = 0.99999,
        p0: float = 1e3,
        trace_max: float | None = 1e6,
        theta0=None,
        error_output: bool = True,
        fs=None,
    ) -> None:
        self.n_a = whole(self, "n_a", n_a, 1)
        self.n_b = whole(self, "n_b", n_b, 1)
        self.n_m = whole(self, "n_m", n_m, 1)
        lam, p0, tmax = rls_settings(self, lam, p0, trace_max)
        n = self.n_a + self.n_b + self.n_m
        th = np.zeros(n) if theta0 is None else float_array(self, "theta0", theta0, ndim=1)
        if th.shape != (n,):
            raise fail(self, "theta0", f"a vector of length {n}", th.shape)
        el, eh = line_state(self.n_a)
        ul, uh = line_state(self.n_b)
        al, ah = line_state(self.n_m - 1)
        if error_output is not True and error_output is not False:
            raise fail(self, "error_output", "True or False", error_output)
        self.error_output = error_output
        if not error_output:
            self.output_kernel, self.update_kernel = _ident_theta_output, _ident_update_lazy
        super().__init__(
            inputs=[
                Port("e", 1, feedthrough=error_output),
                Port("u", 1, feedthrough=False),
                Port("a", 1, feedthrough=error_output),
                Port("enable", 1, feedthrough=False),
            ],
            outputs=[Port("theta", n)] + ([Port("error", 1)] if error_output else []),
            params={"lam": np.array([lam]), "trace_max": np.array([tmax])},
            state={
                "theta": th.copy(),
                "P": np.eye(n) * p0,
                "e_line": el,
                "e_head": eh,
                "u_line": ul,
                "u_head": uh,
                "a_line": al,
                "a_head": ah,
                "phi": np.zeros(n),
                "n_a": np.array([self.n_a], dtype=np.int64),
                "n_b": np.array([self.n_b], dtype=np.int64),
                "n_m": np.array([self.n_m], dtype=np.int64),
                "theta_out": th.copy(),
                "Pphi": np.zeros(n),
                "eps": np.zeros(1),  # the a-priori error, output -> update
            },
            fs=fs,
        )

    def split(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(theta_A, theta_B, theta_M)`` from a parameter vector."""
        theta = np.asarray(theta)
        return (
            theta[..., : self.n_a],
            theta[..., self.n_a : self.n_a + self.n_b],
            theta[..., self.n_a + self.n_b :],
        )

    def model_ba(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(b, a)`` of R_hat = B/A in ascending powers of z^-1 (``lfilter`` convention)."""
        tA, tB, _ = self.split(theta)
        return np.concatenate([[0.0], tB]), np.concatenate([[1.0], -tA])


@kernel
def _nlms_update(k, p, s, e, u, a, enable):
    theta = s.theta
    if enable > 0.5:
        eps = _prediction_error(s, e, a)
        phi = s.phi
        nrm = p.delta[0]
        for i in range(theta.shape[0]):
            nrm += phi[i] * phi[i]
        g = p.mu[0] * eps / nrm
        for i in range(theta.shape[0]):
            theta[i] += g * phi[i]
    line_push(s.e_line, s.e_head, e)
    line_push(s.u_line, s.u_head, u)
    line_push(s.a_line, s.a_head, a)


class NLMSIdentifier(SubbandIdentifier):
    """Drop-in variant of :class:`SubbandIdentifier` adapted by normalised LMS::

        theta(k) = theta(k-1) + mu eps(k) phi_S(k) / (delta + phi_S^T(k) phi_S(k))

    with the same regressor, ports and ``theta`` layout (no covariance). Cheaper per sample
    (O(n) instead of O(n^2)) and slower to converge on coloured subband signals.
    """

    update_kernel = _nlms_update

    def __init__(self, n_a=5, n_b=5, n_m=6, *, mu: float = 0.5, delta: float = 1e-9, fs=None):
        super().__init__(n_a, n_b, n_m, fs=fs)
        mu = positive_float(self, "mu", mu)
        if mu >= 2.0:
            raise fail(self, "mu", "in (0, 2)", mu)
        delta = positive_float(self, "delta", delta)
        self.params = {"mu": np.array([mu]), "delta": np.array([delta])}
