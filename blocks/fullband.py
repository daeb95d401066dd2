"""Full-band filtered-x feed-forward of one or more actuators from one reference (baselines).

* :class:`FullbandFxRLS`: one FIR ``W_act`` per actuator on the accelerometer ``a``, all taps
  adapted by ONE joint filtered-x RLS on the full-band PES.
* :class:`FullbandFxNLMS`: the same structure and ports, normalised LMS update.

Both use the sign convention of :class:`~freqsep.blocks.FxRLSController`: the PES is
``e = d + sum_act R_act u_act`` (the actuators' effect adds to it), so the update minimises
``e`` with a minus sign (RLS on the target ``-e``). The filtered references
``x_act = R_hat_act a`` come in on ports, one per actuator: the true ``R_act`` as an
:class:`~freqsep.blocks.IIR` on ``a`` (an oracle), or an FIR model ``g`` through
:class:`~freqsep.blocks.FIRReference` (``x(k) = sum_j g_j a(k-j)``, e.g. from
:class:`~freqsep.blocks.OnlineSecondaryPath`).

Ports of both blocks (``packed_inputs``: the kernels get the inputs as one tuple)::

    inputs   a (feedthrough), x0 .. x{n_act-1}, e, enable (no feedthrough; all width 1)
    outputs  u0 .. u{n_act-1}
"""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, kernel, nlms_step_size, positive_float, whole
from .lines import line_push, line_state, row_push
from .rls import rls_settings, rls_step


@kernel
def _fb_output(k, p, s, u):
    # u_c(k) = w_c^T [a(k), a(k-1), ..., a(k-n+1)], w_c = theta[c n : (c + 1) n]
    a = u[0]
    theta, al, ah, out = s.theta, s.a_line, s.a_head, s.u_out
    n = p.n_taps[0]
    for c in range(out.shape[0]):
        acc = theta[c * n] * a
        for j in range(1, n):
            acc += theta[c * n + j] * al[np.uint64(ah[0] + j - 1)]
        out[c] = acc
    return (out,)


@kernel
def _fb_regressor(p, s, u):
    # phi = [x_0(k), ..., x_0(k-n+1), x_1(k), ..., x_{m-1}(k-n+1)]; x_c = u[1 + c]
    phi, xl, xh = s.phi, s.x_lines, s.x_heads
    n = p.n_taps[0]
    for c in range(xh.shape[0]):
        phi[c * n] = u[1 + c]
        for j in range(1, n):
            phi[c * n + j] = xl[c, np.uint64(xh[c] + j - 1)]


@kernel
def _fb_push(s, u):
    line_push(s.a_line, s.a_head, u[0])
    for c in range(s.x_heads.shape[0]):
        row_push(s.x_lines, s.x_heads, c, u[1 + c])


@kernel
def _fb_error(p, s, u):
    # the error the update uses (after _fb_regressor): e(k), or with the modified filtered-x
    # e(k) - sum_c y_c(k) + theta(k-1)^T phi(k), y_c = u[1 + m + c]
    m = s.x_heads.shape[0]
    ny = p.n_y[0]
    e = u[1 + m + ny]
    if ny > 0:
        theta, phi = s.theta, s.phi
        for c in range(ny):
            e -= u[1 + m + c]
        for i in range(theta.shape[0]):
            e += theta[i] * phi[i]
    return e


@kernel
def _fb_rls_update(k, p, s, u):
    enable = u[2 + s.x_heads.shape[0] + p.n_y[0]]
    if enable > 0.5:
        _fb_regressor(p, s, u)
        e = _fb_error(p, s, u)
        rls_step(s.theta, s.P, s.phi, -e, p.lam[0], p.trace_max[0], s.Pphi)
    _fb_push(s, u)


@kernel
def _fb_nlms_update(k, p, s, u):
    enable = u[2 + s.x_heads.shape[0] + p.n_y[0]]
    if enable > 0.5:
        _fb_regressor(p, s, u)
        e = _fb_error(p, s, u)
        theta, phi = s.theta, s.phi
        nrm = p.delta[0]
        for i in range(phi.shape[0]):
            nrm += phi[i] * phi[i]
        g = p.mu[0] * e / nrm
        for i in range(theta.shape[0]):
            theta[i] -= g * phi[i]
    _fb_push(s, u)


def _ports(n_act: int, modified: bool) -> tuple[list[Port], list[Port]]:
    inputs = [Port("a", 1)]
    inputs += [Port(f"x{c}", 1, feedthrough=False) for c in range(n_act)]
    if modified:
        inputs += [Port(f"y{c}", 1, feedthrough=False) for c in range(n_act)]
    inputs += [Port("e", 1, feedthrough=False), Port("enable", 1, feedthrough=False)]
    return inputs, [Port(f"u{c}", 1) for c in range(n_act)]


def _common_state(n_taps: int, n_act: int) -> dict[str, np.ndarray]:
    al, ah = line_state(n_taps - 1)
    m = 2 * max(n_taps - 1, 1)
    return {
        "theta": np.zeros(n_act * n_taps),
        "phi": np.zeros(n_act * n_taps),
        "a_line": al,
        "a_head": ah,
        "x_lines": np.zeros((n_act, m)),
        "x_heads": np.zeros(n_act, dtype=np.int64),
        "u_out": np.zeros(n_act),
    }


class _Fullband(Block):
    output_kernel = _fb_output
    packed_inputs = True
    packed_outputs = True

    def _sizes(self, n_taps: int, n_act: int, modified: bool) -> None:
        self.n_taps = whole(self, "n_taps", n_taps, 1)
        self.n_act = whole(self, "n_act", n_act, 1)
        if not isinstance(modified, (bool, np.bool_)):
            raise fail(self, "modified", "True or False", modified)
        self.modified = bool(modified)

    def _sizes_params(self) -> dict[str, np.ndarray]:
        return {
            "n_taps": np.array([self.n_taps], dtype=np.int64),
            "n_y": np.array([self.n_act if self.modified else 0], dtype=np.int64),
        }

    def weights(self, theta: np.ndarray) -> list[np.ndarray]:
        """``theta`` (the state ``theta``) split into the actuators' FIR taps ``w_act``."""
        theta = np.asarray(theta, dtype=np.float64)
        return [theta[c * self.n_taps : (c + 1) * self.n_taps].copy() for c in range(self.n_act)]


class FullbandFxRLS(_Fullband):
    """Full-band FIR feed-forward of ``n_act`` actuators, adapted by one joint filtered-x RLS.

    Outputs ``u_c(k) = w_c(k-1)^T [a(k), ..., a(k-n+1)]`` (n = ``n_taps``), c = 0 .. n_act-1.
    While ``enable > 0.5``, with ``theta = [w_0, ..., w_{n_act-1}]`` (state ``theta``) and::

        phi(k)   = [x_0(k), ..., x_0(k-n+1), ..., x_{n_act-1}(k), ..., x_{n_act-1}(k-n+1)]
        theta(k) = theta(k-1) - F phi e(k) / (lambda + phi^T F phi)
        F       <- (F - F phi phi^T F / (lambda + phi^T F phi)) / lambda

    (:func:`~freqsep.blocks.rls.rls_step` on the target ``-e``, float64, ``F = p0 I`` at the
    start, ``trace(F)`` bounded by ``trace_max``). For ``e = d + sum_c R_c u_c`` and
    ``x_c = R_c a`` this is RLS on ``-d = theta^T phi``: with ``lam = 1`` and constant weights
    in the limit, theta tends to the least-squares optimum
    ``argmin sum_k (d(k) + theta^T phi(k))^2`` (:func:`~freqsep.library.evaluation.
    fullband_fir_optimum`). O((n_act n)^2) per sample.

    Ports: inputs ``a`` (feedthrough), ``x0`` .. ``x{n_act-1}`` (filtered references ``R_hat_c
    a``), ``e`` (full-band PES), ``enable`` (no feedthrough); outputs ``u0`` .. ``u{n_act-1}``.
    """

    update_kernel = _fb_rls_update

    def __init__(
        self,
        n_taps: int = 64,
        n_act: int = 1,
        *,
        lam: float = 1.0,
        p0: float = 1e2,
        trace_max: float | None = 1e6,
        modified: bool = False,
        fs=None,
    ) -> None:
        self._sizes(n_taps, n_act, modified)
        lam, p0, tmax = rls_settings(self, lam, p0, trace_max)
        n = self.n_act * self.n_taps
        inputs, outputs = _ports(self.n_act, self.modified)
        super().__init__(
            inputs=inputs,
            outputs=outputs,
            params={
                **self._sizes_params(),
                "lam": np.array([lam]),
                "trace_max": np.array([tmax]),
            },
            state={
                **_common_state(self.n_taps, self.n_act),
                "P": np.eye(n) * p0,
                "Pphi": np.zeros(n),
            },
            fs=fs,
        )


class FullbandFxNLMS(_Fullband):
    """Full-band FIR feed-forward of ``n_act`` actuators, adapted by filtered-x normalised LMS.

    The structure, ports and regressor ``phi(k)`` of :class:`FullbandFxRLS`; while
    ``enable > 0.5``::

        theta(k) = theta(k-1) - mu e(k) phi(k) / (delta + phi^T phi)

    O(n_act n) per sample; slow on a coloured reference (its convergence follows the
    eigenvalue spread of the filtered references' correlation), where the RLS is not.

    Ports: inputs ``a`` (feedthrough), ``x0`` .. ``x{n_act-1}``, ``e``, ``enable`` (no
    feedthrough); outputs ``u0`` .. ``u{n_act-1}``.
    """

    update_kernel = _fb_nlms_update

    def __init__(
        self,
        n_taps: int = 64,
        n_act: int = 1,
        *,
        mu: float = 0.01,
        delta: float = 1e-12,
        modified: bool = False,
        fs=None,
    ) -> None:
        self._sizes(n_taps, n_act, modified)
        mu = nlms_step_size(self, mu)
        delta = positive_float(self, "delta", delta)
        inputs, outputs = _ports(self.n_act, self.modified)
        super().__init__(
            inputs=inputs,
            outputs=outputs,
            params={
                **self._sizes_params(),
                "mu": np.array([mu]),
                "delta": np.array([delta]),
            },
            state=_common_state(self.n_taps, self.n_act),
            fs=fs,
        )
