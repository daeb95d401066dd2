"""Online secondary-path modelling (Eriksson and Allie 1989): an FIR model of an actuator's
path ``R`` to the PES from an auxiliary white excitation, adapted by NLMS while the loop runs."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, kernel, nlms_step_size, positive_float, whole
from .lines import line_push, line_state


@kernel
def _ospm_output(k, p, s):
    g, out = s.g, s.g_out
    for j in range(g.shape[0]):
        out[j] = g[j]
    return (out,)


@kernel
def _ospm_update(k, p, s, v, e, enable):
    if enable > 0.5:
        _ospm_step(p, s, v, e)
    line_push(s.v_line, s.v_head, v)


@kernel
def _ospm_step(p, s, v, e):
    # a kernel of its own, so that the update stays under the graph compiler's inlining
    # threshold (graphs.compiler.CALL_ABOVE) and is inlined, not called, at every sample
    g, vl, vh = s.g, s.v_line, s.v_head
    # phi_v(k)_j = v(k - j), j = D .. T-1 (line[h + j - 1] = v(k - j) for j >= 1)
    D = p.delay[0]
    y = 0.0
    nrm = p.delta[0]
    for j in range(D, g.shape[0]):
        vj = v if j == 0 else vl[np.uint64(vh[0] + j - 1)]
        y += g[j] * vj
        nrm += vj * vj
    c = p.mu[0] * (e - y) / nrm
    for j in range(D, g.shape[0]):
        vj = v if j == 0 else vl[np.uint64(vh[0] + j - 1)]
        g[j] += c * vj


class OnlineSecondaryPath(Block):
    """FIR model ``g`` of an actuator's path R (actuator command -> PES) from the auxiliary
    white excitation ``v`` added to that actuator's command (Eriksson's online modelling).

    ``g`` is an impulse response from lag 0, ``R_hat(z) = sum_{j=0}^{T-1} g_j z^-j``
    (T = ``n_taps``), the convention of ``scipy.signal.lfilter(g, 1, .)`` and of
    :class:`~freqsep.blocks.FIRReference`, which takes this block's output as it is. The first
    ``delay`` taps are a known pure delay and stay 0: the paper's R_V and R_M have b0 = 0, so
    the default ``delay = 1`` adapts ``g_1 .. g_{T-1}`` only, from the regressor
    ``phi_v(k) = [v(k-1), ..., v(k-T+1)]`` (``delay = 0``: ``[v(k), ..., v(k-T+1)]``). While
    ``enable > 0.5``::

        eps(k) = e(k) - sum_{j=D}^{T-1} g_j v(k-j)
        g_j   <- g_j + mu eps(k) v(k-j) / (delta + sum_{i=D}^{T-1} v(k-i)^2),   j = D .. T-1

    The rest of the PES (the vibration, the other actuators, the controller's own command) is
    uncorrelated with the independent white ``v``, so ``g`` is unbiased; it only adds gradient
    noise, which ``mu`` trades against the convergence time (about ``T / mu`` samples).

    Ports: inputs ``v`` (the excitation as added to the command), ``e`` (the full-band PES),
    ``enable`` (adapts when > 0.5, else holds), all no feedthrough; output ``g`` (width T: the
    model before sample k's update, 0 at the start).
    """

    output_kernel = _ospm_output
    update_kernel = _ospm_update

    def __init__(
        self,
        n_taps: int = 64,
        mu: float = 0.01,
        delta: float = 1e-12,
        *,
        delay: int = 1,
        fs=None,
    ) -> None:
        self.n_taps = whole(self, "n_taps", n_taps, 1)
        self.delay = whole(self, "delay", delay, 0)
        if self.delay >= self.n_taps:
            raise fail(self, "delay", f"below n_taps = {self.n_taps}", delay)
        mu = nlms_step_size(self, mu)
        delta = positive_float(self, "delta", delta)
        line, head = line_state(self.n_taps - 1)
        super().__init__(
            inputs=[
                Port("v", 1, feedthrough=False),
                Port("e", 1, feedthrough=False),
                Port("enable", 1, feedthrough=False),
            ],
            outputs=[Port("g", self.n_taps)],
            params={
                "mu": np.array([mu]),
                "delta": np.array([delta]),
                "delay": np.array([self.delay], dtype=np.int64),
            },
            state={
                "g": np.zeros(self.n_taps),
                "g_out": np.zeros(self.n_taps),
                "v_line": line,
                "v_head": head,
            },
            fs=fs,
        )
