"""Hand-fused reference kernel of the whole FREQ_SEPA loop (Pan, Chen, Wang, Horowitz).

One ``@njit(cache=True)`` function, :func:`paper_loop_kernel`, runs the paper's Algorithm 1
sample by sample. It is the speed and numerical reference for the block-graph version
(FIRBank, SubbandIdentifier, FilteredReference, FxRLSController, RegionScheduler, Excitation,
IIR, Sum): the graph must reproduce its outputs to 1e-12.

Signals and conventions
-----------------------
Inputs (computed outside, open loop): ``a = S_D vib`` (accelerometer) and
``d = P vib + n`` (PES without feed-forward). Sign convention (state it once, used everywhere)::

    e(k) = d(k) + (R_V u_V)(k) + (R_M u_M)(k)          (PES, "e = R u + v_b + n")

so the feed-forward must make ``R u ~ -d``; the FxRLS step therefore carries a MINUS sign
(the paper prints ``+`` for its own convention ``e = v_b - R u``). Regions i = 0..N-1 use the
bank rows ``h_i`` (length L, linear phase, delay (L-1)/2) and drive actuator ``act(i)``.

Per-sample order of operations at sample k (theta(k-1) = parameters after sample k-1)
-----------------------------------------------------------------------------------
1. Bank on a: ``a_i(k) = sum_{j<L} h_i[j] a(k-j)`` for every region.
2. Controller outputs: ``u_Qi(k) = theta_Qi(k-1)^T [a_i(k), ..., a_i(k-nQ+1)]`` for every
   region already started (active or frozen; theta_Qi = 0 before its controller phase).
   Actuator inputs ``u_act(k) = sum_{i: act(i)=act} u_Qi(k) + g_act(k) w(k)``, where ``w`` is the
   given unit excitation sequence and ``g_act(k) = exc_gain[r]`` if ``act = act(r)`` for the
   active region r and the schedule says "excite" (see 8), else 0.
3. Plant ``y_act = (B/A) u_act`` in direct form II transposed, the recursion of
   ``scipy.signal.lfilter`` (and of ``blocks.IIR(form="direct")``). The paper's R_V, R_M
   have ``b0 = 0`` so e(k) depends on u only up to k-1; with b0 != 0 it also uses u(k) (still
   no algebraic loop: u(k) does not use e(k)).
4. ``e(k) = d(k) + y_V(k) + y_M(k)``.
5. Active region r only (bank outputs computed from full-band histories):
   ``e_r(k) = h_r . e(k..k-L+1)``, ``u_r(k) = h_r . u_act(r)(k..k-L+1)``; their past values
   start from zero when region r starts (the graph's banks filter only the active band).
6. Filtered reference first (so that it uses theta_S(k-1), as the graph's FilteredReference
   does; see 7), then the identifier of region r (when the schedule identifies), RLS on
   ``phi_S(k) = [e_r(k-1..k-nA), u_r(k-1..k-nB), a_r(k..k-nM+1)]``, target ``e_r(k)``::

       eps0 = e_r(k) - theta_S(k-1)^T phi_S
       v = F phi_S,  den = lam_S + phi_S^T v           (skip the step if den <= 1e-300)
       theta_S(k) = theta_S(k-1) + v eps0 / den
       F <- (F - v v^T / den) / lam_S  (upper triangle computed, mirrored: exactly symmetric)
       if trace(F) > trace_max_S:  F <- F * trace_max_S / trace(F)

   Model: ``e_r(k) = sum_j thA_j e_r(k-j) + sum_j thB_j u_r(k-j) + sum_j thM_j a_r(k-j)``, i.e.
   ``R_hat_r = B/A`` with ``A(z) = 1 - sum_j thA_j z^-j``, ``B(z) = sum_j thB_j z^-j``.
7. Filtered reference (region r, from zero state at region start, theta_S(k-1)):
   ``x_r(k) = sum_{j=1}^{nB} thB_j a_r(k-j) + sum_{j=1}^{nA} thA_j x_r(k-j)``. (Before a region
   starts theta_S = 0, so x_r = 0: zero state at start equals "always running".)
8. FxRLS controller of region r (when the schedule adapts it), error delay D::

       phi_Q = [x_r(k-D), ..., x_r(k-D-nQ+1)]
       err = e(k)            if error_mode == 0   (full-band PES, D = 0 normally)
       err = e_r(k)          if error_mode == 1   (subband PES, D = (L-1)/2 matches the bank)
       err = e(k) - yh(k) + theta_Q(k-1)^T phi_Q   if error_mode == 2 (modified filtered-x,
             D = 0; yh = R_hat_r u_Qr, zero state at region start, same recursion as x_r)
       v = F_Q phi_Q, den = lam_Q + phi_Q^T v
       theta_Q(k) = theta_Q(k-1) - v err / den        (MINUS: e = d + R u)
       F_Q <- (F_Q - v v^T / den) / lam_Q, symmetric, trace bounded by trace_max_Q

9. Scheduler (end of sample k; changes take effect at k+1). Region r has phase 0
   ("identify": identifier on, excitation on, controller off) for ``warmup`` samples, then
   phase 1 ("control": FxRLS on; identifier on iff ``identify_during_control``; excitation on
   iff ``excite_during_control``). In phase 1, every ``check_every`` samples the relative change
   ``||theta_Q(k-1) - theta_Q(k-1-check_every)|| / ||theta_Q(k-1)||`` is computed (the
   scheduler sees the controller's output, theta_Q(k-1), as a graph block would); the region is
   converged when that is below ``conv_tol`` and at least ``min_dwell`` samples of phase 1
   have elapsed, or unconditionally after ``max_dwell`` samples. Then theta_S and theta_Q of
   r are frozen (R_hat_r, W_r fixed, u_Qr keeps running) and r <- r + 1 with phase 0. After the
   last region no adaptation and no excitation.

Measured (paper models, NOTES scenario, noise power 1 % of PES, CM bank 4 x 65, defaults,
2e6 samples, 5 seeds): total 3.72-3.94 dB (bands 0/1: 3.54-3.84 / 4.68-4.76 dB) against a
structure bound of 4.37-4.52 dB; error_mode 0 with lam_q = 1 gave 3.49-3.54 dB (band 0 3.3).
The subband error is better because its fixed point weights the error by |H_r|: region r
optimises its own band and leaves the transition band to the neighbour adapted later.

The Python wrapper :func:`run_paper_loop` checks arguments, builds the state and returns a
:class:`PaperLoopResult`. Models are always arguments: no coefficients are embedded here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from ..blocks.feedforward import MAX_POLE_RADIUS, schur_stable

__all__ = ["PaperLoopConfig", "PaperLoopResult", "paper_loop_kernel", "run_paper_loop"]


@njit(cache=True)
def _rls_step(theta, f, phi, err, lam, trace_max, sign):
    """theta += sign * F phi err / den; F <- (F - v v^T / den) / lam (symmetric, trace-bounded)."""
    n = theta.size
    v = np.empty(n)
    for p in range(n):
        s = 0.0
        for q in range(n):
            s += f[p, q] * phi[q]
        v[p] = s
    den = lam
    for p in range(n):
        den += phi[p] * v[p]
    if not den > 1e-300:
        return
    g = sign * err / den
    for p in range(n):
        theta[p] += v[p] * g
    inv_den = 1.0 / den
    inv_lam = 1.0 / lam
    tr = 0.0
    for p in range(n):
        for q in range(p, n):
            val = (f[p, q] - v[p] * v[q] * inv_den) * inv_lam
            f[p, q] = val
            f[q, p] = val
        tr += f[p, p]
    if tr > trace_max:
        sc = trace_max / tr
        for p in range(n):
            for q in range(n):
                f[p, q] *= sc


@njit(cache=True)
def paper_loop_kernel(
    a,
    d,
    w_exc,
    bank,
    region_act,
    plant_b,
    plant_a,
    exc_gain,
    n_a,
    n_b,
    n_m,
    n_q,
    lam_s,
    p0_s,
    trace_max_s,
    lam_q,
    p0_q,
    trace_max_q,
    error_mode,
    error_delay,
    warmup,
    min_dwell,
    max_dwell,
    check_every,
    conv_tol,
    identify_during_control,
    excite_during_control,
    e_out,
    u_out,
    theta_s,
    theta_q,
    events,
):
    """Run the FREQ_SEPA loop over all samples (see the module docstring for the equations).

    plant_b, plant_a: (n_act, m) padded direct-form coefficients (plant_a[:, 0] = 1).
    Outputs written in place: e_out (n,), u_out (n_act, n), theta_s (N, nA+nB+nM),
    theta_q (N, nQ), events (N, 2) = sample index at which phase 1 starts / the region freezes
    (-1 if never). Returns the number of samples run.
    """
    n = a.size
    n_reg, L = bank.shape
    n_act, m = plant_b.shape
    n_s = n_a + n_b + n_m
    # full-band histories: doubled ring buffers, window [pos, pos + hl) newest first
    hl = L + max(n_a, n_b) + 1
    a_buf = np.zeros(2 * hl)
    e_buf = np.zeros(2 * hl)
    u_buf = np.zeros((n_act, 2 * hl))
    pos = 0
    # plant states (direct form II transposed)
    z_plant = np.zeros((n_act, max(m - 1, 1)))
    y_now = np.zeros(n_act)
    th_prev = np.zeros(n_q)
    # subband a histories (all regions, newest first)
    ah = max(n_q, n_m, n_b + 1)
    a_sub = np.zeros((n_reg, ah))
    # active-region histories (newest first)
    e_sub = np.zeros(n_a + 1)
    u_sub = np.zeros(n_b + 1)
    xl = error_delay + n_q
    x_hist = np.zeros(max(xl, n_a + 1))
    model_s = np.zeros(theta_s.shape)  # per region: the last model with stable poles
    schur_work = np.zeros(n_a + 1)
    uq_hist = np.zeros(n_b + 1)  # u_Qr(k-j), active region (mode 2)
    yh_hist = np.zeros(n_a + 1)  # (R_hat_r u_Qr)(k-j), active region (mode 2)
    f_s = np.eye(n_s) * p0_s
    f_q = np.eye(n_q) * p0_q
    phi_s = np.zeros(n_s)
    phi_q = np.zeros(n_q)
    snap = np.zeros(n_q)
    started = np.zeros(n_reg, dtype=np.bool_)
    r = 0
    phase = 0
    t_phase = 0
    for i in range(n_reg):
        events[i, 0] = -1
        events[i, 1] = -1
    if n_reg > 0:
        started[0] = True
    for k in range(n):
        # ---- 1. bank on a
        pos = pos - 1
        if pos < 0:
            pos = hl - 1
        a_buf[pos] = a[k]
        a_buf[pos + hl] = a[k]
        for i in range(n_reg):
            s = 0.0
            for j in range(L):
                s += bank[i, j] * a_buf[pos + j]
            for j in range(ah - 1, 0, -1):
                a_sub[i, j] = a_sub[i, j - 1]
            a_sub[i, 0] = s
        # ---- 2. controller outputs and actuator inputs
        excite = r < n_reg and (phase == 0 or excite_during_control)
        for c in range(n_act):
            uc = 0.0
            if excite and region_act[r] == c:
                uc = exc_gain[r] * w_exc[k]
            for i in range(n_reg):
                if started[i] and region_act[i] == c:
                    s = 0.0
                    for j in range(n_q):
                        s += theta_q[i, j] * a_sub[i, j]
                    uc += s
            u_out[c, k] = uc
            u_buf[c, pos] = uc
            u_buf[c, pos + hl] = uc
            # ---- 3. plant (direct form II transposed, as scipy.signal.lfilter)
            y = plant_b[c, 0] * uc + z_plant[c, 0]
            for j in range(m - 2):
                z_plant[c, j] = plant_b[c, j + 1] * uc - plant_a[c, j + 1] * y + z_plant[c, j + 1]
            z_plant[c, m - 2] = plant_b[c, m - 1] * uc - plant_a[c, m - 1] * y
            y_now[c] = y
        # ---- 4. PES
        ek = d[k]
        for c in range(n_act):
            ek += y_now[c]
        e_out[k] = ek
        e_buf[pos] = ek
        e_buf[pos + hl] = ek
        if r >= n_reg:
            continue
        # ---- 5. subband e and u of the active region
        ca = region_act[r]
        se = 0.0
        su = 0.0
        for j in range(L):
            se += bank[r, j] * e_buf[pos + j]
            su += bank[r, j] * u_buf[ca, pos + j]
        for j in range(n_a, 0, -1):
            e_sub[j] = e_sub[j - 1]
        e_sub[0] = se
        for j in range(n_b, 0, -1):
            u_sub[j] = u_sub[j - 1]
        u_sub[0] = su
        # ---- 7. filtered reference x_r = R_hat_r a_r with theta_S(k-1) (before step 6), or with
        # region r's last model whose poles lie inside MAX_POLE_RADIUS if theta_S(k-1)'s do not
        if schur_stable(theta_s[r], n_a, MAX_POLE_RADIUS, schur_work):
            for j in range(n_s):
                model_s[r, j] = theta_s[r, j]
        xk = 0.0
        for j in range(n_b):
            xk += model_s[r, n_a + j] * a_sub[r, j + 1]
        for j in range(n_a):
            xk += model_s[r, j] * x_hist[j]
        for j in range(x_hist.size - 1, 0, -1):
            x_hist[j] = x_hist[j - 1]
        x_hist[0] = xk
        # ---- 6. identifier
        if phase == 0 or identify_during_control:
            for j in range(n_a):
                phi_s[j] = e_sub[j + 1]
            for j in range(n_b):
                phi_s[n_a + j] = u_sub[j + 1]
            for j in range(n_m):
                phi_s[n_a + n_b + j] = a_sub[r, j]
            pred = 0.0
            for j in range(n_s):
                pred += theta_s[r, j] * phi_s[j]
            _rls_step(theta_s[r], f_s, phi_s, se - pred, lam_s, trace_max_s, 1.0)
        # ---- 8. FxRLS
        for j in range(n_q):
            th_prev[j] = theta_q[r, j]
        if phase == 1:
            for j in range(n_q):
                phi_q[j] = x_hist[error_delay + j]
            if error_mode == 0:
                err = ek
            elif error_mode == 1:
                err = se
            else:
                # modified filtered-x error: e - R_hat_r u_Qr + theta_Q(k-1)^T phi_Q
                for j in range(n_b, 0, -1):
                    uq_hist[j] = uq_hist[j - 1]
                s = 0.0
                for j in range(n_q):
                    s += theta_q[r, j] * a_sub[r, j]
                uq_hist[0] = s
                yh = 0.0
                for j in range(n_b):
                    yh += theta_s[r, n_a + j] * uq_hist[j + 1]
                for j in range(n_a):
                    yh += theta_s[r, j] * yh_hist[j]
                for j in range(n_a, 0, -1):
                    yh_hist[j] = yh_hist[j - 1]
                yh_hist[0] = yh
                err = ek - yh
                for j in range(n_q):
                    err += theta_q[r, j] * phi_q[j]
            _rls_step(theta_q[r], f_q, phi_q, err, lam_q, trace_max_q, -1.0)
        # ---- 9. scheduler
        t_phase += 1
        if phase == 0:
            if t_phase >= warmup:
                phase = 1
                t_phase = 0
                events[r, 0] = k + 1
                for j in range(n_q):
                    snap[j] = th_prev[j]
        else:
            done = t_phase >= max_dwell
            if t_phase % check_every == 0:
                num = 0.0
                nrm = 0.0
                for j in range(n_q):
                    num += (th_prev[j] - snap[j]) ** 2
                    nrm += th_prev[j] ** 2
                    snap[j] = th_prev[j]
                if t_phase >= min_dwell and num <= conv_tol * conv_tol * nrm and nrm > 0.0:
                    done = True
            if done:
                events[r, 1] = k + 1
                r += 1
                phase = 0
                t_phase = 0
                if r < n_reg:
                    started[r] = True
                    # reset the active-region state for the new region
                    for j in range(n_s):
                        for q in range(n_s):
                            f_s[j, q] = 0.0
                        f_s[j, j] = p0_s
                    for j in range(n_q):
                        for q in range(n_q):
                            f_q[j, q] = 0.0
                        f_q[j, j] = p0_q
                    x_hist[:] = 0.0
                    uq_hist[:] = 0.0
                    yh_hist[:] = 0.0
                    # the new region's subband histories start from zero (the graph's
                    # banks on e and u filter only the active region's band)
                    e_sub[:] = 0.0
                    u_sub[:] = 0.0
                    # histories are shifted at the start of the next sample's step 5
    return n


@dataclass(frozen=True)
class PaperLoopConfig:
    """Parameters of the fused FREQ_SEPA loop (defaults: the values that met the targets).

    exc_gain: per-region gain on the unit excitation sequence. The defaults put the in-band
    PES power of ``R_act(i) g_i w`` 10 dB above the in-band open-loop PES power in the paper's
    scenario (unit gains give -16.9, -26.3, -19.8, +1.7 dB in regions 0..3).
    error_mode 2: modified filtered-x error ``e - R_hat_r u_Qr + theta_Q^T phi_Q`` (full band).
    error_mode: 0 = full-band PES e(k) with x delayed by error_delay (normally 0);
    1 = subband PES e_r(k) with x delayed by error_delay (normally (L-1)/2, the bank delay).
    """

    n_a: int = 5
    n_b: int = 5
    n_m: int = 6
    n_q: int = 4
    lam_s: float = 0.99999
    p0_s: float = 1e3
    trace_max_s: float = 1e6
    lam_q: float = 0.99999
    p0_q: float = 1e2
    trace_max_q: float = 1e6
    exc_gain: tuple[float, ...] = (22.1, 65.3, 30.9, 2.6)
    error_mode: int = 1
    error_delay: int | None = None
    warmup: int = 100_000
    min_dwell: int = 150_000
    max_dwell: int = 350_000
    check_every: int = 20_000
    conv_tol: float = 0.01
    identify_during_control: bool = False
    excite_during_control: bool = False


@dataclass
class PaperLoopResult:
    """Output of :func:`run_paper_loop`.

    e: PES (n,); u: actuator inputs (n_act, n); theta_s: identifier parameters per region
    ``[thA (nA), thB (nB), thM (nM)]``; theta_q: controller taps per region; events[i] =
    (sample where region i's controller phase starts, sample where it froze), -1 if never.
    """

    e: NDArray[np.float64]
    u: NDArray[np.float64]
    theta_s: NDArray[np.float64]
    theta_q: NDArray[np.float64]
    events: NDArray[np.int64]
    config: PaperLoopConfig = field(default_factory=PaperLoopConfig)

    def model(self, region: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``R_hat_i = B/A`` as (num, den) in powers of z^-1: num = [0, thB], den = [1, -thA]."""
        c = self.config
        th = self.theta_s[region]
        num = np.concatenate([[0.0], th[c.n_a : c.n_a + c.n_b]])
        den = np.concatenate([[1.0], -th[: c.n_a]])
        n = max(num.size, den.size)
        return np.pad(num, (0, n - num.size)), np.pad(den, (0, n - den.size))

    @property
    def schedule_done_at(self) -> int:
        """Sample index at which the last region froze (-1 if the schedule did not finish)."""
        return int(self.events[-1, 1])


def _pad_plants(
    actuators: Sequence[tuple[ArrayLike, ArrayLike]],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    nums, dens = [], []
    for j, (num, den) in enumerate(actuators):
        num = np.atleast_1d(np.asarray(num, dtype=np.float64))
        den = np.atleast_1d(np.asarray(den, dtype=np.float64))
        if num.ndim != 1 or den.ndim != 1 or den.size == 0 or den[0] == 0.0:
            raise ValueError(f"actuators[{j}]: (num, den) must be 1-D with den[0] != 0")
        if num.size > den.size:
            raise ValueError(f"actuators[{j}] is improper (len(num) > len(den))")
        # descending powers of z -> right-align num with den (z^-1 form)
        num = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
        nums.append(num)
        dens.append(den / den[0])
    m = max(x.size for x in dens)
    b = np.zeros((len(nums), m))
    a = np.zeros((len(nums), m))
    for j, (num, den) in enumerate(zip(nums, dens, strict=True)):
        b[j, : num.size] = num
        a[j, : den.size] = den
    return b, a


def run_paper_loop(
    a: ArrayLike,
    d: ArrayLike,
    excitation: ArrayLike,
    bank: ArrayLike,
    actuators: Sequence[tuple[ArrayLike, ArrayLike]],
    region_actuator: Sequence[int],
    config: PaperLoopConfig | None = None,
) -> PaperLoopResult:
    """Run the fused loop. ``a = S_D vib``, ``d = P vib + n``, ``excitation``: unit sequence.

    actuators: true plant models ``(num, den)`` (descending powers of z), e.g. (R_V, R_M);
    region_actuator[i]: which actuator region i drives; bank: (N, L) analysis filters.
    """
    cfg = config or PaperLoopConfig()
    a = np.ascontiguousarray(a, dtype=np.float64)
    d = np.ascontiguousarray(d, dtype=np.float64)
    w = np.ascontiguousarray(excitation, dtype=np.float64)
    if not (a.ndim == d.ndim == w.ndim == 1 and a.size == d.size == w.size):
        raise ValueError("a, d and excitation must be 1-D arrays of the same length")
    bank = np.ascontiguousarray(np.atleast_2d(bank), dtype=np.float64)
    n_reg, L = bank.shape
    ra = np.asarray(region_actuator, dtype=np.int64)
    if ra.shape != (n_reg,) or np.any(ra < 0) or np.any(ra >= len(actuators)):
        raise ValueError(
            f"region_actuator must hold {n_reg} indices into actuators (0..{len(actuators) - 1})"
        )
    if len(cfg.exc_gain) != n_reg:
        raise ValueError(f"config.exc_gain needs {n_reg} entries (one per region)")
    if cfg.error_mode not in (0, 1, 2):
        raise ValueError(
            "config.error_mode must be 0 (full-band e), 1 (subband e_i) or 2 (modified error)"
        )
    delay = cfg.error_delay
    if delay is None:
        delay = (L - 1) // 2 if cfg.error_mode == 1 else 0
    for name in ("n_a", "n_b", "n_q", "warmup", "max_dwell", "check_every"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"config.{name} must be >= 1")
    if cfg.n_m < 0 or delay < 0:
        raise ValueError("config.n_m and config.error_delay must be >= 0")
    if not (0.0 < cfg.lam_s <= 1.0 and 0.0 < cfg.lam_q <= 1.0):
        raise ValueError("forgetting factors lam_s, lam_q must be in (0, 1]")
    pb, pa = _pad_plants(actuators)
    n = a.size
    n_s = cfg.n_a + cfg.n_b + cfg.n_m
    e_out = np.zeros(n)
    u_out = np.zeros((pb.shape[0], n))
    theta_s = np.zeros((n_reg, n_s))
    theta_q = np.zeros((n_reg, cfg.n_q))
    events = np.zeros((n_reg, 2), dtype=np.int64)
    paper_loop_kernel(
        a,
        d,
        w,
        bank,
        ra,
        pb,
        pa,
        np.asarray(cfg.exc_gain, dtype=np.float64),
        cfg.n_a,
        cfg.n_b,
        cfg.n_m,
        cfg.n_q,
        cfg.lam_s,
        cfg.p0_s,
        cfg.trace_max_s,
        cfg.lam_q,
        cfg.p0_q,
        cfg.trace_max_q,
        cfg.error_mode,
        delay,
        cfg.warmup,
        cfg.min_dwell,
        cfg.max_dwell,
        cfg.check_every,
        cfg.conv_tol,
        cfg.identify_during_control,
        cfg.excite_during_control,
        e_out,
        u_out,
        theta_s,
        theta_q,
        events,
    )
    return PaperLoopResult(e_out, u_out, theta_s, theta_q, events, cfg)
