"""Joint least-squares refinement of FREQ_SEPA's W_i (optional; see ``ScheduleSpec.joint_dwell``).

* :class:`CrossCorrelationIdentifier`: a long FIR model G of an actuator's R from the
  cross-correlation of the PES with the known white excitation (unbiased: w is independent of
  everything else in the loop).
* :class:`FIRReference`: filtered reference ``x = G a`` with that model.
* :class:`JointFxRLSController`: one FxRLS over every region's taps on the full-band PES, so
  that the W_i reach the joint least-squares optimum of the structure (the per-region FxRLS
  fits each region on its own subband error, which ignores the regions' coupling through the
  bank's transition bands).
* :class:`FxRLSFollower`: a per-region :class:`~freqsep.blocks.FxRLSController` that, while it
  does not adapt, holds the taps it is given, so that its state and ``theta`` output show the
  taps the joint controller applies.
"""

from __future__ import annotations

import numpy as np

from .base import Block, Port, kernel, positive_float, whole
from .feedforward import FxRLSController, _ctrl_update
from .lines import line_push, line_state, row_push
from .rls import rls_settings, rls_step
from .values import as_array

# -- CrossCorrelationIdentifier ---------------------------------------------------------------


@kernel
def _xcorr_output(k, p, s):
    # g_out is an output-buffer cache: recomputed only after an update changed c and s
    c, sww, out, dirty = s.c, s.sww, s.g_out, s.dirty
    if dirty[0] != 0:
        den = p.level[0] * sww[0]
        if den > 0.0:
            inv = 1.0 / den
            for j in range(c.shape[0]):
                out[j] = c[j] * inv
        dirty[0] = 0
    return (out,)


@kernel
def _xcorr_output_scalar(k, p, s):
    den = p.level[0] * s.sww[0]
    return (s.c[0] / den if den > 0.0 else 0.0,)


@kernel
def _xcorr_update(k, p, s, e, w, enable):
    c, sww, line, head = s.c, s.sww, s.w_line, s.w_head
    if enable > 0.5:
        c[0] += e * w
        for j in range(1, c.shape[0]):
            c[j] += e * line[np.uint64(head[0] + j - 1)]
        sww[0] += w * w
        s.dirty[0] = 1
    line_push(line, head, w)


class CrossCorrelationIdentifier(Block):
    """FIR model of a plant from the cross-correlation of its output with a white excitation.

    With the unit white sequence ``w`` (the excitation at the actuator is ``level w``) and the
    PES ``e``, while ``enable > 0.5``::

        c[j] += e(k) w(k - j),   j = 0 .. T-1
        s    += w(k)^2
        G[j]  = c[j] / (level s)

    ``E[e(k) w(k-j)] = level r_j`` for the plant's impulse response r, so G is an unbiased
    estimate of its first T taps (the rest of the PES is independent of w and only adds
    variance, about ``var(e) / (level^2 s)`` per tap).

    Ports: inputs ``e``, ``w``, ``enable`` (no feedthrough); output ``g`` (width T: the current
    estimate, 0 before any enabled sample).
    """

    update_kernel = _xcorr_update

    def __init__(self, taps: int = 128, level: float = 1.0, *, fs=None) -> None:
        self.taps = whole(self, "taps", taps, 1)
        self.level = positive_float(self, "level", level)
        T = self.taps
        self.output_kernel = _xcorr_output if T > 1 else _xcorr_output_scalar
        line, head = line_state(T - 1)
        super().__init__(
            inputs=[
                Port("e", 1, feedthrough=False),
                Port("w", 1, feedthrough=False),
                Port("enable", 1, feedthrough=False),
            ],
            outputs=[Port("g", T)],
            params={"level": np.array([self.level])},
            state={
                "c": np.zeros(T),
                "sww": np.zeros(1),
                "g": np.zeros(T),
                "g_out": np.zeros(T),
                "w_line": line,
                "w_head": head,
                "dirty": np.zeros(1, dtype=np.int64),
            },
            fs=fs,
        )


# -- FIRReference -----------------------------------------------------------------------------


@kernel
def _fxref_output(k, p, s, a, g, enable):
    if enable <= 0.5:
        return (0.0,)
    G = as_array(g, s.tmp)
    line, head = s.a_line, s.a_head
    acc = G[0] * a
    for j in range(1, G.shape[0]):
        acc += G[j] * line[np.uint64(head[0] + j - 1)]
    return (acc,)


@kernel
def _fxref_update(k, p, s, a, g, enable):
    line_push(s.a_line, s.a_head, a)


class FIRReference(Block):
    """Filtered reference through a FIR model given on an input::

        x(k) = sum_{j=0}^{T-1} g_j(k) a(k - j)

    (= ``scipy.signal.lfilter(g, 1, a)`` for a constant g) while ``enable > 0.5``, else 0 (the
    delay line of ``a`` is kept either way).

    Ports: inputs ``a``, ``g`` (width T) and ``enable``, all feedthrough; output ``x``.
    """

    output_kernel = _fxref_output
    update_kernel = _fxref_update

    def __init__(self, taps: int = 128, *, fs=None) -> None:
        self.taps = whole(self, "taps", taps, 1)
        line, head = line_state(self.taps - 1)
        super().__init__(
            inputs=[Port("a", 1), Port("g", self.taps), Port("enable", 1)],
            outputs=[Port("x", 1)],
            state={"a_line": line, "a_head": head, "tmp": np.zeros(1)},
            fs=fs,
        )


# -- JointFxRLSController ---------------------------------------------------------------------


@kernel
def _joint_u(th, av, al, ah, nq, out):
    # u_i = th_i^T [a_i(k), ..., a_i(k-nq+1)], summed in the order of FxRLSController
    for i in range(av.shape[0]):
        acc = 0.0
        acc += th[i * nq] * av[i]
        for j in range(1, nq):
            acc += th[i * nq + j] * al[i, ah[i] + j - 1]
        out[i] = acc
    m = th.shape[0]
    n = av.shape[0]
    for q in range(m):
        out[n + q] = th[q]
        out[n + m + q] = th[q]


@kernel
def _joint_output(k, p, s, a, theta_init):
    nq = p.n_q[0]
    av = as_array(a, s.tmp_a)
    out = s.out
    if s.started[0] > 0:
        _joint_u(s.theta, av, s.a_lines, s.a_heads, nq, out)
    else:
        _joint_u(as_array(theta_init, s.tmp_theta), av, s.a_lines, s.a_heads, nq, out)
    return (out,)


@kernel
def _joint_update(k, p, s, a, x, e, enable, theta_init):
    theta, P, phi, Pphi, started = s.theta, s.P, s.phi, s.Pphi, s.started
    al, ah, xl, xh = s.a_lines, s.a_heads, s.x_lines, s.x_heads
    n_reg, nq = p.n_reg[0], p.n_q[0]
    av = as_array(a, s.tmp_a)
    xv = as_array(x, s.tmp_x)
    if enable > 0.5:
        if started[0] == 0:
            ti = as_array(theta_init, s.tmp_theta)
            for q in range(theta.shape[0]):
                theta[q] = ti[q]
            started[0] = 1
        for i in range(n_reg):
            phi[i * nq] = xv[i]
            for j in range(1, nq):
                phi[i * nq + j] = xl[i, xh[i] + j - 1]
        rls_step(theta, P, phi, -e, p.lam[0], p.trace_max[0], Pphi)
    for i in range(n_reg):
        row_push(al, ah, i, av[i])
        row_push(xl, xh, i, xv[i])


class JointFxRLSController(Block):
    """One filtered-x RLS over every region's FIR feed-forward ``W_i`` on the full-band PES.

    Outputs ``u_i(k) = theta_i^T [a_i(k), ..., a_i(k-nQ+1)]``. While ``enable > 0.5``, with
    ``phi(k) = [x_0(k..k-nQ+1), ..., x_{N-1}(k..k-nQ+1)]`` and theta = [theta_0, ...]::

        theta(k) = theta(k-1) - F phi e(k) / (lambda + phi^T F phi)
        F <- (F - F phi phi^T F / (lambda + phi^T F phi)) / lambda     (trace(F) bounded)

    (:func:`~freqsep.blocks.rls.rls_step` on the target ``-e``, the sign convention of
    :class:`~freqsep.blocks.FxRLSController`), F = ``p0`` I at the start. Before the first
    enabled sample the block applies the taps on its ``theta_init`` input (the per-region
    controllers' taps, copied every sample), so that the loop is the per-region one; at the
    first enabled sample theta starts from ``theta_init`` (warm start); once ``enable`` drops
    again theta holds (frozen).

    Ports: inputs ``a`` (width N: [a_0 .. a_{N-1}], feedthrough), ``x`` (width N: filtered
    references, no feedthrough), ``e`` (full-band PES, no feedthrough), ``enable`` (no
    feedthrough), ``theta_init`` (width N nQ, feedthrough); outputs ``u0`` .. ``u{N-1}``,
    ``theta`` (width N nQ) and ``theta0`` .. ``theta{N-1}`` (width nQ each): the taps in use.
    """

    output_kernel = _joint_output
    update_kernel = _joint_update
    packed_outputs = True

    def __init__(
        self,
        n_regions: int,
        n_q: int = 4,
        *,
        lam: float = 0.99999,
        p0: float = 1e2,
        trace_max: float | None = 1e6,
        fs=None,
    ) -> None:
        self.n_regions = whole(self, "n_regions", n_regions, 1)
        self.n_q = whole(self, "n_q", n_q, 1)
        lam, p0, tmax = rls_settings(self, lam, p0, trace_max)
        N, nq = self.n_regions, self.n_q
        n = N * nq
        m = 2 * max(nq - 1, 1)
        super().__init__(
            inputs=[
                Port("a", N),
                Port("x", N, feedthrough=False),
                Port("e", 1, feedthrough=False),
                Port("enable", 1, feedthrough=False),
                Port("theta_init", n),
            ],
            outputs=[Port(f"u{i}", 1) for i in range(N)]
            + [Port("theta", n)]
            + [Port(f"theta{i}", nq) for i in range(N)],
            params={
                "lam": np.array([lam]),
                "trace_max": np.array([tmax]),
                "n_reg": np.array([N], dtype=np.int64),
                "n_q": np.array([nq], dtype=np.int64),
            },
            state={
                "theta": np.zeros(n),
                "P": np.eye(n) * p0,
                "a_lines": np.zeros((N, m)),
                "a_heads": np.zeros(N, dtype=np.int64),
                "x_lines": np.zeros((N, m)),
                "x_heads": np.zeros(N, dtype=np.int64),
                "phi": np.zeros(n),
                "Pphi": np.zeros(n),
                "out": np.zeros(N + 2 * n),
                "started": np.zeros(1, dtype=np.int64),
                "tmp_a": np.zeros(1),
                "tmp_theta": np.zeros(1),
                "tmp_x": np.zeros(1),
            },
            fs=fs,
        )


# -- FxRLSFollower ----------------------------------------------------------------------------


@kernel
def _follow_update(k, p, s, a, x, e, enable, excited, theta_joint):
    if not enable > 0.5:
        theta = s.theta
        tj = as_array(theta_joint, s.tmp)
        for j in range(theta.shape[0]):
            theta[j] = tj[j]
    _ctrl_update(k, p, s, a, x, e, enable, excited)


class FxRLSFollower(FxRLSController):
    """:class:`~freqsep.blocks.FxRLSController` that, while not adapting, takes given taps::

        enable > 0.5:  theta_Q <- the FxRLS step of FxRLSController
        otherwise:     theta_Q <- theta_joint(k)

    Wired to its own taps (as the :class:`JointFxRLSController`'s ``theta{i}`` output is before
    the joint phase) the copy changes nothing; during and after the joint phase its state and
    ``theta`` output are the joint controller's taps of region i (one sample later).

    Ports: those of FxRLSController plus ``theta_joint`` (width nQ, no feedthrough).
    """

    update_kernel = _follow_update

    def __init__(self, n_q: int = 4, **kw) -> None:
        super().__init__(n_q, **kw)
        self.inputs = self.inputs + (Port("theta_joint", self.n_q, feedthrough=False),)
        self.state["tmp"] = np.zeros(1)  # theta_joint as an array when n_q == 1 (s.tmp)
