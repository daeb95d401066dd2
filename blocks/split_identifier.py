"""SplitRLSIdentifier: the region's ARX model with its plant part [A, B] and its disturbance part
M identified by two RLS updates, each with its own forgetting factor and covariance."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, float_array, kernel, positive_float, whole
from .lines import line_push, line_state
from .rls import rls_step


@kernel
def _split_regressors(s, a_now):
    # phi_ab = [e_i(k-1..k-nA), u_i(k-1..k-nB)], phi_m = [a_i(k), a_i(k-1..k-nM+1)]
    el, eh, ul, uh, al, ah = s.e_line, s.e_head, s.u_line, s.u_head, s.a_line, s.a_head
    pab, pm = s.phi_ab, s.phi_m
    nA, nB, nM = s.n_a[0], s.n_b[0], pm.shape[0]
    for j in range(nA):
        pab[j] = el[np.uint64(eh[0] + j)]
    for j in range(nB):
        pab[nA + j] = ul[np.uint64(uh[0] + j)]
    pm[0] = a_now
    for j in range(nM - 1):
        pm[1 + j] = al[np.uint64(ah[0] + j)]


@kernel
def _split_prediction(s):
    th, n_ab = s.theta, s.phi_ab.shape[0]
    acc = 0.0
    for j in range(n_ab):
        acc += th[j] * s.phi_ab[j]
    for j in range(s.phi_m.shape[0]):
        acc += th[n_ab + j] * s.phi_m[j]
    return acc


@kernel
def _split_output(k, p, s, e, a):
    _split_regressors(s, a)
    out, th = s.theta_out, s.theta
    for j in range(th.shape[0]):
        out[j] = th[j]
    return (out, e - _split_prediction(s))


@kernel
def _split_update(k, p, s, e, u, a, enable):
    if enable > 0.5:
        _split_regressors(s, a)
        eps = e - _split_prediction(s)
        n_ab = s.phi_ab.shape[0]
        th_ab = s.theta[:n_ab]  # views: the steps update theta in place
        th_m = s.theta[n_ab:]
        rls_step(th_ab, s.P_ab, s.phi_ab, eps, p.lam_ab[0], p.trace_max_ab[0], s.Pphi_ab)
        rls_step(th_m, s.P_m, s.phi_m, eps, p.lam_m[0], p.trace_max_m[0], s.Pphi_m)
    line_push(s.e_line, s.e_head, e)
    line_push(s.u_line, s.u_head, u)
    line_push(s.a_line, s.a_head, a)


class SplitRLSIdentifier(Block):
    """Region ARX identification with the plant part and the disturbance part adapted apart.

    Model (as :class:`~freqsep.blocks.SubbandIdentifier`)::

        e_i(k) = theta_A^T [e_i(k-1) .. e_i(k-nA)] + theta_B^T [u_i(k-1) .. u_i(k-nB)]
               + theta_M^T [a_i(k) .. a_i(k-nM+1)] + m(k)

    While ``enable > 0.5`` both parts take one RLS step (:func:`~freqsep.blocks.rls.rls_step`)
    on the same a-priori error ``eps = e_i - theta^T phi``: ``[theta_A, theta_B]`` with
    forgetting factor ``lam_ab`` and covariance ``P_ab`` (initially ``p0_ab`` I, trace bounded
    by ``trace_max_ab``), ``theta_M`` with ``lam_m``, ``P_m`` (``p0_m`` I, ``trace_max_m``).
    That is RLS with a block-diagonal covariance: the cross terms between the parts are not
    kept. The authors' MATLAB prototype identifies this way (``FAB = 1e8 I``, ``FM = 1e6 I``,
    ``LambdaAB = 1 - 1e-5``, ``LambdaM = 1 - 1e-4``).

    Ports, the ``theta`` layout ``[theta_A, theta_B, theta_M]``, :meth:`split` and
    :meth:`model_ba` are those of :class:`~freqsep.blocks.SubbandIdentifier`, so it is a
    drop-in replacement. ``theta0``: initial parameters (default zeros).
    """

    output_kernel = _split_output
    update_kernel = _split_update

    def __init__(
        self,
        n_a: int = 5,
        n_b: int = 5,
        n_m: int = 6,
        *,
        lam_ab: float = 0.99999,
        lam_m: float = 0.9999,
        p0_ab: float = 1e3,
        p0_m: float = 1e3,
        trace_max_ab: float | None = 1e6,
        trace_max_m: float | None = 1e6,
        theta0=None,
        fs=None,
    ) -> None:
        self.n_a = whole(self, "n_a", n_a, 1)
        self.n_b = whole(self, "n_b", n_b, 1)
        self.n_m = whole(self, "n_m", n_m, 1)
        params = {}
        for name, lam in (("lam_ab", lam_ab), ("lam_m", lam_m)):
            v = positive_float(self, name, lam)
            if v > 1.0:
                raise fail(self, name, "in (0, 1]", lam)
            params[name] = np.array([v])
        for name, tmax in (("trace_max_ab", trace_max_ab), ("trace_max_m", trace_max_m)):
            params[name] = np.array([np.inf if tmax is None else positive_float(self, name, tmax)])
        p0_ab = positive_float(self, "p0_ab", p0_ab)
        p0_m = positive_float(self, "p0_m", p0_m)
        n_ab = self.n_a + self.n_b
        n = n_ab + self.n_m
        th = np.zeros(n) if theta0 is None else float_array(self, "theta0", theta0, ndim=1)
        if th.shape != (n,):
            raise fail(self, "theta0", f"a vector of length {n}", th.shape)
        el, eh = line_state(self.n_a)
        ul, uh = line_state(self.n_b)
        al, ah = line_state(self.n_m - 1)
        super().__init__(
            inputs=[
                Port("e", 1),
                Port("u", 1, feedthrough=False),
                Port("a", 1),
                Port("enable", 1, feedthrough=False),
            ],
            outputs=[Port("theta", n), Port("error", 1)],
            params=params,
            state={
                "theta": th.copy(),
                "P_ab": np.eye(n_ab) * p0_ab,
                "P_m": np.eye(self.n_m) * p0_m,
                "e_line": el,
                "e_head": eh,
                "u_line": ul,
                "u_head": uh,
                "a_line": al,
                "a_head": ah,
                "phi_ab": np.zeros(n_ab),
                "phi_m": np.zeros(self.n_m),
                "Pphi_ab": np.zeros(n_ab),
                "Pphi_m": np.zeros(self.n_m),
                "n_a": np.array([self.n_a], dtype=np.int64),
                "n_b": np.array([self.n_b], dtype=np.int64),
                "theta_out": np.zeros(n),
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
