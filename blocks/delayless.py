"""DelaylessRegionController: one region's share of a delayless subband feed-forward controller
(a multiband-structured filtered-x NLMS update of a full-band FIR on the accelerometer)."""

from __future__ import annotations

import numpy as np

from .base import (
    Block,
    Port,
    fail,
    finite_float,
    float_array,
    kernel,
    nlms_step_size,
    positive_float,
    whole,
)
from .fxnlms import fir_on_line_output
from .lanes import lane_axpy4, lane_axpy16, store16, transposed_times
from .lines import line_dot, line_push, line_state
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
    supervise,
    supervise_bands,
    supervisor_parts,
)


@kernel(inline=False)
def _project(theta, basis, basis_t, coef):
    """``theta = V V' theta``: the taps' component in the span of the orthonormal columns of
    ``V`` (the region's band; ``basis_t = V'``), the rest dropped. Called once per
    ``project_every`` samples."""
    _coefficients(coef, basis, theta)
    _taps_from_coefficients(theta, basis_t, coef)


@kernel
def _delayless_update(k, p, s, a, x, e, enable, excited):
    theta, al, ah, xl, xh = s.theta, s.a_line, s.a_head, s.x_line, s.x_head
    # y_hat = theta' phi (the supervisor's estimate of this part's effect) and ||phi||^2
    y_hat = theta[0] * x
    nrm = x * x
    for j in range(1, theta.shape[0]):
        xj = xl[np.uint64(xh[0] + j - 1)]
        y_hat += theta[j] * xj
        nrm += xj * xj
    if adapting(s, enable) and excited < 0.5:
        g = p.mu[0] * e / (p.delta[0] + nrm)
        keep = 1.0 - p.mu[0] * p.leak[0]
        theta[0] = keep * theta[0] - g * x
        for j in range(1, theta.shape[0]):
            theta[j] = keep * theta[j] - g * xl[np.uint64(xh[0] + j - 1)]
        if p.project_every[0] > 0:
            s.count[0] += 1
            if s.count[0] >= p.project_every[0]:
                s.count[0] = 0
                _project(theta, p.basis, p.basis_t, s.coef)
    supervise(k, p, s, e, y_hat, excited)
    line_push(al, ah, a)
    line_push(xl, xh, x)


def _orthonormal_basis(owner, basis, n_taps: int | None = None) -> np.ndarray:
    """``basis`` checked: an ``(L, m)`` matrix (``L = n_taps`` when given), ``1 <= m <= L``,
    with orthonormal columns."""
    V = float_array(owner, "basis", basis, 2)
    rows = V.shape[0] if n_taps is None else n_taps
    if V.shape[0] != rows or not 1 <= V.shape[1] <= rows:
        raise fail(owner, "basis", f"an ({rows}, m) matrix with 1 <= m <= {rows}", V.shape)
    if not np.allclose(V.T @ V, np.eye(V.shape[1]), atol=1e-9):
        raise fail(owner, "basis", "a matrix with orthonormal columns", "V' V != I")
    return np.ascontiguousarray(V)


def _initial_taps(owner, theta0, n: int) -> np.ndarray:
    """``theta0`` checked (``n`` taps), zeros when ``None``."""
    th = np.zeros(n) if theta0 is None else float_array(owner, "theta0", theta0, 1)
    if th.shape != (n,):
        raise fail(owner, "theta0", f"a vector of {n} taps", th.shape)
    return th.copy()


def _part_ports(n: int, *, model_inputs: bool) -> tuple[list[Port], list[Port]]:
    """A region part's ports: ``a`` (feedthrough), ``x``, ``e``, with ``model_inputs`` also
    ``y`` and ``w`` (width ``n``), ``enable``, ``excited``; outputs ``u`` and ``theta``."""
    late = ["x", "e", *(["y"] if model_inputs else [])]
    inputs = [Port("a", 1), *(Port(name, 1, feedthrough=False) for name in late)]
    if model_inputs:
        inputs.append(Port("w", n, feedthrough=False))
    inputs += [Port("enable", 1, feedthrough=False), Port("excited", 1, feedthrough=False)]
    return inputs, [Port("u", 1), Port("theta", n)]


def _part_lines(n: int) -> dict[str, np.ndarray]:
    """The delay lines of ``a`` and ``x`` (``n - 1`` past samples each) and the ``theta``
    output's buffer."""
    al, ah = line_state(n - 1)
    xl, xh = line_state(n - 1)
    return {"a_line": al, "a_head": ah, "x_line": xl, "x_head": xh, "theta_out": np.zeros(n)}


class DelaylessRegionController(Block):
    """Region ``i``'s part ``W^(i)`` of the full-band feed-forward filter of its actuator.

    The actuator's command is the sum of its regions' parts, each an ``L``-tap FIR on the
    FULL-BAND accelerometer ``a`` (no analysis filter, so no bank delay, in the signal path)::

        u_i(k)   = W^(i)(k-1)^T [a(k), ..., a(k-L+1)]
        u_act(k) = sum_{i of act} u_i(k)          (the builder's Sum)

    Each part adapts on its region's subband signals, normalised by its own band's power
    (leaky NLMS)::

        phi_i(k) = [x_i(k), ..., x_i(k-L+1)],   x_i = R_hat_i H_i a   (FilteredReference)
        W^(i)(k) = (1 - mu leak) W^(i)(k-1) - mu phi_i(k) e_i(k) / (delta + phi_i^T phi_i)

    with ``e_i = H_i e`` and the project's sign convention ``e = d + R u``. Without leakage
    the actuator's filter ``W_act = sum_i W^(i)`` follows the multiband-structured update
    (Lee & Gan) ``W_act -= mu sum_i phi_i e_i / (delta + ||phi_i||^2)``, non-decimated. Both
    ``x_i`` and ``e_i`` carry one analysis filter ``H_i``, so ``de_i(k)/dW_j = (H_i R a)(k-j)
    ~ x_i(k-j)``: the regressor takes no extra delay, unlike FREQ_SEPA's ``W_i`` on ``a_i``,
    whose error carries ``H_i`` twice.

    The band projection: ``phi_i`` is band-limited to region ``i``, so the directions of
    ``W^(i)`` that act outside the band are almost unexcited; gradient noise walks in them
    (its variance grows with ``mu^2`` times the run's length), and the walk reaches the PES
    through the true plant in the other bands, where the region's model does not see it.
    With ``basis`` ``V`` (``L x m``, orthonormal columns spanning the band's FIRs), every
    ``project_every`` adapting samples the taps are replaced by their projection::

        W^(i) <- V V^T W^(i)

    which removes the walk and leaves the in-band taps alone. ``leak`` (per unit step) is the
    older remedy, which pulls every direction to zero; in band its bias is about
    ``leak / lambda`` of the taps, ``lambda`` the normalised regressor's eigenvalue.

    While ``excited`` is 1.0 (another region's identification excites an actuator) the taps
    hold: the excitation's response is noise in ``e_i`` that no tap can cancel.

    Each part is supervised on its own band (:mod:`freqsep.blocks.supervision`, with
    ``y_hat = W^(i)^T phi_i``): a harmful window reverts ``W^(i)`` alone.

    Cost per sample: about ``4 L`` multiply-adds (output, contribution and norm, update,
    the taps' copy to ``theta``), plus ``2 L m / project_every`` for the projection.

    Ports: inputs ``a`` (the full-band accelerometer, feedthrough), ``x`` (x_i), ``e`` (e_i),
    ``enable``, ``excited`` (no feedthrough); outputs ``u`` (u_i) and ``theta`` (W^(i)(k-1)).
    The builder reads :attr:`input_band` to wire ``a`` to the full-band signal.
    """

    output_kernel = fir_on_line_output
    update_kernel = _delayless_update

    input_band = "fullband"
    """The ``a`` input this block expects: the full-band accelerometer (the builder wires it)."""

    def __init__(
        self,
        n_taps: int = 64,
        *,
        mu: float = 0.005,
        leak: float = 0.0,
        delta: float = 1e-12,
        basis=None,
        project_every: int = 16,
        theta0=None,
        supervisor_window: int = DEFAULT_WINDOW,
        supervisor_margin_db: float = DEFAULT_MARGIN_DB,
        supervisor_reopen: int = DEFAULT_REOPEN,
        supervisor_max_strikes: int = DEFAULT_MAX_STRIKES,
        fs=None,
    ) -> None:
        self.n_taps = whole(self, "n_taps", n_taps, 1)
        sup_params, sup_state = supervisor_parts(
            self,
            self.n_taps,
            window=supervisor_window,
            margin_db=supervisor_margin_db,
            reopen=supervisor_reopen,
            max_strikes=supervisor_max_strikes,
        )
        mu = nlms_step_size(self, mu)
        leak = finite_float(self, "leak", leak)
        if not 0.0 <= leak * mu < 1.0:
            raise fail(self, "leak", "a number >= 0 with mu * leak < 1", leak)
        delta = positive_float(self, "delta", delta)
        if basis is None:
            V, every = np.zeros((self.n_taps, 1)), 0
        else:
            V = _orthonormal_basis(self, basis, self.n_taps)
            every = whole(self, "project_every", project_every, 1)
        th = _initial_taps(self, theta0, self.n_taps)
        inputs, outputs = _part_ports(self.n_taps, model_inputs=False)
        super().__init__(
            inputs=inputs,
            outputs=outputs,
            params={
                "mu": np.array([mu]),
                "leak": np.array([leak]),
                "delta": np.array([delta]),
                "basis": np.ascontiguousarray(V),
                "basis_t": np.ascontiguousarray(V.T),
                "project_every": np.array([every], dtype=np.int64),
                **sup_params,
            },
            state={
                **sup_state,
                **_part_lines(self.n_taps),
                "theta": th,
                "count": np.zeros(1, dtype=np.int64),
                "coef": np.zeros(V.shape[1]),
            },
            fs=fs,
        )


@kernel
def _delayless_rls_step(p, s, x, e, y, w, adapt, excited):
    """The part's RLS step in its band basis (while ``adapt`` and no excitation); returns its
    own contribution ``theta' phi_i``, for the supervisor."""
    theta, xl, xh = s.theta, s.x_line, s.x_head
    V, c, z = p.basis, s.coef, s.z
    n, m = V.shape
    y_hat = line_dot(theta, x, xl, xh)
    if adapt and excited < 0.5:
        s.count[0] += 1
        if s.count[0] >= p.every[0]:
            s.count[0] = 0
            if s.started[0] == 0:
                nrm = x * x
                for j in range(1, n):
                    xj = xl[np.uint64(xh[0] + j - 1)]
                    nrm += xj * xj
                _start_covariance(s.P, s.cap, p.p0[0], p.trace_max[0], nrm / n)
                s.started[0] = 1
            # the modified filtered-x error: what e_i would be had the actuator's current
            # taps always been in use, e_i - R_hat_i H_i u_act + W_act' phi_i (an exact
            # regression in c when R_hat_i = R): no delay between a tap change and its error
            y_all = w[0] * x
            for j in range(1, n):
                y_all += w[j] * xl[np.uint64(xh[0] + j - 1)]
            _band_regressor(V, x, xl, xh, z)
            rls_step(c, s.P, z, y - e - y_all, p.lam[0], s.cap[0], s.Pz)
            _taps_from_coefficients(theta, p.basis_t, c)
            s.taps_dirty[0] = 1
    return y_hat


@kernel
def _rls_part_output(k, p, s, a):
    """:func:`~freqsep.blocks.fxnlms.fir_on_line_output`, with ``theta_out`` an output-buffer
    cache: copied from ``theta`` only after an update changed the taps (``taps_dirty``), each
    copy counted by ``revision`` (the third output, for a revised
    :class:`~freqsep.blocks.Sum` of the actuator's taps)."""
    theta, out = s.theta, s.theta_out
    if s.taps_dirty[0] != 0:
        for j in range(theta.shape[0]):
            out[j] = theta[j]
        s.taps_dirty[0] = 0
        s.revision[0] += 1.0
    return (line_dot(theta, a, s.a_line, s.a_head), out, s.revision[0])


@kernel(inline=False)
def _band_regressor(V, x, xl, xh, z):
    """``z = V' phi``, ``phi = [x(k), x(k-1), ...]`` (the past samples in the line): each
    ``z_col = V[0, col] x(k) + V[1, col] x(k-1) + ...`` summed in the order of the taps, sixteen
    or four columns at a time in vector lanes (:mod:`~freqsep.blocks.lanes`: the sums stay in
    registers, side by side), the columns past those one by one."""
    n, m = V.shape
    h = xh[0]
    col = 0
    while col + 16 <= m:
        init = (
            V[0, col] * x, V[0, col + 1] * x, V[0, col + 2] * x, V[0, col + 3] * x,
            V[0, col + 4] * x, V[0, col + 5] * x, V[0, col + 6] * x, V[0, col + 7] * x,
            V[0, col + 8] * x, V[0, col + 9] * x, V[0, col + 10] * x, V[0, col + 11] * x,
            V[0, col + 12] * x, V[0, col + 13] * x, V[0, col + 14] * x, V[0, col + 15] * x,
        )  # fmt: skip
        store16(z, col, lane_axpy16(init, V, m + col, m, xl, h, n - 1))
        col += 16
    while col + 4 <= m:
        init4 = (V[0, col] * x, V[0, col + 1] * x, V[0, col + 2] * x, V[0, col + 3] * x)
        z0, z1, z2, z3 = lane_axpy4(init4, V, m + col, m, xl, h, n - 1)
        z[col], z[col + 1], z[col + 2], z[col + 3] = z0, z1, z2, z3
        col += 4
    while col < m:
        acc = V[0, col] * x
        for j in range(1, n):
            acc += V[j, col] * xl[np.uint64(h + j - 1)]
        z[col] = acc
        col += 1


@kernel
def _delayless_rls_update(k, p, s, a, x, e, y, w, enable, excited):
    y_hat = _delayless_rls_step(p, s, x, e, y, w, adapting(s, enable), excited)
    events = s.sup_events[0]
    supervise(k, p, s, e, y_hat, excited)
    if s.sup_events[0] != events:
        _follow_revert(s.theta, p.basis, s.coef, s.started)
        s.taps_dirty[0] = 1
    line_push(s.a_line, s.a_head, a)
    line_push(s.x_line, s.x_head, x)


@kernel
def _delayless_rls_update_bands(k, p, s, a, x, e, y, w, enable, excited, bands, command, region):
    # the band watch, its probes and the PlantWatch's command (a mute holds the coefficients:
    # the taps come back as V c; a strike, counted in sup_events, resets them with the taps);
    # no adaptation while the part's band holds almost none of the PES
    adapt = adapting_bands(s, enable) and _band_holds_vibration(p, s)
    y_hat = _delayless_rls_step(p, s, x, e, y, w, adapt, excited)
    _supervise_part(k, p, s, e, y_hat, excited, bands, command, region)
    line_push(s.a_line, s.a_head, a)
    line_push(s.x_line, s.x_head, x)


@kernel
def _supervise_part(k, p, s, e, y_hat, excited, bands, command, region):
    """:func:`~freqsep.blocks.supervision.supervise_bands`; after a strike the coefficients
    follow the taps (the covariance kept, see the class); ``taps_dirty`` after a strike (counted)
    or a probe's or a mute's start or end (the probe state), the only times the supervisor
    changes the taps. (A kernel of its own, so that the update stays small enough to be inlined
    into the graph loop, :data:`~freqsep.graphs.compiler.CALL_ABOVE`.)"""
    events, probe = s.sup_events[0], s.sup_probe[0]
    supervise_bands(k, p, s, e, y_hat, excited, bands, command, region)
    if s.sup_events[0] != events:
        _coefficients(s.coef, p.basis, s.theta)
    if s.sup_events[0] != events or s.sup_probe[0] != probe:
        s.taps_dirty[0] = 1


@kernel
def _band_holds_vibration(p, s):
    """Whether the part's band held at least ``min_share`` of the PES power when it was last
    measured without the part's control (the band watch's ``sup_ref``; True before any such
    measurement)."""
    ref = s.sup_ref
    total = 0.0
    for b in range(ref.shape[0]):
        total += ref[b]
    return not total > 0.0 or ref[p.sup_slot[0]] >= p.min_share[0] * total


@kernel(inline=False)
def _start_covariance(P, cap, p0, trace_max, power):
    """``P = p0 / power I`` and the trace bound ``trace_max / power`` at the first update
    (``power`` the regressor's power per tap)."""
    unit = 1.0 / power if power > 1e-300 else 1.0
    scale = p0 * unit
    cap[0] = trace_max * unit
    for i in range(P.shape[0]):
        for j in range(P.shape[1]):
            P[i, j] = scale if i == j else 0.0


@kernel
def _coefficients(c, V, theta):
    """``c = V' theta``."""
    n, m = V.shape
    for col in range(m):
        acc = 0.0
        for j in range(n):
            acc += V[j, col] * theta[j]
        c[col] = acc


@kernel(inline=False)
def _taps_from_coefficients(theta, Vt, c):
    """``theta = V c`` from ``Vt = V'`` (``m x L``, contiguous rows): each tap
    ``theta_j = ((0 + Vt[0, j] c_0) + Vt[1, j] c_1) + ...`` summed in the order of the
    columns, sixteen or four taps at a time in vector lanes
    (:func:`~freqsep.blocks.lanes.transposed_times`)."""
    transposed_times(Vt, c, theta)


@kernel(inline=False)
def _follow_revert(theta, V, c, started):
    """After the supervisor reverted the taps: the coefficients of the reverted taps, and a
    fresh covariance at the next update."""
    _coefficients(c, V, theta)
    started[0] = 0


MIN_BAND_SHARE = 1e-3
"""A watched delayless part adapts only while its band holds at least this share of the PES
power (measured without its control): such a band can gain at most 0.004 dB in total."""


class DelaylessRegionFxRLS(Block):
    """Region ``i``'s part ``W^(i)`` of a delayless full-band feed-forward filter, adapted by
    filtered-x RLS in the region's band basis.

    Output as :class:`DelaylessRegionController`: ``u_i(k) = W^(i)(k-1)^T [a(k), ...,
    a(k-L+1)]`` on the FULL-BAND accelerometer. The taps live in the span of the band basis
    ``V`` (``L x m``, orthonormal columns, the FIRs the region's analysis filter passes), so
    ``W^(i) = V c`` and the RLS runs on the ``m`` coefficients. Every ``every`` adapting
    samples::

        z(k)  = V^T phi_i(k),          phi_i(k) = [x_i(k), ..., x_i(k-L+1)]
        e_m   = e_i(k) - y_i(k) + W_act(k-1)^T phi_i(k),   W_act = sum_{j of act} W^(j)
        g     = P z / (lambda + z^T P z)
        c    <- c - g e_m,             P <- (P - g z^T P) / lambda      (rls_step)
        W^(i) = V c

    with ``x_i = R_hat_i H_i a``, ``e_i = H_i e`` (sign convention ``e = d + R u``) and
    ``y_i = R_hat_i H_i u_act`` the model's estimate of the actuator's contribution to
    ``e_i`` (every part of the actuator reaches band ``i`` near the band's edges): ``e_m`` is
    the modified filtered-x error, the PES the actuator's current taps would have given, so
    the regression has no delay between a tap change and its error (the plain error, which
    answers a change only after the bank's and the plant's delay, makes a fast RLS oscillate
    and diverge; so does the part's own contribution alone, through its neighbours'). RLS
    makes the convergence independent of the spread of the band's spectrum (NLMS is slow in
    the directions where ``x_i`` is weak but the PES is not); the basis removes the directions
    ``x_i`` never excites, in which ``P`` would grow without bound. Updating every ``every``
    samples costs ``(2 L m + 2.5 m^2) / every`` multiply-adds per sample and loses nothing
    the band carries when ``every`` is at most the band's decimation ratio.

    The covariance starts as ``P = p0 / p_x I`` at the first update, ``p_x = ||phi_i||^2 / L``
    there (so ``p0`` has no units), and its trace is bounded by ``trace_max / p_x``.
    Supervised as the NLMS part (:mod:`freqsep.blocks.supervision`); after a revert
    the coefficients follow the reverted taps and (unwatched) the covariance starts again. The taps
    hold while ``excited`` is 1.0, as the NLMS part's. With ``supervisor_bands = N`` (the
    regions' count) and ``supervisor_slot = i`` the supervisor also watches every band for the
    part's spill and verifies a suspect window by a probe, as
    :class:`~freqsep.blocks.FxRLSController`'s (with ``supervisor_recheck``, its rechecks),
    and follows a
    :class:`~freqsep.blocks.PlantWatch`'s ``command`` (1 mutes the part: its taps zero, its
    coefficients held; 2 resets it: taps and coefficients zero; 3 switches it off).

    Watched, the part also keeps its covariance through a revert (the coefficients follow the
    reverted taps; unwatched, the covariance starts again), and it does not adapt while its
    band held less than ``min_band_share`` (:data:`MIN_BAND_SHARE`) of all bands' PES power
    when last measured without its control (the band watch's reference, taken in every window
    its taps stay zero and at each probe). Both stop what the compare study's runs showed:
    a part in a band without vibration (a regressor ``x_i`` near zero, so a huge start
    covariance ``p0 / p_x``) fitted noise with taps of norm up to 1e5, whose leakage through
    the basis's stopband raised the whole PES 30-fold (rms) for thousands of samples; and a
    fresh covariance after a revert re-diverged within a few hundred samples, so a part
    collected its strikes and was switched off. (The first happens unwatched too, where the
    part measures no band powers and is not gated: the README, "The delayless subband
    controller".)

    Ports: as :class:`DelaylessRegionController` (``a`` full band, ``x``, ``e``, ``enable``,
    ``excited``; outputs ``u``, ``theta`` = ``W^(i)(k-1)`` and ``revision``, the number of
    times ``theta`` has changed, so far), and, no feedthrough, ``y`` (``y_i``; the builder's
    ``yref{i}`` computes it on every band of ``bank_u:{act}``) and ``w`` (``W_act(k-1)``,
    width ``L``; the builder's ``w:{act}``, a revised :class:`~freqsep.blocks.Sum`, sums the
    parts' ``theta`` again only when the sum of their ``revision`` changed);
    with ``supervisor_bands = N`` also ``bands`` (width N: every region's subband PES),
    ``command`` and ``region`` (as :class:`~freqsep.blocks.FxRLSController`'s).
    """

    output_kernel = _rls_part_output
    update_kernel = _delayless_rls_update

    input_band = "fullband"
    """The ``a`` input this block expects: the full-band accelerometer (the builder wires it)."""

    def state_written(self, key: str, state: dict[str, np.ndarray]) -> None:
        if key == "theta":
            state["taps_dirty"][0] = 1  # the theta output copies the new taps at the next sample

    def __init__(
        self,
        basis,
        *,
        lam: float = 0.9999,
        p0: float = 100.0,
        every: int = 4,
        trace_max: float | None = 1e8,
        theta0=None,
        supervisor_window: int = DEFAULT_WINDOW,
        supervisor_margin_db: float = DEFAULT_MARGIN_DB,
        supervisor_reopen: int = DEFAULT_REOPEN,
        supervisor_max_strikes: int = DEFAULT_MAX_STRIKES,
        supervisor_bands: int = 0,
        supervisor_slot: int = 0,
        supervisor_spill_margin_db: float = DEFAULT_SPILL_MARGIN_DB,
        supervisor_recheck: int = 0,
        min_band_share: float = MIN_BAND_SHARE,
        fs=None,
    ) -> None:
        V = _orthonormal_basis(self, basis)
        min_band_share = finite_float(self, "min_band_share", min_band_share)
        if not 0.0 <= min_band_share < 1.0:
            raise fail(self, "min_band_share", "a share in [0, 1)", min_band_share)
        n, m = V.shape
        self.n_taps = n
        lam, p0, tmax = rls_settings(self, lam, p0, trace_max)
        every = whole(self, "every", every, 1)
        sup_params, sup_state = supervisor_parts(
            self,
            n,
            window=supervisor_window,
            margin_db=supervisor_margin_db,
            reopen=supervisor_reopen,
            max_strikes=supervisor_max_strikes,
            bands=supervisor_bands if supervisor_window else 0,
            slot=supervisor_slot,
            spill_margin_db=supervisor_spill_margin_db,
            recheck=supervisor_recheck,
        )
        c = V.T @ _initial_taps(self, theta0, n)
        inputs, outputs = _part_ports(n, model_inputs=True)
        outputs.append(Port("revision", 1))
        if "sup_acc" in sup_state:
            self.update_kernel = _delayless_rls_update_bands
            inputs += band_watch_ports(sup_state)
        super().__init__(
            inputs=inputs,
            outputs=outputs,
            params={
                "basis": V,
                "basis_t": np.ascontiguousarray(V.T),
                "lam": np.array([lam]),
                "p0": np.array([p0]),
                "trace_max": np.array([tmax]),
                "every": np.array([every], dtype=np.int64),
                "min_share": np.array([min_band_share]),
                **sup_params,
            },
            state={
                **sup_state,
                "theta": V @ c,
                "coef": c,
                "P": np.zeros((m, m)),
                "Pz": np.zeros(m),
                "z": np.zeros(m),
                "started": np.zeros(1, dtype=np.int64),
                "cap": np.zeros(1),
                "count": np.zeros(1, dtype=np.int64),
                **_part_lines(n),
                "taps_dirty": np.ones(1, dtype=np.int64),  # theta_out copied at the first sample
                "revision": np.zeros(1),
            },
            fs=fs,
        )
