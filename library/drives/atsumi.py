"""The IEEJ dual-stage HDD benchmark (T. Atsumi) as a freqsep drive.

Numbers: :mod:`freqsep.library.drives.atsumi_data` (macs-lab/HDDBenchmarkProblem, commit f874a25,
BSD licence of T. Atsumi). Nothing is read from disk at run time.

The benchmark loop (``Function_simulation.m``)
----------------------------------------------
At every servo instant ``k Ts`` (``Ts = 1/50400 s``) the head position is sampled,
``yd[k] = yc(k Ts)``, and ``e[k] = dRRO[k] - yd[k]``. Both controllers (at ``Ts``, with direct
feed-through) see ``e``: ``ud_vcm = Cd_vcm e``, ``ud_pzt = Cd_pzt e``. Each ``ud`` is held over
``Ts`` into its multi-rate filter ``Fm_x`` at ``Ts/2``, whose output ``uc_x`` is held over ``Ts/2``
into the continuous plant. ``yc = Pcv (uc_vcm + df) + Pcp uc_pzt + dp`` [m]: ``df`` is the
rotational vibration at the VCM input, ``dp`` the fan-induced vibration at the head.

Exact single-rate reduction
---------------------------
The plant seen from ``ud_x`` at ``Ts`` is exactly
``Pd_x = d2d(c2d(Pc_x, Ts/2, zoh) * Fm_x, Ts, zoh)`` (input held over ``Ts``, output sampled at
``Ts``), as the benchmark's ``Plot_control_system.m`` evaluates it. The disturbances are linear
contributions to ``yc``: ``Pcv df`` and ``dp`` are generated at the benchmark's fast step
``Tsc = Ts/20`` exactly as the benchmark does (uniform noise ``rand - 0.5`` with MATLAB's Mersenne
Twister seeds 1..14, ZOH-discretised filters, ``y[n] = C x[n]``, the filters' direct feed-through
dropped as ``ssdata`` output ``~`` does), then sampled at ``Ts``: they enter the sampled loop as an
output disturbance ``d_head[k]``. Hence, with ``S = 1/(1 + L)``,
``L = Pd_vcm Cd_vcm + Pd_pzt Cd_pzt``:

    e = S (dRRO - d_head) + R_vcm ff_vcm + R_ma ff_ma,   R_x = -S Pd_x.

Feed-forward injection points (a choice of this library, the benchmark has none): ``ff:vcm`` is
added to ``ud_vcm`` (controller output, at ``Ts``) before ``Fm_vcm``; ``ff:ma`` to ``ud_pzt``
before ``Fm_pzt``. Both are therefore filtered by the multi-rate filters like the feedback, and
``R:vcm``/``R:ma`` above are the closed-loop maps from these points to the PES ``e`` (sign
included; the paper's ``R_V``/``R_M`` likewise contain the feedback loop and start with
``b0 = 0``).

The open-loop head motion ``Pcv df`` of the rigid body drifts (about 0.3 mm RMS over the
1.1 s); the loop cancels it, and float64 keeps the PES to about 1e-11 relative (the graph and the
closed-loop state space agree to 1e-9 in the tests).

Vibration path and accelerometer (feed-forward)
-----------------------------------------------
For the drive's ``P`` and ``S_D`` a base angular acceleration ``vib`` [rad/s^2], held over
``Ts``, acts (after a propagation delay) through the VCM torque (the loop input ``"df"``, which
enters the loop's own plant states) and a structural path at the head; an accelerometer model
``S_D`` measures it (:mod:`freqsep.library.drives.vibration` documents every number).
``P = -S V`` is realised as the closed-loop map of these inputs, so it has no unstable
cancellations. The benchmark's own disturbances (RRO, fan, RV at the VCM input) are not seen by
the accelerometer: :func:`benchmark_pes_noise` gives their PES, the ``n`` of the paper's model.

Head position between samples
-----------------------------
The benchmark's 3-sigma is taken over ``yc`` at every ``Tsc`` (1,008,000 samples after
``t >= 0.1 s``). :func:`simulate_baseline` reproduces that exactly: the plant output at the 20
phases ``k Ts + j Tsc`` is a linear function of the lifted state and of ``ud[k]``
(:func:`intersample_outputs`), to which the fast disturbance samples are added. The result
matches the manual's Figure 8 to 4-5 digits on all nine cases. The 3-sigma of ``yc`` sampled at
``Ts`` only (``BaselineResult.three_sigma_percent_at_ts``) is an approximation that
*overestimates* it by 8-14 % (measured: case 1..9 -> 15.32, 14.57, 15.28, 15.02, 14.21, 14.88,
15.66, 14.96, 15.73 % against 13.51, 13.18, 14.08, 13.17, 12.81, 13.67, 13.88, 13.59, 14.54 %):
``yc`` ripples with period ``Ts/2`` between samples (its 3-sigma over the 20 phases ranges from
11.8 % to 14.6 % in case 2, largest at the instants where the multi-rate hold updates), so the
servo samples are not representative of the continuous head position.

Units: head position, PES and disturbances in metres (``TRACK_PITCH = 5.2697e-8 m``); VCM
inputs in the benchmark's VCM units; PZT inputs in metres of PZT stroke at DC; vibration in
rad/s^2 (see :mod:`freqsep.library.drives.vibration`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from freqsep.library import lti
from freqsep.library.drives import atsumi_data as data
from freqsep.library.drives.drive import Drive
from freqsep.library.drives.vibration import VibrationModel

__all__ = [
    "CASES",
    "TS",
    "FS",
    "TSC",
    "TRACK_PITCH",
    "BenchmarkError",
    "vcm_plant",
    "pzt_plant",
    "controller",
    "lifted_plant",
    "lifted_input_disturbance",
    "intersample_outputs",
    "BenchmarkLoop",
    "BenchmarkDisturbances",
    "benchmark_disturbances",
    "benchmark_pes_noise",
    "BaselineResult",
    "simulate_baseline",
    "simulate_head_position",
    "benchmark",
    "uniform_noise",
]

CASES = tuple(sorted(data.CASES))
TS = data.TS
FS = data.FS
MR_F = data.MULTIRATE_FM
MR_P = data.OVERSAMPLING_CONTINUOUS
TSC = TS / MR_P
FS_FAST = FS * MR_P
TRACK_PITCH = data.TRACK_PITCH
N_FAST = int(round(data.T_SIM / TSC)) + 1  # 1108801 fast steps, as round(Tsim/Tsc)+1
N_EVAL_FAST = MR_P * data.SECTORS_PER_REV * data.N_EVAL_REVOLUTIONS  # 1008000


class BenchmarkError(ValueError):
    """Invalid argument to a benchmark function (case number, actuator name, lengths)."""


def _check_case(case: int) -> int:
    if case not in data.CASES:
        raise BenchmarkError(f"case must be one of {CASES} (2 is nominal), got {case!r}")
    return int(case)


_ACTUATORS = ("vcm", "ma")


def _check_actuator(actuator: str) -> str:
    if actuator not in _ACTUATORS:
        raise BenchmarkError(f"actuator must be one of {_ACTUATORS}, got {actuator!r}")
    return actuator


# --------------------------------------------------------------------------------------------
# plants and controllers
# --------------------------------------------------------------------------------------------


def vcm_plant(case: int = 2) -> lti.ContinuousStateSpace:
    """``Pcv(s) = Kp sum_i kappa_i / (s^2 + 2 zeta_i c_z w_i c_f s + (w_i c_f)^2)`` [m/unit].

    ``c_f``, ``c_z`` are the case's VCM frequency and damping factors (``Plant.m``).
    """
    _, cf, cz, *_ = data.CASES[_check_case(case)]
    return lti.modal([(f * cf, z * cz, k) for f, z, k in data.VCM_MODES], gain=data.KP_VCM)


def pzt_plant(case: int = 2) -> lti.ContinuousStateSpace:
    """``Pcp(s) = G sum_i kappa_i/(s^2 + ...) / |sum_i kappa_i / w_i^2|`` [m/m] (DC gain G)."""
    _, _, _, cf, cz, gain = data.CASES[_check_case(case)]
    modes = [(f * cf, z * cz, k) for f, z, k in data.PZT_MODES]
    dc = sum(k / (2 * np.pi * f) ** 2 for f, _, k in modes)
    return lti.modal(modes, gain=gain / abs(dc))


def controller(name: str) -> lti.DiscreteStateSpace:
    """Baseline controller ``"Cd_vcm"``/``"Cd_pzt"`` (at ``Ts``) or filter ``"Fm_vcm"``/``"Fm_pzt"``
    (at ``Ts/2``) from ``Data_Cd.mat``/``Data_Fm.mat``."""
    table = {
        "Cd_vcm": ("CD_VCM", FS),
        "Cd_pzt": ("CD_PZT", FS),
        "Fm_vcm": ("FM_VCM", FS * MR_F),
        "Fm_pzt": ("FM_PZT", FS * MR_F),
    }
    if name not in table:
        raise BenchmarkError(f"controller name must be one of {tuple(table)}, got {name!r}")
    prefix, fs = table[name]
    A = np.array(getattr(data, prefix + "_A"))
    B = np.array(getattr(data, prefix + "_B")).reshape(-1, 1)
    C = np.array(getattr(data, prefix + "_C")).reshape(1, -1)
    D = np.array([[getattr(data, prefix + "_D")]])
    return lti.DiscreteStateSpace(A, B, C, D, fs)


def _plant(case: int, actuator: str) -> lti.ContinuousStateSpace:
    return vcm_plant(case) if _check_actuator(actuator) == "vcm" else pzt_plant(case)


def _fm(actuator: str) -> lti.DiscreteStateSpace:
    return controller("Fm_vcm" if _check_actuator(actuator) == "vcm" else "Fm_pzt")


def lifted_plant(case: int, actuator: str) -> lti.DiscreteStateSpace:
    """``Pd_x = d2d(c2d(Pc_x, Ts/2, zoh) * Fm_x, Ts, zoh)``: from ``ud_x`` (held) to ``yd`` [m].

    States: ``[x_Fm, x_plant]``.
    """
    half = lti.series(_fm(actuator), _plant(case, actuator).c2d(FS * MR_F))
    return half.held_resample(MR_F)


def lifted_input_disturbance(case: int) -> np.ndarray:
    """Input column of a VCM-input disturbance held over ``Ts`` for the states of ``Pd_vcm``.

    The disturbance enters at the continuous plant input (``uc_vcm + df``), bypassing ``Fm``:
    ``x_plant[k+1] = ... + (A_h + I) B_h w[k]`` with ``(A_h, B_h)`` the ZOH plant at ``Ts/2``.
    """
    half = vcm_plant(case).c2d(FS * MR_F)
    b = half.A @ half.B[:, 0] + half.B[:, 0]
    n_fm = _fm("vcm").n_states
    return np.concatenate([np.zeros(n_fm), b])


def intersample_outputs(case: int, actuator: str) -> tuple[np.ndarray, np.ndarray]:
    """``(Cj, Dj)`` with ``y(k Ts + j Tsc) = Cj[j] x[k] + Dj[j] ud[k]``, ``j = 0..19``.

    ``x`` is the state of :func:`lifted_plant` (``[x_Fm, x_plant]``) at ``k Ts``; ``ud`` is held
    over ``Ts``, ``Fm`` updates at ``j = 0`` and ``j = 10``, the plant runs at ``Tsc`` with its
    input held over ``Ts/2`` and ``y[n] = C x_plant[n]`` (``Function_simulation.m``).
    """
    fm = _fm(actuator)
    pf = _plant(case, actuator).c2d(FS_FAST)
    nf, npl = fm.n_states, pf.n_states
    ntot = nf + npl
    # M maps [x_Fm, x_plant, ud] to the current fast plant state
    M = np.zeros((npl, ntot + 1))
    M[:, nf:ntot] = np.eye(npl)
    uc0 = np.concatenate([fm.C[0], np.zeros(npl), fm.D[0]])
    uc1 = np.concatenate([fm.C[0] @ fm.A, np.zeros(npl), fm.C[0] @ fm.B[:, 0] + fm.D[0]])
    steps_per_half = MR_P // MR_F
    Cj = np.zeros((MR_P, ntot))
    Dj = np.zeros(MR_P)
    for j in range(MR_P):
        row = pf.C[0] @ M
        Cj[j], Dj[j] = row[:ntot], row[ntot]
        uc = uc0 if j < steps_per_half else uc1
        M = pf.A @ M + np.outer(pf.B[:, 0], uc)
    return Cj, Dj


# --------------------------------------------------------------------------------------------
# the closed loop at Ts
# --------------------------------------------------------------------------------------------

LOOP_INPUTS = ("rro", "d_head", "ff:vcm", "ff:ma", "df")
LOOP_OUTPUTS = ("e", "yd", "u:vcm", "u:ma")


@dataclass(frozen=True, eq=False)
class BenchmarkLoop:
    """The sampled-data baseline loop of one case, reduced exactly to the servo rate ``Ts``.

    ``closed_loop`` has inputs ``LOOP_INPUTS`` = (dRRO, head-position output disturbance,
    feed-forward at the VCM and at the micro-actuator (PZT), VCM-input disturbance held over
    ``Ts``) and outputs ``LOOP_OUTPUTS`` =
    (PES ``e``, sampled head position ``yd``, Fm inputs ``u:x = ud_x + ff:x``); its state is
    ``[x_Pd_vcm, x_Pd_pzt, x_Cd_vcm, x_Cd_pzt]``.
    """

    case: int
    Cd_vcm: lti.DiscreteStateSpace
    Cd_pzt: lti.DiscreteStateSpace
    Pd_vcm: lti.DiscreteStateSpace
    Pd_pzt: lti.DiscreteStateSpace
    closed_loop: lti.DiscreteStateSpace
    vibration: VibrationModel = field(default_factory=VibrationModel)

    @property
    def fs(self) -> float:
        """Servo rate [Hz]."""
        return FS

    def open_loop(self, f_hz) -> np.ndarray:
        """``L(e -> yd) = Pd_vcm Cd_vcm + Pd_pzt Cd_pzt`` at ``f_hz`` (Plot_control_system.m)."""
        lv = self.Pd_vcm.freqresp(f_hz) * self.Cd_vcm.freqresp(f_hz)
        return lv + self.Pd_pzt.freqresp(f_hz) * self.Cd_pzt.freqresp(f_hz)

    def sensitivity(self, f_hz) -> np.ndarray:
        """``S = 1 / (1 + L)``."""
        return 1.0 / (1.0 + self.open_loop(f_hz))

    def closed_loop_poles(self) -> np.ndarray:
        """Eigenvalues of the closed-loop state matrix."""
        return np.linalg.eigvals(self.closed_loop.A)

    def path(self, inp: str, out: str = "e") -> lti.DiscreteStateSpace:
        """Closed-loop map from input ``inp`` to output ``out`` (names in LOOP_INPUTS/OUTPUTS)."""
        if inp not in LOOP_INPUTS or out not in LOOP_OUTPUTS:
            raise BenchmarkError(
                f"path: inp must be one of {LOOP_INPUTS} and out one of {LOOP_OUTPUTS}, "
                f"got {inp!r}, {out!r}"
            )
        return self.closed_loop.select(LOOP_OUTPUTS.index(out), LOOP_INPUTS.index(inp))

    def vibration_to_head(self) -> lti.DiscreteStateSpace:
        """Open-loop ``V(z) = z^-d [c2d(Pcv, Ts) (-r_h/Kp) + c2d(G_s, Ts)]``: vib -> head [m].

        Has the rigid-body double pole at ``z = 1``; :meth:`vibration_to_pes` is the stable
        closed-loop path.
        """
        vib = self.vibration
        torque = vcm_plant(self.case).scaled(vib.torque_gain(data.KP_VCM)).c2d(FS)
        struct = vib.structural_path().c2d(FS)
        return lti.series(lti.parallel(torque, struct), lti.delay(vib.delay_samples, FS))

    def vibration_to_pes(self) -> lti.DiscreteStateSpace:
        """``P = -S V``, realised without unstable cancellations.

        The torque part enters the loop's own VCM plant states (loop input ``"df"``), the
        structural part is an output disturbance: ``P = [k_t E_df + E_d G_s] z^-d`` with
        ``E_x`` the closed-loop maps to ``e`` and ``k_t = -r_h/Kp``.
        """
        vib = self.vibration
        gs = vib.structural_path().c2d(FS)
        # vib -> [df, d_head] = [k_t vib, G_s vib], then the loop from (df, d_head) to e
        fan_out = lti.DiscreteStateSpace(
            gs.A,
            gs.B,
            np.vstack([np.zeros_like(gs.C), gs.C]),
            np.vstack([[vib.torque_gain(data.KP_VCM)], gs.D]),
            FS,
            gs.block_sizes,
        )
        to_e = self.closed_loop.select(
            LOOP_OUTPUTS.index("e"), [LOOP_INPUTS.index("df"), LOOP_INPUTS.index("d_head")]
        )
        return lti.series(lti.delay(vib.delay_samples, FS), fan_out, to_e)


def _build_closed_loop(
    Pv: lti.DiscreteStateSpace,
    Pp: lti.DiscreteStateSpace,
    Cv: lti.DiscreteStateSpace,
    Cp: lti.DiscreteStateSpace,
    b_df: np.ndarray,
    plant_df: lti.DiscreteStateSpace | None = None,
) -> lti.DiscreteStateSpace:
    """State-space of the loop; ``e = rro - d_head - Cpv xpv - Cpp xpp`` (plants have D = 0)."""
    if np.any(Pv.D) or np.any(Pp.D):
        raise BenchmarkError("the lifted plants must be strictly proper (D = 0)")
    n1, n2, n3, n4 = Pv.n_states, Pp.n_states, Cv.n_states, Cp.n_states
    n = n1 + n2 + n3 + n4
    s1, s2, s3 = n1, n1 + n2, n1 + n2 + n3
    # e = Ce x + De w
    Ce = np.zeros((1, n))
    Ce[0, :s1] = -Pv.C[0]
    Ce[0, s1:s2] = -Pp.C[0]
    De = np.array([[1.0, -1.0, 0.0, 0.0, 0.0]])
    # u_vcm = Cv.C xcv + Cv.D e + ff_vcm ; u_ma likewise
    Cuv = Cv.D[0, 0] * Ce
    Cuv[0, s2:s3] += Cv.C[0]
    Duv = Cv.D[0, 0] * De + np.array([[0.0, 0.0, 1.0, 0.0, 0.0]])
    Cup = Cp.D[0, 0] * Ce
    Cup[0, s3:] += Cp.C[0]
    Dup = Cp.D[0, 0] * De + np.array([[0.0, 0.0, 0.0, 1.0, 0.0]])
    A = np.zeros((n, n))
    B = np.zeros((n, 5))
    A[:s1, :s1] = Pv.A
    A[:s1] += Pv.B @ Cuv
    B[:s1] = Pv.B @ Duv
    B[:s1, 4] += b_df
    A[s1:s2, s1:s2] = Pp.A
    A[s1:s2] += Pp.B @ Cup
    B[s1:s2] = Pp.B @ Dup
    A[s2:s3, s2:s3] = Cv.A
    A[s2:s3] += Cv.B @ Ce
    B[s2:s3] = Cv.B @ De
    A[s3:, s3:] = Cp.A
    A[s3:] += Cp.B @ Ce
    B[s3:] = Cp.B @ De
    # yd = rro - e
    Cy = -Ce
    Dy = np.array([[1.0, 0.0, 0.0, 0.0, 0.0]]) - De
    C = np.vstack([Ce, Cy, Cuv, Cup])
    D = np.vstack([De, Dy, Duv, Dup])
    P_df = lti.DiscreteStateSpace(Pv.A, b_df.reshape(-1, 1), Pv.C, [[0.0]], FS)
    if plant_df is not None:  # same transfer function, evaluated mode by mode
        P_df = plant_df

    def response(f: np.ndarray) -> np.ndarray:
        """The same map from the factors: e = S (rro - d_head - Pv ffv - Pp ffp - Pdf df)."""
        pv, pp = Pv.freqresp(f), Pp.freqresp(f)
        cv, cp = Cv.freqresp(f), Cp.freqresp(f)
        pdf = P_df.freqresp(f)
        S = 1.0 / (1.0 + pv * cv + pp * cp)
        one, zero = np.ones_like(S), np.zeros_like(S)
        e = np.stack([S, -S, -S * pv, -S * pp, -S * pdf], axis=-1)
        yd = np.stack([one, zero, zero, zero, zero], axis=-1) - e
        uv = cv[:, None] * e + np.stack([zero, zero, one, zero, zero], axis=-1)
        up = cp[:, None] * e + np.stack([zero, zero, zero, one, zero], axis=-1)
        return np.stack([e, yd, uv, up], axis=1)

    return lti.DiscreteStateSpace(A, B, C, D, FS, response=response)


@lru_cache(maxsize=16)
def _loop_cached(case: int, vibration: VibrationModel) -> BenchmarkLoop:
    Cv, Cp = controller("Cd_vcm"), controller("Cd_pzt")
    Pv, Pp = lifted_plant(case, "vcm"), lifted_plant(case, "ma")
    plant_df = vcm_plant(case).c2d(FS * MR_F).held_resample(MR_F)
    cl = _build_closed_loop(Pv, Pp, Cv, Cp, lifted_input_disturbance(case), plant_df)
    return BenchmarkLoop(case, Cv, Cp, Pv, Pp, cl, vibration)


def benchmark_loop(case: int = 2, vibration: VibrationModel | None = None) -> BenchmarkLoop:
    """The :class:`BenchmarkLoop` of ``case`` (1..9; cached)."""
    return _loop_cached(_check_case(case), vibration or VibrationModel())


# --------------------------------------------------------------------------------------------
# disturbances
# --------------------------------------------------------------------------------------------


def uniform_noise(seed: int, n: int = N_FAST) -> np.ndarray:
    """MATLAB ``rng(seed, 'twister'); rand(n, 1) - 0.5`` as ``RandomState(seed).rand(n) - 0.5``.

    numpy's legacy ``RandomState`` uses the same MT19937 initialisation and 53-bit doubles as
    MATLAB's ``twister``, so the sequences are identical (the Python ports of the benchmark rely on
    the same fact and reproduce its 3-sigma values).
    """
    return np.random.RandomState(int(seed)).rand(int(n)) - 0.5


def _rv_filter() -> lti.ContinuousStateSpace:
    """``Df(s)`` of ``Function_simulation.m`` as a series of first- and second-order parts."""
    g = data.RV_GAIN
    wz, wp = 2 * np.pi * data.RV_ZERO_HZ, 2 * np.pi * data.RV_POLE_HZ
    fzn, zzn = data.RV_ZERO_PAIR
    fpd, zpd = data.RV_POLE_PAIR
    wn, wd = 2 * np.pi * fzn, 2 * np.pi * fpd
    first = lti.ContinuousStateSpace.from_tf([g, g * wz], [1.0, wp])
    second = lti.ContinuousStateSpace.from_tf(
        [1.0, 2 * zzn * wn, wn * wn], [1.0, 2 * zpd * wd, wd * wd]
    )
    return first.balanced().then(second.balanced()).balanced()


def _strictly_proper(m: lti.DiscreteStateSpace) -> lti.DiscreteStateSpace:
    """Drop ``D``: the benchmark outputs ``C x[n]`` of its disturbance filters only."""
    return lti.DiscreteStateSpace(m.A, m.B, m.C, np.zeros_like(m.D), m.fs, m.block_sizes)


@dataclass(frozen=True, eq=False)
class BenchmarkDisturbances:
    """The benchmark disturbances, at ``Ts`` (index ``k``) and, if kept, at ``Tsc``.

    * ``rro[k]`` [m]: enters the PES as ``e = rro - yd``.
    * ``rv_head[k]`` [m]: head motion ``Pcv df`` of the rotational vibration (open loop).
    * ``fan[k]`` [m]: fan-induced vibration ``dp`` at the head.
    * ``d_head = rv_head + fan`` [m]: the output disturbance of the sampled loop.
    * ``rv_fast``, ``fan_fast``: the same at every ``Tsc`` (``None`` unless ``keep_fast``).
    """

    case: int
    rro: np.ndarray
    rv_head: np.ndarray
    fan: np.ndarray
    rv_fast: np.ndarray | None = None
    fan_fast: np.ndarray | None = None

    @property
    def d_head(self) -> np.ndarray:
        """``rv_head + fan`` [m]."""
        return self.rv_head + self.fan

    @property
    def n(self) -> int:
        """Number of servo samples."""
        return self.rro.size


def rro_sequence(n: int) -> np.ndarray:
    """``dRRO[k] = RRO_SCALE * RRO_DATA[k mod 420]`` [m], ``k = 0..n-1``."""
    raw = np.asarray(data.RRO_DATA)
    return data.RRO_SCALE * raw[np.arange(int(n)) % raw.size]


@lru_cache(maxsize=4)
def _fan_fast(n_fast: int) -> np.ndarray:
    out = np.zeros(n_fast)
    for f, z, K, seed in data.FAN_TERMS:
        mode = _strictly_proper(lti.modal([(f, z, K)]).c2d(FS_FAST))
        out += mode.simulate(uniform_noise(seed, n_fast))
    out.flags.writeable = False
    return out


@lru_cache(maxsize=4)
def _fan_servo(n_fast: int) -> np.ndarray:
    """``_fan_fast(n_fast)[::MR_P]`` without the fast samples in between (to rounding)."""
    out = np.zeros((n_fast - 1) // MR_P + 1)
    for f, z, K, seed in data.FAN_TERMS:
        mode = _strictly_proper(lti.modal([(f, z, K)]).c2d(FS_FAST))
        out += mode.simulate_sampled(uniform_noise(seed, n_fast), MR_P)
    out.flags.writeable = False
    return out


@lru_cache(maxsize=4)
def _df_fast(n_fast: int) -> np.ndarray:
    df = _strictly_proper(_rv_filter().c2d(FS_FAST)).simulate(uniform_noise(data.RV_SEED, n_fast))
    df.flags.writeable = False
    return df


_TEMPERATURE_CASE = {"LT": 1, "RT": 2, "HT": 3}  # cases 4-9 reuse the VCM plant of 1-3


@lru_cache(maxsize=4)
def _rv_fast(temperature: str, n_fast: int) -> np.ndarray:
    plant = _strictly_proper(vcm_plant(_TEMPERATURE_CASE[temperature]).c2d(FS_FAST))
    out = plant.simulate(_df_fast(n_fast))
    out.flags.writeable = False
    return out


@lru_cache(maxsize=4)
def _rv_servo(temperature: str, n_fast: int) -> np.ndarray:
    """``_rv_fast(temperature, n_fast)[::MR_P]`` at the servo instants only (to rounding)."""
    plant = _strictly_proper(vcm_plant(_TEMPERATURE_CASE[temperature]).c2d(FS_FAST))
    out = plant.simulate_sampled(_df_fast(n_fast), MR_P)
    out.flags.writeable = False
    return out


def benchmark_disturbances(
    case: int = 2, duration: float = data.T_SIM, keep_fast: bool = False
) -> BenchmarkDisturbances:
    """Generate the benchmark's RRO, RV and fan disturbances over ``duration`` seconds.

    The fast sequences are those of ``Function_simulation.m``: ``N = round(duration/Tsc) + 1``
    samples (1,108,801 for the benchmark's 1.1 s), seeds 1..14. The servo-rate sequences are
    their samples at the servo instants ``n = 0, 20, 40, ...`` (55,441 for 1.1 s); without
    ``keep_fast`` they are computed at those instants only
    (:meth:`~freqsep.library.lti.DiscreteStateSpace.simulate_sampled`, equal to rounding).
    """
    case = _check_case(case)
    n_fast = int(round(float(duration) / TSC)) + 1
    if n_fast < MR_P + 1:
        raise BenchmarkError(f"duration must be at least one servo period, got {duration}")
    n_servo = (n_fast - 1) // MR_P + 1
    temperature = data.CASES[case][0]
    if keep_fast:
        rv_fast, fan_fast = _rv_fast(temperature, n_fast), _fan_fast(n_fast)
        rv_head, fan = rv_fast[::MR_P], fan_fast[::MR_P]
    else:
        rv_head, fan = _rv_servo(temperature, n_fast), _fan_servo(n_fast)
    return BenchmarkDisturbances(
        case=case,
        rro=rro_sequence(n_servo),
        rv_head=np.array(rv_head),
        fan=np.array(fan),
        rv_fast=np.array(rv_fast) if keep_fast else None,
        fan_fast=np.array(fan_fast) if keep_fast else None,
    )


def benchmark_pes_noise(case: int = 2, duration: float = data.T_SIM) -> np.ndarray:
    """PES ``n[k] = S (dRRO - d_head)`` [m] of the benchmark disturbances, feed-forward off.

    This is the ``n`` of the paper's model ``e = P vib + sum R u + n`` for the benchmark drive
    (zero initial state at ``k = 0``; discard the first 0.1 s as the benchmark does).
    """
    dist = benchmark_disturbances(case, duration)
    W = np.zeros((dist.n, len(LOOP_INPUTS)))
    W[:, 0] = dist.rro
    W[:, 1] = dist.d_head
    cl = benchmark_loop(case).closed_loop
    return cl.simulate(W)[:, LOOP_OUTPUTS.index("e")]


# --------------------------------------------------------------------------------------------
# baseline simulation and 3-sigma
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BaselineResult:
    """Baseline (feed-forward off) simulation of one case over the evaluation window.

    ``yc`` [m] at every ``Tsc`` (1,008,000 samples from ``t >= 0.1 s``), ``ycp`` the PZT stroke
    at every ``Tsc``, ``yd`` and ``e`` at ``Ts`` over the same window.
    """

    case: int
    yc: np.ndarray
    ycp: np.ndarray
    yd: np.ndarray
    e: np.ndarray

    @property
    def three_sigma_percent(self) -> float:
        """``3 std(yc) / Tp * 100`` (N - 1 normalisation, as MATLAB ``std``) over ``Tsc``."""
        return float(3.0 * np.std(self.yc, ddof=1) / TRACK_PITCH * 100.0)

    @property
    def three_sigma_percent_at_ts(self) -> float:
        """The same from the samples at ``Ts`` only (``yd``)."""
        return float(3.0 * np.std(self.yd, ddof=1) / TRACK_PITCH * 100.0)

    @property
    def max_abs_ycp_nm(self) -> float:
        """``max |ycp|`` [nm] over ``Tsc`` (stroke criterion, limit 50 nm)."""
        return float(np.max(np.abs(self.ycp)) * 1e9)


def _eval_start_fast() -> int:
    t = TSC * np.arange(N_FAST)
    return int(np.flatnonzero(t >= data.T_TRANSIENT)[0])


def simulate_head_position(
    case: int, disturbances: BenchmarkDisturbances, start: int, n: int
) -> BaselineResult:
    """Baseline loop with ``disturbances`` (``keep_fast=True``); fast samples ``start..start+n-1``.

    The loop runs at ``Ts`` (:class:`BenchmarkLoop`) from zero state at ``t = 0``; ``yc``
    between servo instants is rebuilt from :func:`intersample_outputs` plus the fast
    disturbances: ``yc[20 k + j] = Cj_vcm[j] x_vcm[k] + Dj_vcm[j] u_vcm[k] + (same for the PZT)
    + rv_fast[20 k + j] + fan_fast[20 k + j]``.
    """
    case = _check_case(case)
    dist = disturbances
    if dist.rv_fast is None or dist.fan_fast is None or dist.case != case:
        raise BenchmarkError(
            "the head-position simulation needs disturbances of the same case with keep_fast=True"
        )
    start, stop = int(start), int(start) + int(n)
    if start < 0 or n < 1:
        raise BenchmarkError(f"need start >= 0 and n >= 1 fast samples, got {start}, {n}")
    k0, k1 = start // MR_P, (stop - 1) // MR_P + 1  # servo periods covering the window
    if dist.n < k1 or dist.rv_fast.size < stop:
        raise BenchmarkError(
            f"disturbances too short: need {k1} servo and {stop} fast samples, "
            f"got {dist.n} and {dist.rv_fast.size}"
        )
    loop = benchmark_loop(case)
    W = np.zeros((k1, len(LOOP_INPUTS)))
    W[:, 0] = dist.rro[:k1]
    W[:, 1] = dist.d_head[:k1]
    cl = loop.closed_loop
    X = cl.states(W)[k0:]
    Y = X @ cl.C.T + W[k0:] @ cl.D.T
    e, yd, u_v, u_p = Y[:, 0], Y[:, 1], Y[:, 2], Y[:, 3]
    nv, n_p = loop.Pd_vcm.n_states, loop.Pd_pzt.n_states
    Cjv, Djv = intersample_outputs(case, "vcm")
    Cjp, Djp = intersample_outputs(case, "ma")
    y_vcm = X[:, :nv] @ Cjv.T + np.outer(u_v, Djv)
    y_pzt = X[:, nv : nv + n_p] @ Cjp.T + np.outer(u_p, Djp)
    d_fast = np.zeros((k1 - k0) * MR_P)
    avail = min(dist.rv_fast.size, k1 * MR_P) - k0 * MR_P
    d_fast[:avail] = (dist.rv_fast + dist.fan_fast)[k0 * MR_P : k0 * MR_P + avail]
    yc_all = (y_vcm + y_pzt).ravel() + d_fast
    window = slice(start - k0 * MR_P, stop - k0 * MR_P)
    # servo samples inside the window: the instants k with start <= k * MR_P < stop
    ks = slice(-(-start // MR_P) - k0, k1 - k0)
    return BaselineResult(case, yc_all[window], y_pzt.ravel()[window], yd[ks], e[ks])


def simulate_baseline(
    case: int = 2, disturbances: BenchmarkDisturbances | None = None
) -> BaselineResult:
    """The benchmark's own evaluation of ``case``: 1 s of ``yc`` after the 0.1 s transient.

    The window starts at the first fast sample with ``t >= 0.1 s`` (index 100801, one fast step
    after a servo instant, because ``Tsc * 100800`` rounds below 0.1 as in MATLAB) and lasts
    1,008,000 fast samples (``Function_simulation.m``); see :func:`simulate_head_position`.
    """
    case = _check_case(case)
    dist = disturbances or benchmark_disturbances(case, keep_fast=True)
    return simulate_head_position(case, dist, _eval_start_fast(), N_EVAL_FAST)


# --------------------------------------------------------------------------------------------
# the drive
# --------------------------------------------------------------------------------------------


def benchmark(case: int = 2, vibration: VibrationModel | None = None) -> Drive:
    """The benchmark as a :class:`Drive` at ``fs = 50,400 Hz`` with actuators ``("vcm", "ma")``.

    Paths (all :class:`~freqsep.library.lti.DiscreteStateSpace`, exact at ``Ts``):

    * ``"R:vcm" = -S Pd_vcm``, ``"R:ma" = -S Pd_pzt``: feed-forward point -> PES [m/unit];
    * ``"P" = -S V``: base angular acceleration (held over ``Ts``) -> PES [m per rad/s^2], with
      ``V`` the torque and structural vibration paths (:meth:`BenchmarkLoop.vibration_to_head`);
    * ``"S_D"``: vibration -> accelerometer [rad/s^2 per rad/s^2].

    ``drive.loop`` is the :class:`BenchmarkLoop` (controllers, lifted plants, closed loop).
    """
    case = _check_case(case)
    loop = benchmark_loop(case, vibration)
    P = loop.vibration_to_pes()
    S_D = loop.vibration.accelerometer(FS)
    paths = {
        "P": P,
        "S_D": S_D,
        "R:vcm": loop.path("ff:vcm", "e"),
        "R:ma": loop.path("ff:ma", "e"),
    }
    return Drive(
        fs=FS,
        actuators=_ACTUATORS,
        paths=paths,
        name=f"atsumi-benchmark-case{case}",
        loop=loop,
        info={
            "source": "IEEJ dual-stage HDD benchmark (T. Atsumi), macs-lab/HDDBenchmarkProblem "
            "commit f874a25",
            "case": case,
            "temperature": data.CASES[case][0],
            "pzt_gain": data.CASES[case][5],
            "units": {
                "pes": "m",
                "vib": "rad/s^2 (base angular acceleration, held over Ts)",
                "acc": "rad/s^2",
                "u:vcm": "benchmark VCM input units (added to ud_vcm before Fm_vcm)",
                "u:ma": "m of PZT stroke at DC (added to ud_pzt before Fm_pzt)",
            },
            "track_pitch_m": TRACK_PITCH,
        },
    )
