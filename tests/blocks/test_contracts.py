"""The block contract (:func:`freqsep.testing.check_block`) on every FREQ_SEPA block and on the
core blocks the family test files do not check (Probe, FIRBank's ``select`` mode).

The other core blocks are checked in their family's file (``test_arithmetic``, ``test_fir``,
``test_iir``, ``test_rls``, ``test_routing``, ``test_sources``, ``test_statespace``);
``test_every_block_class_is_checked`` fails when a block class of ``freqsep.blocks`` is in none.

Inputs are chosen so that each check means something: an ``enable`` that is on (and a
perturbation that switches it off at the checked sample), thetas the scheduler sees converge,
stable models for the filtered reference. Where an input's effect is by design conditional on
the state (a scheduler reads only the active region's theta), the lag check (``later_effect``)
is given the lag at which it does act, or ``None`` with the reason beside it.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest

from freqsep import blocks

N = 400
M = N // 2  # the sample check_block perturbs


def _x(shape, seed=0):
    return np.random.default_rng(seed).standard_normal(shape)


ON = np.ones(N)
OFF_AT_M = ON.copy()
OFF_AT_M[M] = 0.0


def _ident_inputs(seed):
    return {"e": _x(N, seed), "u": _x(N, seed + 1), "a": _x(N, seed + 2), "enable": ON}


def _stable_theta(n_a, n_b, n_m, seed):
    """A stable A (poles 0.5, -0.3 ...) and random B, M, with a little sample-to-sample noise."""
    a_poly = np.poly([0.5, -0.3, 0.2, -0.1][:n_a])  # 1 - sum thA z^-j
    base = np.concatenate([-a_poly[1:], _x(n_b, seed), _x(n_m, seed + 1)])
    return base + 0.01 * _x((N, base.size), seed + 2)


def _ctrl_inputs(seed):
    return {
        "a": _x(N, seed),
        "x": _x(N, seed + 1),
        "e": _x(N, seed + 2),
        "enable": ON,
        "excited": np.zeros(N),
    }


# the supervisor judges windows of 40 samples: the excitation on in samples 40-79 (windows 1-2
# not judged); random e against the adapting taps makes some windows harmful (reverts), so the
# revert, re-open and strike paths run in the JIT / debug / chunked comparisons
_EXCITED = np.zeros(N)
_EXCITED[40:80] = 1.0


def _supervised_inputs(seed):
    return {**_ctrl_inputs(seed), "excited": _EXCITED}


# held in samples 100-149 (the release restarts the filter), and also at the checked sample
_HELD = np.where((np.arange(N) >= 100) & (np.arange(N) < 150), 1.0, 0.0)
_HELD_AT_M = _HELD.copy()
_HELD_AT_M[M] = 1.0

# -- identification, filtered reference, controller -------------------------------------------

FEEDFORWARD_CASES = {
    # (make, inputs, perturb, later_effect)
    "subband_identifier": (
        lambda: blocks.SubbandIdentifier(2, 2, 3, lam=0.99),
        _ident_inputs(1),
        {"enable": OFF_AT_M},
        1,
    ),
    "subband_identifier_nm1": (
        lambda: blocks.SubbandIdentifier(3, 2, 1, lam=0.999, trace_max=1e3),
        _ident_inputs(2),
        {"enable": OFF_AT_M},
        1,
    ),
    "subband_identifier_theta_only": (
        lambda: blocks.SubbandIdentifier(2, 2, 3, lam=0.99, error_output=False),
        _ident_inputs(1),
        {"enable": OFF_AT_M},
        # theta(k+1) is the first output to see e(k), a(k) and enable(k); u(k) enters the
        # regressor at k+1, so theta(k+2)
        {"e": 1, "a": 1, "enable": 1, "u": 2},
    ),
    "nlms_identifier": (
        lambda: blocks.NLMSIdentifier(2, 3, 2, mu=0.3),
        _ident_inputs(3),
        {"enable": OFF_AT_M},
        1,
    ),
    "filtered_reference": (
        lambda: blocks.FilteredReference(2, 3, 2),
        {"a": _x(N, 4), "theta": _stable_theta(2, 3, 2, 5)},
        None,
        1,
    ),
    "filtered_reference_held": (
        lambda: blocks.FilteredReference(2, 3, 2, hold=True),
        {
            "a": _x(N, 4),
            "theta": _stable_theta(2, 3, 2, 5),
            "hold": _HELD,
        },
        {"hold": _HELD_AT_M},
        1,
    ),
    "filtered_reference_b_only": (
        lambda: blocks.FilteredReference(2, 3, 2, b_only=True),
        {"a": _x(N, 4), "theta": _stable_theta(2, 3, 2, 5)},
        None,
        1,
    ),
    "fxrls": (
        lambda: blocks.FxRLSController(3, lam=0.99),
        _ctrl_inputs(6),
        {"enable": OFF_AT_M},
        1,
    ),
    "fxrls_scalar": (
        lambda: blocks.FxRLSController(1, lam=0.99),
        _ctrl_inputs(7),
        {"enable": OFF_AT_M},
        1,
    ),
    # x(k) enters the update at k + D (phi_Q(k) = [x(k-D) ...]), visible on u, theta at k + D + 1;
    # e and enable act at k + 1 and the changed theta persists, so one lag D + 1 fits every port
    "fxrls_delay5": (
        lambda: blocks.FxRLSController(3, lam=0.99, delay=5),
        _ctrl_inputs(8),
        {"enable": OFF_AT_M},
        6,
    ),
    "fxrls_delay1_scalar": (
        lambda: blocks.FxRLSController(1, lam=0.99, delay=1),
        _ctrl_inputs(9),
        {"enable": OFF_AT_M},
        2,
    ),
    "split_rls_identifier": (
        lambda: blocks.SplitRLSIdentifier(2, 2, 3, lam_ab=0.99, lam_m=0.98),
        _ident_inputs(10),
        {"enable": OFF_AT_M},
        1,
    ),
    "fxnlms": (
        lambda: blocks.FxNLMSController(3, mu=0.3),
        _ctrl_inputs(11),
        {"enable": OFF_AT_M},
        1,
    ),
    "fxrls_supervised": (
        lambda: blocks.FxRLSController(
            3, lam=0.99, delay=2, supervisor_window=40, supervisor_reopen=30
        ),
        _supervised_inputs(13),
        {"enable": OFF_AT_M},
        3,
    ),
    "fxnlms_supervised": (
        lambda: blocks.FxNLMSController(
            2, mu=0.2, supervisor_window=40, supervisor_margin_db=0.0, supervisor_max_strikes=2
        ),
        _supervised_inputs(14),
        {"enable": OFF_AT_M},
        1,
    ),
    "fxnlms_delay2_decay": (
        lambda: blocks.FxNLMSController(2, mu=0.2, decay=0.999, decay_every=7, delay=2),
        _ctrl_inputs(12),
        {"enable": OFF_AT_M},
        3,
    ),
}


@pytest.mark.parametrize("case", sorted(FEEDFORWARD_CASES))
def test_feedforward_contract(case, check_contract):
    make, inputs, perturb, lag = FEEDFORWARD_CASES[case]
    if lag is not None and "excited" in inputs:
        # a controller's supervisor reads `excited` only at a window's end
        lag = {**dict.fromkeys(inputs, lag), "excited": None}
    check_contract(make, inputs, perturb=perturb, later_effect=lag)


# -- scheduler ---------------------------------------------------------------------------------


def _converging_thetas(n_regions, n_q, seed, moving=()):
    """Constant thetas (the scheduler sees them converge) except regions in ``moving``."""
    out = {}
    for i in range(n_regions):
        base = 1.0 + _x(n_q, seed + i) ** 2
        th = np.tile(base, (N, 1))
        if i in moving:
            th = th * (1.0 + 0.5 * _x((N, 1), seed + 10 + i))
        out[f"theta{i}"] = th
    return out


# Phase 1 of region 0 begins at `warmup` (the update at warmup - 1 switches it); the t-th sample
# of phase 1 is sample warmup - 1 + t, and a check at t = 100 with min_dwell = 100 is at sample
# warmup + 99. With warmup = 101 that is M = 200: a changed theta there stops the freeze, and the
# `region` output differs at M + 1.
_AT_M = {"warmup": 101, "min_dwell": 100, "check_every": 50, "max_dwell": 1000}

SCHEDULER_CASES = {
    # (make, inputs, later_effect)
    "one_region": (
        lambda: blocks.RegionScheduler([0], [1.5], n_q=2, **_AT_M),
        _converging_thetas(1, 2, 20),
        1,
    ),
    "simultaneous": (
        lambda: blocks.RegionScheduler(
            [0, 1, 0], [1.0, 2.0, 0.5], n_q=3, mode="simultaneous", **_AT_M
        ),
        _converging_thetas(3, 3, 30),
        1,
    ),
    # sequential with several regions: only the active region's theta is read (at its checks),
    # so a change of another region's theta at M has no effect at any fixed lag; the checks
    # that no output changes before or at M (no feedthrough) still run
    "sequential": (
        lambda: blocks.RegionScheduler(
            [0, 0, 1],
            [1.0, 2.0, 3.0],
            n_q=2,
            warmup=30,
            min_dwell=40,
            max_dwell=90,
            check_every=7,
        ),
        _converging_thetas(3, 2, 40, moving=(1,)),
        None,
    ),
    "sequential_options_joint": (
        lambda: blocks.RegionScheduler(
            [1, 0, 1],  # 3 regions, 2 actuators as in "sequential": the same compiled loop
            [1.0, 2.0, 0.5],
            n_q=2,
            warmup=20,
            min_dwell=33,
            max_dwell=80,
            check_every=10,
            tol=0.05,
            identify_during_control=True,
            excite_during_control=True,
            joint_dwell=60,
        ),
        _converging_thetas(3, 2, 50, moving=(0,)),
        None,
    ),
}


@pytest.mark.parametrize("case", sorted(SCHEDULER_CASES))
def test_scheduler_contract(case, check_contract):
    make, inputs, lag = SCHEDULER_CASES[case]
    check_contract(make, inputs, later_effect=lag)


# -- excitation --------------------------------------------------------------------------------

_TAPS = np.array([[0.5, 0.25, 0.1, -0.05], [0.2, -0.3, 0.4, 0.1], [0.3, 0.3, -0.2, 0.0]])
_BAND = np.random.default_rng(60).integers(0, 3, N).astype(float)
_BAND_CHANGED = _BAND.copy()
_BAND_CHANGED[M] = (_BAND[M] + 1) % 3
_SEQ = _x(N, 61)

EXCITATION_CASES = {
    # (make, inputs, perturb, later_effect)
    "white_sequence": (
        lambda: blocks.Excitation(sequence=_SEQ),
        {"level": _x(N, 62), "band": _BAND},
        None,
        None,  # white: 'band' is not used at all (no feedthrough and no later effect)
    ),
    "white_seeded_unit": (
        lambda: blocks.Excitation(seed=3, unit_output=True),
        {"level": _x(N, 63), "band": _BAND},
        None,
        None,
    ),
    "band_limited": (
        lambda: blocks.Excitation(sequence=_SEQ, taps=_TAPS),
        {"level": _x(N, 64), "band": _BAND},
        {"band": _BAND_CHANGED},
        1,
    ),
    "band_limited_seeded_unit": (
        lambda: blocks.Excitation(seed=4, taps=_TAPS, unit_output=True),
        {"level": _x(N, 65), "band": _BAND},
        {"band": _BAND_CHANGED},
        1,
    ),
    "recorded_white": (
        lambda: blocks.RecordedExcitation(_SEQ),
        {"level": _x(N, 66), "band": _BAND},
        None,
        None,
    ),
    "recorded_band_limited_unit": (
        lambda: blocks.RecordedExcitation(_SEQ, taps=_TAPS, unit_output=True),
        {"level": _x(N, 67), "band": _BAND},
        {"band": _BAND_CHANGED},
        1,
    ),
}


@pytest.mark.parametrize("case", sorted(EXCITATION_CASES))
def test_excitation_contract(case, check_contract):
    make, inputs, perturb, lag = EXCITATION_CASES[case]
    check_contract(make, inputs, perturb=perturb, later_effect=lag)


# -- joint phase -------------------------------------------------------------------------------

# the joint controller starts at the first enabled sample: on from M (perturbed: from M + 1) so
# that theta_init acts at M (it is read until the start), and off again from 300 (freeze)
_JOINT_EN = ((np.arange(N) >= M) & (np.arange(N) < 300)).astype(float)
_JOINT_EN_LATE = _JOINT_EN.copy()
_JOINT_EN_LATE[M] = 0.0
# a watched joint controller: muted for a while after it started, then reset
_JOINT_COMMAND = np.zeros(N)
_JOINT_COMMAND[230:240] = 1.0
_JOINT_COMMAND[260] = 2.0
# the follower copies theta_joint while enable is off and adapts while on: off at M only, so
# theta_joint(M) is taken at M and x(M) (a past tap at M + 1) and e (changed from M on) act
# through the step at M + 1, all visible at M + 2
_FOLLOW_EN = OFF_AT_M
_E_FROM_M = _x(N, 70) + np.where(np.arange(N) >= M, 1.5, 0.0)

JOINT_CASES = {
    # (make, inputs, perturb, later_effect, n_debug)
    "xcorr": (
        lambda: blocks.CrossCorrelationIdentifier(8, 2.0),
        {"e": _x(N, 71), "w": _x(N, 72), "enable": ON},
        {"enable": OFF_AT_M},
        1,
        120,
    ),
    "xcorr_one_tap": (
        lambda: blocks.CrossCorrelationIdentifier(1, 0.5),
        {"e": _x(N, 73), "w": _x(N, 74), "enable": ON},
        {"enable": OFF_AT_M},
        1,
        120,
    ),
    "fir_reference": (
        lambda: blocks.FIRReference(6),
        {"a": _x(N, 75), "g": _x((N, 6), 76), "enable": ON},
        {"enable": OFF_AT_M},
        1,
        120,
    ),
    "joint_controller": (
        lambda: blocks.JointFxRLSController(2, 3, lam=0.99),
        {
            "a": _x((N, 2), 77),
            "x": _x((N, 2), 78),
            "e": _x(N, 79),
            "enable": _JOINT_EN,
            "theta_init": 0.3 * _x((N, 6), 80),
        },
        {"enable": _JOINT_EN_LATE},
        1,
        N,  # debug equals JIT over the adaptation too (it starts at M)
    ),
    "joint_controller_one_region_one_tap": (
        lambda: blocks.JointFxRLSController(1, 1, lam=0.99),
        {
            "a": _x(N, 81),
            "x": _x(N, 82),
            "e": _x(N, 83),
            "enable": _JOINT_EN,
            "theta_init": 0.3 * _x(N, 84),
        },
        {"enable": _JOINT_EN_LATE},
        1,
        N,
    ),
    "follower": (
        lambda: blocks.FxRLSFollower(3, lam=0.99),
        {
            "a": _x(N, 85),
            "x": _x(N, 86),
            "e": _x(N, 70),
            "enable": _FOLLOW_EN,
            "excited": np.zeros(N),
            "theta_joint": _x((N, 3), 87),
        },
        {"enable": ON, "e": _E_FROM_M},
        2,
        120,
    ),
    "xcorr_varying_level": (
        lambda: blocks.CrossCorrelationIdentifier(8, None),
        {"e": _x(N, 95), "w": _x(N, 96), "enable": ON, "x": 3.0 * _x(N, 96)},
        {"enable": OFF_AT_M},
        1,
        120,
    ),
    "joint_controller_watched_fitted_prior": (
        lambda: blocks.JointFxRLSController(2, 3, lam=0.99, p0=None, prior=20, watched=True),
        {
            "a": _x((N, 2), 97),
            "x": _x((N, 2), 98),
            "e": _x(N, 99),
            "enable": _JOINT_EN,
            "theta_init": 0.3 * _x((N, 6), 100),
            "command": _JOINT_COMMAND,
            "bands": _x((N, 2), 105),
        },
        {"enable": _JOINT_EN_LATE},
        # x, e and bands act only once the prior's 20 samples are measured; a command at its
        # changes
        {"enable": 1, "x": None, "e": None, "command": None, "bands": None},
        N,
    ),
    "follower_watching": (
        lambda: blocks.FxRLSFollower(
            3, lam=0.99, supervisor_window=1_001, supervisor_bands=2, supervisor_slot=1
        ),
        {
            "a": _x(N, 101),
            "x": _x(N, 102),
            "e": _x(N, 70),
            "enable": _FOLLOW_EN,
            "excited": np.zeros(N),
            "bands": _x((N, 2), 103),
            "command": np.zeros(N),
            "region": np.where(np.arange(N) < 100, 0.0, 2.0),
            "theta_joint": _x((N, 3), 104),
            "joint": (np.arange(N) >= 300).astype(float),
        },
        {"enable": ON, "e": _E_FROM_M},
        # at window ends / from 300 on
        {"bands": None, "command": None, "region": None, "joint": None},
        120,
    ),
    "follower_scalar_delayed": (
        lambda: blocks.FxRLSFollower(1, lam=0.99, delay=1),
        {
            "a": _x(N, 88),
            "x": _x(N, 89),
            "e": _x(N, 70),
            "enable": _FOLLOW_EN,
            "excited": np.zeros(N),
            "theta_joint": _x(N, 90),
        },
        {"enable": ON, "e": _E_FROM_M},
        2,
        120,
    ),
}


@pytest.mark.parametrize("case", sorted(JOINT_CASES))
def test_joint_contract(case, check_contract):
    make, inputs, perturb, lag, n_debug = JOINT_CASES[case]
    if isinstance(lag, dict):
        lag = {**dict.fromkeys(inputs, 1 if "excited" not in inputs else 2), **lag}
    if "excited" in inputs:
        lag = {**(lag if isinstance(lag, dict) else dict.fromkeys(inputs, lag)), "excited": None}
    check_contract(make, inputs, perturb=perturb, later_effect=lag, n_debug=n_debug)


# -- core blocks not checked in their family's file ---------------------------------------------

_H = np.array([[0.4, 0.3, -0.2, 0.1], [0.2, -0.5, 0.3, 0.2], [-0.3, 0.1, 0.6, -0.1]])
_SEL = np.random.default_rng(91).integers(0, 3, N).astype(float)
_SEL_CHANGED = _SEL.copy()
_SEL_CHANGED[M] = (_SEL[M] + 1) % 3

CORE_CASES = {
    # (make, inputs, perturb, later_effect)
    "probe": (lambda: blocks.Probe(), {"in": _x(N, 92)}, None, None),  # a sink: no outputs
    "probe_decimated_vector": (lambda: blocks.Probe(3), {"in": _x((N, 3), 93)}, None, None),
    "firbank_select": (
        lambda: blocks.FIRBank(_H, select=[2, 0, 1]),
        {"in": _x(N, 94), "select": _SEL},
        {"select": _SEL_CHANGED},
        1,
    ),
    "firbank_select_vector_with_none": (
        lambda: blocks.FIRBank(_H, vector=True, select=[1, -1, 0]),
        {"in": _x(N, 95), "select": np.where(_SEL == 1, 0.0, _SEL)},
        {"select": np.where(_SEL_CHANGED == 1, 0.0, _SEL_CHANGED)},
        1,
    ),
}


@pytest.mark.parametrize("case", sorted(CORE_CASES))
def test_core_contract(case, check_contract):
    make, inputs, perturb, lag = CORE_CASES[case]
    check_contract(make, inputs, perturb=perturb, later_effect=lag)


def test_every_block_class_is_checked():
    """Each block class of freqsep.blocks appears in a contract case of some test file."""
    here = Path(__file__).parent
    text = "".join(p.read_text() for p in here.glob("test_*.py") if "contract" in p.read_text())
    classes = [
        name
        for name, obj in vars(blocks).items()
        if inspect.isclass(obj) and issubclass(obj, blocks.Block) and obj is not blocks.Block
    ]
    assert len(classes) >= 20
    missing = [c for c in classes if f"blocks.{c}(" not in text and f"blocks.{c}." not in text]
    assert not missing, f"block classes never given to check_block: {missing}"
