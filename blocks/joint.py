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

from .base import Block, Port, flag, kernel, positive_float, whole
from .feedforward import FxRLSController, _ctrl_update, _ctrl_update_bands
from .lines import line_dot, line_push, line_state, row_push
from .rls import rls_settings, rls_step
from .values import as_array

# -- CrossCorrelationIdentifier ---------------------------------------------------------------


@kernel
def _xcorr_output(k, p, s):
    # g_out and noise are output-buffer caches: recomputed only after an update changed a sum
    c, sww, out, dirty = s.c, s.sww, s.g_out, s.dirty
    if dirty[0] != 0:
        den = p.level[0] * sww[0]
        if den > 0.0:
            inv = 1.0 / den
            for j in range(c.shape[0]):
                out[j] = c[j] * inv
            s.noise[0] = np.sqrt(s.see[0]) * inv
        dirty[0] = 0
    return (out, s.noise[0])


@kernel
def _xcorr_output_scalar(k, p, s):
    den = p.level[0] * s.sww[0]
    if den > 0.0:
        return (s.c[0] / den, np.sqrt(s.see[0]) / den)
    return (0.0, 0.0)


@kernel
def _xcorr_step(s, e, w, ww, enable):
    # c[j] += e(k) w(k - j), s += ww; the line of w kept either way
    c, line, head = s.c, s.w_line, s.w_head
    if enable > 0.5:
        c[0] += e * w
        for j in range(1, c.shape[0]):
            c[j] += e * line[np.uint64(head[0] + j - 1)]
        s.sww[0] += ww
        s.see[0] += e * e
        s.dirty[0] = 1
    line_push(line, head, w)


@kernel
def _xcorr_update(k, p, s, e, w, enable):
    _xcorr_step(s, e, w, w * w, enable)


@kernel
def _xcorr_update_level(k, p, s, e, w, enable, x):
    # the excitation's level varies (an automatic one): s += x w = level(k) w(k)^2
    _xcorr_step(s, e, w, x * w, enable)


class CrossCorrelationIdentifier(Block):
    """FIR model of a plant from the cross-correlation of its output with a white excitation.

    With the unit white sequence ``w`` (the excitation at the actuator is ``level w``) and the
    PES ``e``, while ``enable > 0.5``::

        c[j] += e(k) w(k - j),   j = 0 .. T-1
        s    += w(k)^2
        G[j]  = c[j] / (level s)

    ``E[e(k) w(k-j)] = level r_j`` for the plant's impulse response r, so G is an unbiased
    estimate of its first T taps (the rest of the PES is independent of w and only adds
    variance, about ``var(e) / (level^2 s)`` per tap). With ``level=None`` the level may vary
    (an automatic excitation): the block reads the excitation ``x(k) = level(k) w(k)`` and
    accumulates ``s += x(k) w(k)``, ``G[j] = c[j] / s`` (unbiased while the level varies
    slowly against the plant's T-tap memory). The output ``noise`` is that standard deviation
    per tap, from ``q += e(k)^2``::

        noise = sqrt(q) / (level s)          (sqrt(q) / s with level=None)

    an upper bound in practice, since q also holds the excitation's own response. Its noise
    makes G's frequency response err by about ``sqrt(T) noise`` at every frequency.

    Ports: inputs ``e``, ``w``, ``enable`` and, with ``level=None``, ``x`` (no feedthrough);
    outputs ``g`` (width T: the current estimate, 0 before any enabled sample) and ``noise``.
    """

    update_kernel = _xcorr_update

    def state_written(self, key: str, state: dict[str, np.ndarray]) -> None:
        if key in ("c", "sww", "see"):
            state["dirty"][0] = 1  # g and noise are computed again at the next sample

    def __init__(self, taps: int = 128, level: float | None = 1.0, *, fs=None) -> None:
        self.taps = whole(self, "taps", taps, 1)
        varying = level is None
        self.level = 1.0 if varying else positive_float(self, "level", level)
        if varying:
            self.update_kernel = _xcorr_update_level
        T = self.taps
        self.output_kernel = _xcorr_output if T > 1 else _xcorr_output_scalar
        line, head = line_state(T - 1)
        super().__init__(
            inputs=[
                Port("e", 1, feedthrough=False),
                Port("w", 1, feedthrough=False),
                Port("enable", 1, feedthrough=False),
                *([Port("x", 1, feedthrough=False)] if varying else []),
            ],
            outputs=[Port("g", T), Port("noise", 1)],
            params={"level": np.array([self.level])},
            state={
                "c": np.zeros(T),
                "sww": np.zeros(1),
                "see": np.zeros(1),
                "noise": np.zeros(1),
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
    if enable <= 0.5 or (k + p.span[0] - 1) % p.every[0] >= p.span[0]:
        return (0.0,)
    return (line_dot(as_array(g, s.tmp), a, s.a_line, s.a_head),)


@kernel
def _fxref_update(k, p, s, a, g, enable):
    line_push(s.a_line, s.a_head, a)


@kernel
def _fxref_output_gated(k, p, s, a, g, enable, use):
    return _fxref_output(k, p, s, a, g, enable if use > 0.5 else 0.0)


@kernel
def _fxref_update_gated(k, p, s, a, g, enable, use):
    _fxref_update(k, p, s, a, g, enable)


class FIRReference(Block):
    """Filtered reference through a FIR model given on an input::

        x(k) = sum_{j=0}^{T-1} g_j(k) a(k - j)

    (= ``scipy.signal.lfilter(g, 1, a)`` for a constant g) while ``enable > 0.5``, else 0 (the
    delay line of ``a`` is kept either way).

    For a consumer that reads ``x`` only every ``every`` samples, ``x(k), ..., x(k-span+1)`` at
    ``k = 0 mod every`` (a :class:`JointFxRLSController` with ``every`` and ``span = n_q``), x
    is computed only at the samples with ``(k + span - 1) mod every < span`` and is 0 at the
    others: ``span / every`` of the cost.

    With ``gated=True`` a second input ``use`` must be above 0.5 too (``x`` is 0 otherwise):
    the model's own verdict, e.g. an :class:`~freqsep.blocks.IdentificationCheck`'s
    ``significant``.

    Ports: inputs ``a``, ``g`` (width T), ``enable`` and, gated, ``use``, all feedthrough;
    output ``x``.
    """

    output_kernel = _fxref_output
    update_kernel = _fxref_update

    def __init__(
        self, taps: int = 128, *, every: int = 1, span: int = 1, gated: bool = False, fs=None
    ) -> None:
        self.taps = whole(self, "taps", taps, 1)
        self.gated = flag(self, "gated", gated)
        if self.gated:
            self.output_kernel = _fxref_output_gated
            self.update_kernel = _fxref_update_gated
        self.every = whole(self, "every", every, 1)
        self.span = min(whole(self, "span", span, 1), self.every)
        line, head = line_state(self.taps - 1)
        super().__init__(
            inputs=[
                Port("a", 1),
                Port("g", self.taps),
                Port("enable", 1),
                *([Port("use", 1)] if self.gated else []),
            ],
            outputs=[Port("x", 1)],
            params={
                "every": np.array([self.every], dtype=np.int64),
                "span": np.array([self.span], dtype=np.int64),
            },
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
            acc += th[i * nq + j] * al[np.uint64(i), np.uint64(ah[i] + j - 1)]
        out[i] = acc


@kernel
def _show_taps(th, n, out):
    # the theta outputs: out[n:] = [th, th]
    m = th.shape[0]
    for q in range(m):
        out[n + q] = th[q]
        out[n + m + q] = th[q]


@kernel
def _joint_output(k, p, s, a, theta_init):
    # once started, the theta outputs are written where theta changes (_joint_update and the
    # watch's reset), not at every sample
    nq = p.n_q[0]
    av = as_array(a, s.tmp_a)
    out = s.out
    if s.started[0] > 0:
        _joint_u(s.theta, av, s.a_lines, s.a_heads, nq, out)
    else:
        ti = as_array(theta_init, s.tmp_theta)
        _joint_u(ti, av, s.a_lines, s.a_heads, nq, out)
        _show_taps(ti, av.shape[0], out)
    return (out,)


PRIOR_RIDGE = 0.01
"""The ridge of a fitted prior, as a share of the regressor power: of the mean per tap
(unwatched), or of the tap's own divided by N times its band's share of the PES (watched, see
:class:`JointFxRLSController`). Small, so that it does not slow the taps that the data excites
weakly but does (two regions sharing a peak on their boundary)."""
DIAG_GROWTH = 10.0
"""A watched controller's fitted F: no diagonal entry grows past this many times its start."""
TRACE_GROWTH = 1e3
"""With a fitted prior the covariance's trace bound is this many times its initial trace."""


@kernel(inline=False)
def invert_spd(A, out):
    """``out = A^-1`` for a symmetric positive definite ``A`` (Gauss-Jordan with partial
    pivoting; ``A`` is overwritten). Whether it was invertible (no pivot below 1e-12 of the
    largest diagonal entry)."""
    n = A.shape[0]
    big = 0.0
    for i in range(n):
        big = max(big, abs(A[i, i]))
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    if not big > 0.0:
        return False
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if not abs(A[piv, c]) > 1e-12 * big:
            return False
        if piv != c:
            for j in range(n):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
                out[c, j], out[piv, j] = out[piv, j], out[c, j]
        inv = 1.0 / A[c, c]
        for j in range(n):
            A[c, j] *= inv
            out[c, j] *= inv
        for r in range(n):
            if r != c:
                f = A[r, c]
                if f != 0.0:
                    for j in range(n):
                        A[r, j] -= f * A[c, j]
                        out[r, j] -= f * out[c, j]
    return True


@kernel
def _fill_identity(P, v):
    """``P = v I``."""
    for q in range(P.shape[0]):
        for r in range(P.shape[1]):
            P[q, r] = v if q == r else 0.0


@kernel(inline=False)
def _band_ridge(p, s, C, tr):
    """The watched controller's ridge: ``C_qq += r C_qq / (N share_b) + 1e-12 trace C`` for
    tap q of region b (see :class:`JointFxRLSController`)."""
    e2 = s.band_e2
    n_reg, nq = p.n_reg[0], p.n_q[0]
    total = 0.0
    for b in range(n_reg):
        total += e2[b]
    for q in range(C.shape[0]):
        b = q // nq
        share = e2[b] / total if total > 0.0 else 1.0 / n_reg
        share = max(share, 1e-12)
        C[q, q] += PRIOR_RIDGE * C[q, q] / (n_reg * share) + 1e-12 * tr


@kernel(inline=False)
def _bound_diagonal(s):
    # no coordinate of F grows past DIAG_GROWTH times its start (wind-up under forgetting)
    P, F0 = s.P, s.Cxx
    n = P.shape[0]
    for q in range(n):
        cap = DIAG_GROWTH * F0[q, q]
        if P[q, q] > cap > 0.0:
            c = np.sqrt(cap / P[q, q])
            for r in range(n):
                P[q, r] *= c
                P[r, q] *= c


@kernel
def _measure_prior(p, s, phi):
    # the first `prior` samples of the phase: the taps held, C = sum phi phi^T measured; then
    # the prior is fitted (_fit_prior)
    C = s.Cxx
    for q in range(phi.shape[0]):
        for r in range(phi.shape[0]):
            C[q, r] += phi[q] * phi[r]
    s.n_prior[0] += 1
    if s.n_prior[0] == p.prior[0]:
        _fit_prior(p, s, C)


@kernel(inline=False)
def _fit_prior(p, s, C):
    """F = (C + ridge)^-1 (PRIOR_RIDGE; per band when watched, _band_ridge): a prior worth the
    measured samples of data, shaped like the data; the trace bound becomes TRACE_GROWTH trace F
    (an absolute bound does not suit every signal scale); a singular C falls back to
    I n / trace C. A tap whose regressor was zero at every measured sample (its region left
    out: its reference held at zero) gets no prior at all, its row and column of F zero, so that
    no step ever moves it and its directions take no part in the inversion or the bounds.
    Cxx then holds F's start, for a reset and the diagonal bound. Runs once per phase."""
    n = C.shape[0]
    idle = s.idle
    tr = 0.0
    for q in range(n):
        tr += C[q, q]
        idle[q] = 1 if C[q, q] == 0.0 else 0
    if p.band_ridge[0] == 1:
        _band_ridge(p, s, C, tr)
    else:
        for q in range(n):
            C[q, q] += PRIOR_RIDGE * tr / n
    for q in range(n):
        if idle[q] == 1:  # its row and column are zero: a block of its own
            C[q, q] = tr / n if tr > 0.0 else 1.0
    P = s.P
    if tr > 0.0:
        s.p_init[0] = n / tr
    if not invert_spd(C, P):
        _fill_identity(P, s.p_init[0])
    for q in range(n):
        if idle[q] == 1:
            for r in range(n):
                P[q, r] = 0.0
                P[r, q] = 0.0
    for q in range(n):  # symmetric to the last bit, as rls_step needs
        for r in range(q + 1, n):
            v = 0.5 * (P[q, r] + P[r, q])
            P[q, r] = v
            P[r, q] = v
    trace = 0.0
    for q in range(n):
        trace += P[q, q]
        for r in range(n):
            C[q, r] = P[q, r]
    s.trace_cap[0] = TRACE_GROWTH * trace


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
            _show_taps(theta, n_reg, s.out)
        if k % p.every[0] == 0:
            for i in range(n_reg):
                phi[i * nq] = xv[i]
                for j in range(1, nq):
                    phi[i * nq + j] = xl[np.uint64(i), np.uint64(xh[i] + j - 1)]
            if s.n_prior[0] < p.prior[0]:
                _measure_prior(p, s, phi)
            else:
                rls_step(theta, P, phi, -e, p.lam[0], s.trace_cap[0], Pphi)
                _show_taps(theta, n_reg, s.out)
                if p.band_ridge[0] == 1:
                    _bound_diagonal(s)
    for i in range(n_reg):
        row_push(al, ah, i, av[i])
        row_push(xl, xh, i, xv[i])


ACTIVE, MUTED, OFF = 0, 1, 3
"""``watch[0]`` of a watched :class:`JointFxRLSController`: adapting and applying its taps; muted
by a PlantWatch probe (output zero, no adaptation); switched off (output zero for good)."""


@kernel
def _joint_output_watch(k, p, s, a, theta_init):
    # muted or off: no control; the taps it holds stay on the theta outputs (the followers copy
    # them: a mute at the phase's start must not make their taps, its warm start, zero)
    res = _joint_output(k, p, s, a, theta_init)
    if s.watch[0] != ACTIVE:
        out = s.out
        for q in range(p.n_reg[0]):
            out[q] = 0.0
    return res


@kernel(inline=False)
def _watch_command(p, s, c):
    """The PlantWatch's command ``c`` applied to the watch state (see
    :class:`JointFxRLSController`). Compiled on its own and called only when the command or
    the state asks for a change: inlined, it slowed every sample of the controller by about 80 ns
    (measured in a graph of its own), though it runs only at a PlantWatch's command."""
    if s.watch[0] == OFF:
        return
    if c == 1:
        s.watch[0] = MUTED
    elif (c == 2 or c == 3) and s.started[0] > 0:
        # before its phase the regions' own controllers are reset (theta_init)
        s.watch[0] = ACTIVE if c == 2 else OFF
        theta, P = s.theta, s.P
        for q in range(theta.shape[0]):
            theta[q] = 0.0
        _show_taps(theta, p.n_reg[0], s.out)
        if s.n_prior[0] >= p.prior[0] > 0:
            F0 = s.Cxx
            for q in range(P.shape[0]):
                for r in range(P.shape[1]):
                    P[q, r] = F0[q, r]
        else:
            _fill_identity(P, s.p_init[0])
    else:
        s.watch[0] = ACTIVE


@kernel
def _joint_update_watch(k, p, s, a, x, e, enable, theta_init, command, bands):
    c = int(command + 0.5)
    if c != 0 or s.watch[0] == MUTED:  # otherwise nothing changes: active stays, off stays
        _watch_command(p, s, c)
    on = enable if s.watch[0] == ACTIVE else 0.0
    if on > 0.5 and s.n_prior[0] < p.prior[0]:
        bv = as_array(bands, s.tmp_b)
        for b in range(bv.shape[0]):
            s.band_e2[b] += bv[b] * bv[b]
    _joint_update(k, p, s, a, x, e, on, theta_init)


class JointFxRLSController(Block):
    """One filtered-x RLS over every region's FIR feed-forward ``W_i`` on the full-band PES.

    Outputs ``u_i(k) = theta_i^T [a_i(k), ..., a_i(k-nQ+1)]``. While ``enable > 0.5``, with
    ``phi(k) = [x_0(k..k-nQ+1), ..., x_{N-1}(k..k-nQ+1)]`` and theta = [theta_0, ...]::

        theta(k) = theta(k-1) - F phi e(k) / (lambda + phi^T F phi)
        F <- (F - F phi phi^T F / (lambda + phi^T F phi)) / lambda     (trace(F) bounded)

    (:func:`~freqsep.blocks.rls.rls_step` on the target ``-e``, the sign convention of
    :class:`~freqsep.blocks.FxRLSController`), F = ``p0`` I at the start. With ``every = D > 1``
    the step is taken only at the samples ``k = 0 mod D``, with the forgetting factor
    ``lambda^D`` (the same memory in samples, 1/D of the cost: consecutive regressors of
    narrow-band references are nearly collinear, so the skipped equations add little); the
    references need then be computed only at ``k .. k - nQ + 1`` of those samples
    (:class:`FIRReference` with ``every = D``, ``span = nQ``). With ``p0=None`` the
    covariance is fitted to the data instead: for the first ``prior`` enabled samples the taps
    are held and ``C = sum phi phi^T`` is measured (at the step samples only), then
    ``F = (C + r (trace C / n) I)^-1``
    (``r`` = :data:`PRIOR_RIDGE`: a prior worth about ``prior`` samples of data, shaped like it,
    and bounded where the data does not excite a tap: no start transient, whatever the signals'
    scale), and the trace bound becomes :data:`TRACE_GROWTH` times its trace. A tap whose
    regressor is zero at every sample of that measurement (a region left out, its reference
    held at zero: :class:`FIRReference` ``gated``) gets a zero row and column of F: no step
    moves it, and the others' prior is the inverse of their own block, as if it were not
    there. Watched (below), the ridge is per tap and per band instead, ``r C_qq / (N share_b)``
    (``share_b``: region b's band's share of the PES power over the same samples, input
    ``bands``), and no diagonal entry of F grows past :data:`DIAG_GROWTH` times its start (row
    and column scaled: F stays symmetric positive definite). Two actuators' references differ by
    orders of magnitude (the built-in drive's MA's by about 1e6 in power), so one ridge for all
    held the VCM's taps nearly still; a band without vibration has a tiny share, so its taps
    stay near their start; and without the diagonal bound such a band's directions wound up
    under forgetting and its taps blew up. Before the first enabled sample the block applies the
    taps on its ``theta_init`` input (the per-region controllers' taps, copied every sample), so
    that the loop is the per-region one; at the first enabled sample theta starts from
    ``theta_init`` (warm start); once ``enable`` drops again theta holds (frozen).

    With ``watched=True`` a :class:`~freqsep.blocks.PlantWatch` judges the control (input
    ``command``): 1 mutes it (outputs ``u_i`` zero, no adaptation; the theta outputs show the
    taps it holds) for the PlantWatch's
    probe; once its phase began, 2 resets it (theta = 0, F as at the start, then it re-adapts)
    and 3 switches it off for good (outputs zero); before, a reset or switch-off is the regions' own
    controllers' (whose taps it applies), and its own phase still starts, once. State ``watch``:
    0 active, 1 muted, 3 off.

    Ports: inputs ``a`` (width N: [a_0 .. a_{N-1}], feedthrough), ``x`` (width N: filtered
    references, no feedthrough), ``e`` (full-band PES, no feedthrough), ``enable`` (no
    feedthrough), ``theta_init`` (width N nQ, feedthrough) and, watched, ``command`` and
    ``bands`` (width N: every region's subband PES; both no feedthrough); outputs ``u0`` ..
    ``u{N-1}``, ``theta`` (width N nQ) and ``theta0`` .. ``theta{N-1}`` (width nQ each): the
    taps in use.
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
        p0: float | None = 1e2,
        trace_max: float | None = 1e6,
        watched: bool = False,
        prior: int = 2_000,
        every: int = 1,
        fs=None,
    ) -> None:
        self.n_regions = whole(self, "n_regions", n_regions, 1)
        self.n_q = whole(self, "n_q", n_q, 1)
        self.every = whole(self, "every", every, 1)
        self.watched = flag(self, "watched", watched)
        if self.watched:
            self.output_kernel = _joint_output_watch
            self.update_kernel = _joint_update_watch
        scaled = p0 is None
        prior = whole(self, "prior", prior, 1) if scaled else 0
        lam, p0, tmax = rls_settings(self, lam, 1.0 if scaled else p0, trace_max)
        lam = lam**self.every
        prior = -(-prior // self.every)  # update samples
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
                *(
                    [Port("command", 1, feedthrough=False), Port("bands", N, feedthrough=False)]
                    if self.watched
                    else []
                ),
            ],
            outputs=[Port(f"u{i}", 1) for i in range(N)]
            + [Port("theta", n)]
            + [Port(f"theta{i}", nq) for i in range(N)],
            params={
                "lam": np.array([lam]),
                "trace_max": np.array([tmax]),
                "n_reg": np.array([N], dtype=np.int64),
                "n_q": np.array([nq], dtype=np.int64),
                "prior": np.array([prior], dtype=np.int64),
                "every": np.array([self.every], dtype=np.int64),
                "band_ridge": np.array([1 if self.watched and scaled else 0], dtype=np.int64),
            },
            state={
                "theta": np.zeros(n),
                "P": np.eye(n) * p0,
                "watch": np.zeros(1, dtype=np.int64),
                "Cxx": np.zeros((n, n) if scaled else (1, 1)),
                "idle": np.zeros(n if scaled else 1, dtype=np.int64),
                "n_prior": np.zeros(1, dtype=np.int64),
                "p_init": np.array([p0]),
                "trace_cap": np.array([tmax]),
                "band_e2": np.zeros(N),
                "tmp_b": np.zeros(1),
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
def _take_taps(s, theta_joint):
    theta = s.theta
    tj = as_array(theta_joint, s.tmp)
    for j in range(theta.shape[0]):
        theta[j] = tj[j]


@kernel
def _follow_update(k, p, s, a, x, e, enable, excited, theta_joint):
    if not enable > 0.5:
        _take_taps(s, theta_joint)
    _ctrl_update(k, p, s, a, x, e, enable, excited)


@kernel
def _follow_update_bands(
    k, p, s, a, x, e, enable, excited, bands, command, region, theta_joint, joint
):
    if joint > 0.5:
        # the joint controller drives the plant: its taps, and no supervision of them here
        _take_taps(s, theta_joint)
        line_push(s.a_line, s.a_head, a)
        line_push(s.x_line, s.x_head, x)
        return
    if not enable > 0.5:
        _take_taps(s, theta_joint)
    _ctrl_update_bands(k, p, s, a, x, e, enable, excited, bands, command, region)


class FxRLSFollower(FxRLSController):
    """:class:`~freqsep.blocks.FxRLSController` that, while not adapting, takes given taps::

        enable > 0.5:  theta_Q <- the FxRLS step of FxRLSController
        otherwise:     theta_Q <- theta_joint(k)

    Wired to its own taps (as the :class:`JointFxRLSController`'s ``theta{i}`` output is before
    the joint phase) the copy changes nothing; during and after the joint phase its state and
    ``theta`` output are the joint controller's taps of region i (one sample later).

    With the band watch (``supervisor_bands = N``) the follower supervises its region until the
    joint phase (input ``joint``, the scheduler's): while ``joint > 0.5`` it copies
    ``theta_joint`` and its supervisor neither judges nor probes (the joint controller's
    control is judged by a :class:`~freqsep.blocks.PlantWatch`).

    Ports: those of FxRLSController plus ``theta_joint`` (width nQ, no feedthrough) and, with
    the band watch, ``joint`` (no feedthrough).
    """

    update_kernel = _follow_update

    def __init__(self, n_q: int = 4, **kw) -> None:
        super().__init__(n_q, **kw)
        extra = (Port("theta_joint", self.n_q, feedthrough=False),)
        if "sup_acc" in self.state:
            self.update_kernel = _follow_update_bands
            extra += (Port("joint", 1, feedthrough=False),)
        else:
            self.update_kernel = _follow_update
        self.inputs = self.inputs + extra
        self.state["tmp"] = np.zeros(1)  # theta_joint as an array when n_q == 1 (s.tmp)
