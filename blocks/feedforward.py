"""Feed-forward blocks of FREQ_SEPA: FilteredReference (eq. xi) and FxRLSController (eq. uQi,
ctrl:tha, ctrl:fq)."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, flag, kernel, positive_float, whole
from .lines import line_push, line_state
from .rls import rls_settings, rls_step
from .supervision import (
    DEFAULT_MARGIN_DB,
    DEFAULT_MAX_STRIKES,
    DEFAULT_REOPEN,
    DEFAULT_SPILL_MARGIN_DB,
    DEFAULT_WINDOW,
    adapting,
    adapting_bands,
    band_watch_ports,
    contribution,
    supervise,
    supervise_bands,
    supervisor_parts,
)

MAX_POLE_RADIUS = 0.9995
"""Default bound on the pole radius of a model the filtered reference filters through (a pole
at 0.9995 is a resonance of about fs * 1.6e-4 Hz bandwidth: 6.6 Hz at 41,760 Hz)."""


@kernel
def _xref_value(s, th):
    # x(k) = sum_j thB_j a(k-j) + sum_j thA_j x(k-j), j >= 1 (B terms first, then A terms)
    al, ah, xl, xh = s.a_line, s.a_head, s.x_line, s.x_head
    n_a, n_b = s.n_a[0], s.n_b[0]
    acc = 0.0
    for j in range(n_b):
        acc += th[n_a + j] * al[np.uint64(ah[0] + j)]
    for j in range(n_a):
        acc += th[j] * xl[np.uint64(xh[0] + j)]
    return acc


@kernel(inline=False)
def schur_stable(th, n_a, radius, work):
    """Whether every root of ``A(z) = 1 - sum_{j=1}^{n_a} th_j z^-j`` lies inside
    ``|z| < radius`` (Schur-Cohn step-down on ``A(radius z)``: all reflection coefficients of
    magnitude below 1). ``work`` holds ``n_a + 1`` values; a non-finite ``th`` is unstable.

    Compiled on its own (called, not inlined): it runs only when the model changed, and
    inlined it was the largest kernel at eight call sites of a four-region graph."""
    scale = 1.0
    work[0] = 1.0
    for j in range(1, n_a + 1):
        scale /= radius
        work[j] = -th[j - 1] * scale
    m = n_a
    while m > 0:
        kk = work[m]
        if not abs(kk) < 1.0:  # also False for NaN
            return False
        den = 1.0 - kk * kk
        for j in range(1, m // 2 + 1):
            i = m - j
            if j < i:
                aj = work[j]
                ai = work[i]
                work[j] = (aj - kk * ai) / den
                work[i] = (ai - kk * aj) / den
            else:
                work[j] = work[j] / (1.0 + kk)
        m -= 1
    return True


@kernel
def _verdict(p, s, theta):
    """0: ``theta``'s plant part [theta_A, theta_B] is the model accepted last (a region that
    does not identify keeps its theta; theta_M does not enter x); 1: a new model that passes the
    test; 2: a model to reject."""
    model = s.model
    changed = False
    for j in range(model.shape[0]):  # no early exit: the comparisons run side by side
        changed |= theta[j] != model[j]
    if not changed:
        return 0
    return 1 if schur_stable(theta, s.n_a[0], p.radius[0], s.work) else 2


@kernel
def _xref_b_only(s, th):
    # x(k) = sum_j thB_j a(k-j), j >= 1: the model's numerator as an FIR (always stable)
    al, ah = s.a_line, s.a_head
    n_a, n_b = s.n_a[0], s.n_b[0]
    acc = 0.0
    for j in range(n_b):
        acc += th[n_a + j] * al[np.uint64(ah[0] + j)]
    return acc


@kernel
def _xref_output(k, p, s, theta):
    # the identifier's model if its poles lie inside radius p.radius, else the last one that did;
    # the verdict and x(k) are kept in s.pending for the update kernel of the same sample, which
    # gets the same theta (so the Schur-Cohn test and the filter run once per sample)
    if p.b_only[0] > 0.5:
        x = _xref_b_only(s, theta)
        s.pending[0] = x
        s.pending[1] = 0.0
        return (x,)
    verdict = _verdict(p, s, theta)
    x = _xref_value(s, theta) if verdict < 2 else _xref_value(s, s.model)
    s.pending[0] = x
    s.pending[1] = verdict
    return (x,)


@kernel
def _xref_output_held(k, p, s, theta, hold):
    # held: x = 0 and nothing kept; released: the lines restart from zero, as at sample 0
    if hold > 0.5:
        s.held[0] = 1
        return (0.0,)
    if s.held[0] == 1:
        s.held[0] = 0
        s.a_line[:] = 0.0
        s.x_line[:] = 0.0
    return _xref_output(k, p, s, theta)


@kernel
def _xref_update_held(k, p, s, a, theta, hold):
    if s.held[0] == 0:
        _xref_update(k, p, s, a, theta)


@kernel
def _xref_update(k, p, s, a, theta):
    verdict = s.pending[1]
    if verdict == 1.0:
        for j in range(s.model.shape[0]):
            s.model[j] = theta[j]
    elif verdict == 2.0:
        s.rejected[0] += 1
    line_push(s.a_line, s.a_head, a)
    line_push(s.x_line, s.x_head, s.pending[0])


class FilteredReference(Block):
    """Filtered reference ``x_i = R_hat_i a_i`` with the identifier's current model (eq. xi)::

        x_i(k) = sum_{j=1}^{nB} theta_B,j a_i(k-j) + sum_{j=1}^{nA} theta_A,j x_i(k-j)

    ``theta`` is the :class:`~freqsep.blocks.identification.SubbandIdentifier` output
    ``[theta_A, theta_B, theta_M]`` (its a-priori value theta(k-1)).

    Stable by construction: a model whose A has a root at or outside ``|z| = max_pole_radius``
    (:func:`schur_stable`) is never used; the block filters with the last model that passed
    (initially theta = 0: x = 0) and counts the samples it rejected (state ``rejected``).
    Rejecting the update, rather than reflecting the offending roots, keeps the model the
    identifier actually fitted, and costs one Schur-Cohn test (about n_a^2 operations) per
    sample. ``b_only=True`` filters through the numerator alone, ``x_i(k) = sum_j theta_B,j
    a_i(k-j)`` (an FIR, stable for any theta: the authors' MATLAB prototype does this); the
    README's "Safety" section compares the two on the robustness cases.

    ``hold=True`` adds an input ``hold`` for a reference that is not read for a while (the
    joint phase, in which a :class:`~freqsep.blocks.JointFxRLSController` drives the plant
    with its own references): while ``hold > 0.5`` the output is 0 and the block neither
    filters nor keeps its lines; once released it starts again from zero lines, as at the
    start of the run.

    Ports: inputs ``a`` (a_i, no feedthrough), ``theta`` (width nA+nB+nM, feedthrough) and,
    with ``hold=True``, ``hold`` (feedthrough); output ``x``.
    """

    output_kernel = _xref_output
    update_kernel = _xref_update

    def __init__(
        self,
        n_a: int = 5,
        n_b: int = 5,
        n_m: int = 6,
        *,
        max_pole_radius: float = MAX_POLE_RADIUS,
        b_only: bool = False,
        hold: bool = False,
        fs=None,
    ) -> None:
        self.b_only = flag(self, "b_only", b_only)
        self.hold = flag(self, "hold", hold)
        if self.hold:
            self.output_kernel = _xref_output_held
            self.update_kernel = _xref_update_held
        self.n_a = whole(self, "n_a", n_a, 1)
        self.n_b = whole(self, "n_b", n_b, 1)
        self.n_m = whole(self, "n_m", n_m, 1)
        radius = positive_float(self, "max_pole_radius", max_pole_radius)
        if radius > 1.0:
            raise fail(self, "max_pole_radius", "in (0, 1]", max_pole_radius)
        al, ah = line_state(self.n_b)
        xl, xh = line_state(self.n_a)
        super().__init__(
            inputs=[
                Port("a", 1, feedthrough=False),
                Port("theta", self.n_a + self.n_b + self.n_m),
                *([Port("hold", 1)] if self.hold else []),
            ],
            outputs=[Port("x", 1)],
            state={
                "a_line": al,
                "a_head": ah,
                "x_line": xl,
                "x_head": xh,
                "n_a": np.array([self.n_a], dtype=np.int64),
                "n_b": np.array([self.n_b], dtype=np.int64),
                "model": np.zeros(self.n_a + self.n_b),  # [theta_A, theta_B] in use
                "work": np.zeros(self.n_a + 1),
                "rejected": np.zeros(1, dtype=np.int64),
                "pending": np.zeros(2),  # x(k) and the verdict on theta, output -> update
                "held": np.zeros(1, dtype=np.int64),
            },
            params={
                "radius": np.array([radius]),
                "b_only": np.array([1.0 if self.b_only else 0.0]),
            },
            fs=fs,
        )


@kernel
def _ctrl_output(k, p, s, a):
    theta, al, ah, out = s.theta, s.a_line, s.a_head, s.theta_out
    acc = 0.0
    acc += theta[0] * a
    for j in range(1, theta.shape[0]):
        acc += theta[j] * al[np.uint64(ah[0] + j - 1)]
    for j in range(theta.shape[0]):
        out[j] = theta[j]
    return (acc, out)


@kernel
def _ctrl_output_scalar(k, p, s, a):
    theta = s.theta
    return (0.0 + theta[0] * a, theta[0])


@kernel
def _ctrl_step(p, s, x, e):
    # the FxRLS step: phi_Q = [x(k-D), ..., x(k-D-nQ+1)], RLS on the target -e
    theta, xl, xh, phi = s.theta, s.x_line, s.x_head, s.phi
    D = s.delay[0]
    for j in range(theta.shape[0]):
        lag = D + j
        phi[j] = x if lag == 0 else xl[np.uint64(xh[0] + lag - 1)]
    rls_step(theta, s.P, phi, -e, p.lam[0], p.trace_max[0], s.Pphi)


@kernel
def _ctrl_update(k, p, s, a, x, e, enable, excited):
    # kept under graphs.compiler.CALL_ABOVE bytecode bytes, so that the graph inlines it
    y_hat = 0.0
    if p.sup_window[0] > 0:
        y_hat = contribution(s.theta, x, s.x_line, s.x_head, s.delay[0])
    if adapting(s, enable):
        _ctrl_step(p, s, x, e)
    supervise(k, p, s, e, y_hat, excited)
    line_push(s.a_line, s.a_head, a)
    line_push(s.x_line, s.x_head, x)


@kernel
def _ctrl_update_bands(k, p, s, a, x, e, enable, excited, bands, command, region):
    # _ctrl_update with the supervisor's band watch and probes (only made when it supervises)
    y_hat = contribution(s.theta, x, s.x_line, s.x_head, s.delay[0])
    if adapting_bands(s, enable):
        _ctrl_step(p, s, x, e)
    supervise_bands(k, p, s, e, y_hat, excited, bands, command, region)
    line_push(s.a_line, s.a_head, a)
    line_push(s.x_line, s.x_head, x)


class FxRLSController(Block):
    """Region FIR feed-forward ``W_i`` adapted by filtered-x RLS (eq. uQi, ctrl:tha, ctrl:fq).

    Output ``u_Qi(k) = theta_Q(k-1)^T [a_i(k), ..., a_i(k-nQ+1)]``. While ``enable > 0.5``::

        phi_Q(k) = [x_i(k-D), ..., x_i(k-D-nQ+1)]
        theta_Q(k) = theta_Q(k-1) - F phi_Q e(k) / (lambda_Q + phi_Q^T F phi_Q)
        F <- (F - F phi_Q phi_Q^T F / (lambda_Q + phi_Q^T F phi_Q)) / lambda_Q

    Sign convention: ``e = R u + v_b + n`` (the PES adds the actuator's effect), so the step
    carries a minus sign: RLS on the target ``-v_b`` with regressor ``phi_Q``. (The paper prints
    ``+`` for ``e = v_b - R u``.) The error ``e`` is either the full-band PES (``D = 0``) or the
    region's subband PES ``e_i = H_i e`` with ``D = (L-1)/2``, the bank's delay, so that
    ``phi_Q`` lines up with ``e_i``. Full band: unbiased for region i only if the other regions'
    residuals are uncorrelated with ``x_i``, and those residuals add noise to the update;
    subband: the fit is weighted by ``|H_i|`` (each region fits its own band and leaves the
    transition band to its neighbour), which measured 0.2-0.4 dB better on the paper's models.

    Supervised (:mod:`freqsep.blocks.supervision`): over windows of ``supervisor_window``
    samples it compares the power of ``e`` with its estimate without its own control,
    ``e - theta_Q^T phi_Q``, and with its PES measured while its taps were zero; a window more
    than ``supervisor_margin_db`` worse reverts ``theta_Q`` (last good taps, then zero) and
    re-adapts for ``supervisor_reopen`` samples (``F`` as it is: a fresh large covariance
    through a wrong model re-diverges at once); ``supervisor_window = 0`` turns it off (the paper's
    algorithm verbatim). State ``sup_events`` counts the reverts, ``sup_log`` their samples.
    With ``supervisor_bands = N`` (the regions' count) and ``supervisor_slot = i`` it also
    watches every band's PES for its control's spill and verifies a suspect window by a probe
    before it reverts (input ``bands``; see :mod:`freqsep.blocks.supervision`), and with
    ``supervisor_recheck = R > 0`` it also probes after ``R`` good windows (a stale baseline).

    Ports: inputs ``a`` (a_i, feedthrough), ``x`` (x_i, no feedthrough), ``e`` (error, no
    feedthrough), ``enable`` (no feedthrough), ``excited`` (1.0 while an excitation is on: the
    supervisor does not judge such windows; no feedthrough), and with ``supervisor_bands = N``
    ``bands`` (width N: every region's subband PES, no feedthrough), ``command`` (a
    :class:`~freqsep.blocks.PlantWatch`'s: 1 mutes the taps, 2 resets them; no feedthrough)
    and ``region`` (the scheduler's active region, N when done: while it is this region's own
    no window is suspect; no feedthrough); outputs ``u`` (u_Qi) and ``theta``
    (theta_Q(k-1)).
    """

    output_kernel = _ctrl_output
    update_kernel = _ctrl_update

    def __init__(
        self,
        n_q: int = 4,
        *,
        lam: float = 0.99999,
        p0: float = 1e2,
        trace_max: float | None = 1e6,
        delay: int = 0,
        supervisor_window: int = DEFAULT_WINDOW,
        supervisor_margin_db: float = DEFAULT_MARGIN_DB,
        supervisor_reopen: int = DEFAULT_REOPEN,
        supervisor_max_strikes: int = DEFAULT_MAX_STRIKES,
        supervisor_bands: int = 0,
        supervisor_slot: int = 0,
        supervisor_spill_margin_db: float = DEFAULT_SPILL_MARGIN_DB,
        supervisor_recheck: int = 0,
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
            bands=supervisor_bands if supervisor_window else 0,
            slot=supervisor_slot,
            spill_margin_db=supervisor_spill_margin_db,
            recheck=supervisor_recheck,
        )
        watch = "sup_acc" in sup_state
        if watch:
            self.update_kernel = _ctrl_update_bands
        lam, p0, tmax = rls_settings(self, lam, p0, trace_max)
        if self.n_q == 1:
            self.output_kernel = _ctrl_output_scalar
        al, ah = line_state(self.n_q - 1)
        xl, xh = line_state(self.delay + self.n_q - 1)
        super().__init__(
            inputs=[
                Port("a", 1),
                Port("x", 1, feedthrough=False),
                Port("e", 1, feedthrough=False),
                Port("enable", 1, feedthrough=False),
                Port("excited", 1, feedthrough=False),
                *band_watch_ports(sup_state),
            ],
            outputs=[Port("u", 1), Port("theta", self.n_q)],
            params={
                "lam": np.array([lam]),
                "trace_max": np.array([tmax]),
                **sup_params,
            },
            state={
                **sup_state,
                "theta": np.zeros(self.n_q),
                "P": np.eye(self.n_q) * p0,
                "a_line": al,
                "a_head": ah,
                "x_line": xl,
                "x_head": xh,
                "phi": np.zeros(self.n_q),
                "Pphi": np.zeros(self.n_q),
                "theta_out": np.zeros(self.n_q),
                "delay": np.array([self.delay], dtype=np.int64),
            },
            fs=fs,
        )
