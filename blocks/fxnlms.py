"""FxNLMSController: the region feed-forward W_i adapted by filtered-x normalised LMS, a drop-in
variant of :class:`~freqsep.blocks.FxRLSController` (same ports, the same ``theta``)."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, float_array, kernel, nlms_step_size, positive_float, whole
from .lines import line_dot, line_push, line_state
from .supervision import (
    DEFAULT_MARGIN_DB,
    DEFAULT_MAX_STRIKES,
    DEFAULT_REOPEN,
    DEFAULT_WINDOW,
    adapting,
    contribution,
    supervise,
    supervisor_parts,
)


@kernel
def fir_on_line_output(k, p, s, a):
    """``u = theta' [a(k), a(k-1), ...]`` (the past samples in ``s.a_line``) and ``theta``
    copied to the output ``s.theta_out``: the output of an FIR controller whose taps adapt."""
    theta, out = s.theta, s.theta_out
    for j in range(theta.shape[0]):
        out[j] = theta[j]
    return (line_dot(theta, a, s.a_line, s.a_head), out)


@kernel
def _nlms_ctrl_update(k, p, s, a, x, e, enable, excited):
    theta, al, ah, xl, xh, phi = s.theta, s.a_line, s.a_head, s.x_line, s.x_head, s.phi
    D = s.delay[0]
    y_hat = contribution(theta, x, xl, xh, D)
    if adapting(s, enable):
        nrm = p.delta[0]
        for j in range(theta.shape[0]):
            lag = D + j
            phi[j] = x if lag == 0 else xl[np.uint64(xh[0] + lag - 1)]
            nrm += phi[j] * phi[j]
        g = s.mu[0] * e / nrm
        for j in range(theta.shape[0]):
            theta[j] -= g * phi[j]
        s.count[0] += 1
        if s.count[0] >= p.decay_every[0]:
            s.count[0] = 0
            s.mu[0] *= p.decay[0]
    supervise(k, p, s, e, y_hat, excited)
    line_push(al, ah, a)
    line_push(xl, xh, x)


class FxNLMSController(Block):
    """Region FIR feed-forward ``W_i`` adapted by filtered-x normalised LMS.

    Output ``u_Qi(k) = theta_Q(k-1)^T [a_i(k), ..., a_i(k-nQ+1)]`` (as
    :class:`~freqsep.blocks.FxRLSController`). While ``enable > 0.5``::

        phi_Q(k)   = [x_i(k-D), ..., x_i(k-D-nQ+1)]
        theta_Q(k) = theta_Q(k-1) - mu(k) phi_Q e(k) / (delta + phi_Q^T phi_Q)

    with the sign convention ``e = R u + v_b + n`` of the FxRLS block and ``D`` the error's
    delay (the bank's delay for the subband error, 0 for the full-band PES). The step size
    starts at ``mu`` and is multiplied by ``decay`` after every ``decay_every`` adapting
    samples (``decay = 1``: constant; the authors' MATLAB prototype multiplies its learning
    rate by 0.98 every 500 samples on the VCM). ``theta0``: the initial taps (default zeros).
    O(nQ) per sample instead of the FxRLS's O(nQ^2), and slower on coloured references.

    Supervised as the FxRLS block (:mod:`freqsep.blocks.supervision`, the same
    ``supervisor_*`` parameters): a harmful window reverts the taps and re-opens adaptation.

    Ports: inputs ``a`` (a_i, feedthrough), ``x`` (x_i, no feedthrough), ``e`` (error, no
    feedthrough), ``enable`` (no feedthrough), ``excited`` (1.0 while an excitation is on: the
    supervisor does not judge such windows; no feedthrough); outputs ``u`` (u_Qi) and ``theta``
    (theta_Q(k-1)). State ``mu`` holds the current step size.
    """

    output_kernel = fir_on_line_output
    update_kernel = _nlms_ctrl_update

    def __init__(
        self,
        n_q: int = 4,
        *,
        mu: float = 0.1,
        delta: float = 1e-12,
        decay: float = 1.0,
        decay_every: int = 1,
        delay: int = 0,
        theta0=None,
        supervisor_window: int = DEFAULT_WINDOW,
        supervisor_margin_db: float = DEFAULT_MARGIN_DB,
        supervisor_reopen: int = DEFAULT_REOPEN,
        supervisor_max_strikes: int = DEFAULT_MAX_STRIKES,
        fs=None,
    ) -> None:
        self.n_q = whole(self, "n_q", n_q, 1)
        self.delay = whole(self, "delay", delay, 0)
        sup_params, sup_state = supervisor_parts(
            self,
            self.n_q,
            window=supervisor_window,
            margin_db=supervisor_margin_db,
            reopen=supervisor_reopen,
            max_strikes=supervisor_max_strikes,
        )
        mu = nlms_step_size(self, mu)
        delta = positive_float(self, "delta", delta)
        decay = positive_float(self, "decay", decay)
        if decay > 1.0:
            raise fail(self, "decay", "in (0, 1] (a step size that grows diverges)", decay)
        every = whole(self, "decay_every", decay_every, 1)
        th = np.zeros(self.n_q) if theta0 is None else float_array(self, "theta0", theta0, 1)
        if th.shape != (self.n_q,):
            raise fail(self, "theta0", f"a vector of n_q = {self.n_q} taps", th.shape)
        al, ah = line_state(self.n_q - 1)
        xl, xh = line_state(self.delay + self.n_q - 1)
        super().__init__(
            inputs=[
                Port("a", 1),
                Port("x", 1, feedthrough=False),
                Port("e", 1, feedthrough=False),
                Port("enable", 1, feedthrough=False),
                Port("excited", 1, feedthrough=False),
            ],
            outputs=[Port("u", 1), Port("theta", self.n_q)],
            params={
                "delta": np.array([delta]),
                "decay": np.array([decay]),
                "decay_every": np.array([every], dtype=np.int64),
                **sup_params,
            },
            state={
                **sup_state,
                "theta": th.copy(),
                "mu": np.array([mu]),
                "count": np.zeros(1, dtype=np.int64),
                "a_line": al,
                "a_head": ah,
                "x_line": xl,
                "x_head": xh,
                "phi": np.zeros(self.n_q),
                "theta_out": np.zeros(self.n_q),
                "delay": np.array([self.delay], dtype=np.int64),
            },
            fs=fs,
        )
