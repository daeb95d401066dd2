"""IIR against scipy (sosfilt, lfilter, zpk2tf, cont2discrete, dlsim, freqz) and python-control."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import signal

from freqsep import blocks

FS = 41_760.0
N = 3000


def _x(n=N, seed=0):
    return np.random.default_rng(seed).standard_normal(n)


def _impulse(n: int) -> np.ndarray:
    x = np.zeros(n)
    x[0] = 1.0
    return x


def _close(y, ref, rtol):
    scale = np.max(np.abs(ref))
    np.testing.assert_allclose(y, ref, rtol=0, atol=rtol * scale)


# -- from_sos --------------------------------------------------------------------------------


def test_from_sos_equals_sosfilt(run_block):
    sos = signal.butter(6, 0.1, output="sos")
    u = _x()
    y = run_block(blocks.IIR.from_sos(sos), {"in": u}, N)["out"]
    _close(y, signal.sosfilt(sos, u), 1e-12)


def test_from_sos_with_a_delaying_section_and_unnormalised_a0(run_block):
    sos = np.array([[0.0, 0.4, 0.1, 2.0, -1.0, 0.3], [1.0, 0.5, 0.0, 1.0, 0.2, 0.0]])
    blk = blocks.IIR.from_sos(sos)
    assert not blk.input("in").feedthrough
    u = _x()
    y = run_block(blk, {"in": u}, N)["out"]
    ref = signal.lfilter(sos[1, :3], sos[1, 3:], signal.lfilter(sos[0, :3], sos[0, 3:], u))
    _close(y, ref, 1e-12)


# -- from_tf ---------------------------------------------------------------------------------


@pytest.mark.parametrize("form", ["sos", "direct"])
@pytest.mark.parametrize(
    "b", [[0.0, 0.5, 0.2], [0.0, 0.0, 0.3, -0.1]], ids=["one_leading_zero", "two_leading_zeros"]
)
def test_from_tf_with_b0_zero_has_no_shift(run_block, b, form):
    a = [1.0, -1.2, 0.5]
    blk = blocks.IIR.from_tf(b, a, form=form)
    assert not blk.input("in").feedthrough
    h = run_block(blk, {"in": _impulse(200)}, 200)["out"]
    ref = signal.lfilter(b, a, _impulse(200))
    np.testing.assert_allclose(h, ref, rtol=0, atol=1e-14)
    lead = np.flatnonzero(np.asarray(b))[0]
    assert np.all(h[:lead] == 0.0) and h[lead] == b[lead]
    u = _x()
    y = run_block(blocks.IIR.from_tf(b, a, form=form), {"in": u}, N)["out"]
    _close(y, signal.lfilter(b, a, u), 1e-12)


@pytest.mark.parametrize("form", ["sos", "direct"])
def test_from_tf_order_10_lowpass_equals_lfilter(run_block, form):
    b, a = signal.butter(10, 0.2)
    u = _x()
    y = run_block(blocks.IIR.from_tf(b, a, form=form), {"in": u}, N)["out"]
    _close(y, signal.lfilter(b, a, u), 1e-9)
    _close(y, signal.sosfilt(signal.butter(10, 0.2, output="sos"), u), 1e-9)


@pytest.mark.parametrize("form", ["sos", "direct"])
def test_from_tf_unnormalised_and_unequal_lengths(run_block, form):
    b, a = [2.0, 1.0], [4.0, -2.0, 0.4, 0.1]
    u = _x()
    y = run_block(blocks.IIR.from_tf(b, a, form=form), {"in": u}, N)["out"]
    _close(y, signal.lfilter(b, a, u), 1e-12)


# -- from_zpk --------------------------------------------------------------------------------


def test_from_zpk_with_fewer_zeros_than_poles_equals_lfilter_of_zpk2tf(run_block):
    z = [-0.5]
    p = [0.9, 0.5 + 0.3j, 0.5 - 0.3j]
    k = 0.2
    b, a = signal.zpk2tf(z, p, k)  # descending powers of z: pad b to the length of a
    b = np.r_[np.zeros(a.size - b.size), b]
    blk = blocks.IIR.from_zpk(z, p, k)
    assert not blk.input("in").feedthrough
    h = run_block(blk, {"in": _impulse(300)}, 300)["out"]
    np.testing.assert_allclose(h, signal.lfilter(b, a, _impulse(300)), rtol=0, atol=1e-14)
    assert h[0] == 0.0 and h[1] == 0.0 and h[2] == pytest.approx(k, abs=1e-15)
    u = _x()
    y = run_block(blocks.IIR.from_zpk(z, p, k), {"in": u}, N)["out"]
    _close(y, signal.lfilter(b, a, u), 1e-12)


def test_from_zpk_pure_gain_and_equal_degree(run_block):
    u = _x(500)
    y = run_block(blocks.IIR.from_zpk([], [], 3.0), {"in": u}, 500)["out"]
    np.testing.assert_allclose(y, 3.0 * u, rtol=1e-15)
    z, p, k = [0.3, -0.7], [0.8, -0.2], 1.5
    b, a = signal.zpk2tf(z, p, k)
    y = run_block(blocks.IIR.from_zpk(z, p, k), {"in": u}, 500)["out"]
    _close(y, signal.lfilter(b, a, u), 1e-12)


# -- from_control ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ctrl_tf() -> control.TransferFunction:
    # 0.5 z + 0.2 over z^2 - 1.2 z + 0.5 : relative degree 1 (b0 = 0 in z^-1)
    return control.tf([0.5, 0.2], [1.0, -1.2, 0.5], 1.0 / FS)


def test_from_control_transfer_function(run_block, ctrl_tf):
    blk = blocks.IIR.from_control(ctrl_tf)
    assert blk.fs == pytest.approx(FS)
    assert not blk.input("in").feedthrough
    u = _x()
    y = run_block(blk, {"in": u}, N)["out"]
    ref = signal.lfilter([0.0, 0.5, 0.2], [1.0, -1.2, 0.5], u)
    _close(y, ref, 1e-12)
    t, yc = control.forced_response(ctrl_tf, U=u)
    _close(y, yc, 1e-10)


def test_from_control_state_space(run_block):
    A = np.array([[0.9, 0.2], [-0.1, 0.7]])
    B = np.array([[1.0], [0.5]])
    C = np.array([[0.3, -0.4]])
    D = np.array([[0.25]])
    sys = control.ss(A, B, C, D, 1.0 / FS)
    blk = blocks.IIR.from_control(sys, form="direct")
    assert blk.input("in").feedthrough
    u = _x()
    y = run_block(blk, {"in": u}, N)["out"]
    _, yd, _ = signal.dlsim((A, B, C, D, 1.0 / FS), u)
    _close(y, yd[:, 0], 1e-11)


def test_from_control_scipy_dlti(run_block):
    sys = signal.dlti([1.0, 0.5], [1.0, -0.5, 0.06], dt=1.0 / FS)
    u = _x()
    y = run_block(blocks.IIR.from_control(sys), {"in": u}, N)["out"]
    _, yd = signal.dlsim(sys, u)
    _close(y, yd[:, 0], 1e-12)


def test_from_control_rejects_a_mismatched_rate(ctrl_tf):
    with pytest.raises(blocks.BlockError) as info:
        blocks.IIR.from_control(ctrl_tf, fs=FS / 2)
    msg = str(info.value)
    assert "41760" in msg and "20880" in msg and "IIR" in msg


def test_from_control_rejects_continuous_mimo_and_other_objects():
    with pytest.raises(blocks.BlockError, match="discrete"):
        blocks.IIR.from_control(control.tf([1.0], [1.0, 1.0]))
    mimo = control.ss(np.eye(2) * 0.5, np.eye(2), np.eye(2), np.zeros((2, 2)), 1.0 / FS)
    with pytest.raises(blocks.BlockError, match="SISO"):
        blocks.IIR.from_control(mimo)
    with pytest.raises(blocks.BlockError, match="list"):
        blocks.IIR.from_control([1.0, 2.0])


# -- from_modes ------------------------------------------------------------------------------

MODES = [(607.0, 0.02, (2 * np.pi * 607.0) ** 2), (1845.0, 0.05, 3.0e7), (0.0, 0.0, 2.0e6)]
DIRECT = 0.1


def _zoh_modes_reference(u: np.ndarray) -> np.ndarray:
    """Sum of scipy zoh discretisations of x1' = x2, x2' = -w^2 x1 - 2 zeta w x2 + g u."""
    y = DIRECT * u
    for f, zeta, gain in MODES:
        w = 2 * np.pi * f
        A = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
        B = np.array([[0.0], [gain]])
        Ad, Bd, Cd, Dd, _ = signal.cont2discrete(
            (A, B, np.array([[1.0, 0.0]]), np.zeros((1, 1))), 1.0 / FS, method="zoh"
        )
        y = y + signal.dlsim((Ad, Bd, Cd, Dd, 1.0 / FS), u)[1][:, 0]
    return y


def test_from_modes_equals_sum_of_zoh_modes(run_block):
    blk = blocks.IIR.from_modes(MODES, fs=FS, direct=DIRECT)
    assert blk.form == "parallel" and blk.input("in").feedthrough
    u = _x()
    y = run_block(blk, {"in": u}, N)["out"]
    _close(y, _zoh_modes_reference(u), 1e-10)


def test_from_modes_accepts_discrete_sos_rows(run_block):
    row = [0.0, 0.3, 0.1, 1.0, -1.5, 0.7]
    blk = blocks.IIR.from_modes([row, (1000.0, 0.1, 4.0e7)], fs=FS)
    assert not blk.input("in").feedthrough
    u = _x()
    y = run_block(blk, {"in": u}, N)["out"]
    one = blocks.IIR.from_modes([(1000.0, 0.1, 4.0e7)], fs=FS).sos[0]
    ref = signal.lfilter(row[:3], row[3:], u) + signal.lfilter(one[:3], one[3:], u)
    _close(y, ref, 1e-12)


# -- freqresp --------------------------------------------------------------------------------

F_HZ = np.linspace(0.0, FS / 2, 257)
F_AC = F_HZ[1:]  # a gain / s^2 mode is infinite at 0 Hz


def test_freqresp_cascade_equals_sosfreqz():
    sos = signal.butter(6, 0.1, output="sos")
    h = blocks.IIR.from_sos(sos, fs=FS).freqresp(F_HZ)
    _, ref = signal.sosfreqz(sos, worN=F_HZ, fs=FS)
    np.testing.assert_allclose(h, ref, rtol=1e-12, atol=1e-14)


def test_freqresp_direct_and_tf_equal_freqz():
    b, a = [0.0, 0.5, 0.2], [1.0, -1.2, 0.5]
    _, ref = signal.freqz(b, a, worN=F_HZ, fs=FS)
    for form in ("direct", "sos"):
        h = blocks.IIR.from_tf(b, a, form=form).freqresp(F_HZ, fs=FS)
        np.testing.assert_allclose(h, ref, rtol=1e-11, atol=1e-13, err_msg=form)


def test_freqresp_parallel_equals_sum_of_mode_responses():
    blk = blocks.IIR.from_modes(MODES, fs=FS, direct=DIRECT)
    # reference: C (z I - Ad)^-1 Bd of each mode's zoh state-space model, summed
    z = np.exp(2j * np.pi * F_AC / FS)
    ref = np.full(F_AC.shape, DIRECT, dtype=complex)
    for f, zeta, gain in MODES:
        w = 2 * np.pi * f
        A = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
        B = np.array([[0.0], [gain]])
        Ad, Bd, *_ = signal.cont2discrete(
            (A, B, np.array([[1.0, 0.0]]), np.zeros((1, 1))), 1.0 / FS, method="zoh"
        )
        for i, zi in enumerate(z):
            ref[i] += np.linalg.solve(zi * np.eye(2) - Ad, Bd)[0, 0]
    np.testing.assert_allclose(blk.freqresp(F_AC), ref, rtol=1e-9, atol=1e-12)
    with pytest.raises(blocks.BlockError, match="parallel"):
        blk.sos_array()


def test_freqresp_needs_fs():
    with pytest.raises(blocks.BlockError, match="fs"):
        blocks.IIR.from_tf([1.0], [1.0, -0.5]).freqresp([100.0])


def test_sos_array_of_direct_form_reproduces_the_filter():
    b, a = signal.butter(4, 0.3)
    sos = blocks.IIR.from_tf(b, a, form="direct").sos_array()
    u = _x()
    _close(signal.sosfilt(sos, u), signal.lfilter(b, a, u), 1e-12)


# -- contract --------------------------------------------------------------------------------

IIR_CASES = {
    "cascade": lambda: blocks.IIR.from_sos(signal.butter(4, 0.2, output="sos")),
    "cascade_delayed": lambda: blocks.IIR.from_tf([0.0, 0.5, 0.2], [1.0, -1.2, 0.5]),
    "parallel": lambda: blocks.IIR.from_modes(MODES, fs=FS, direct=DIRECT),
    "parallel_delayed": lambda: blocks.IIR.from_modes(MODES, fs=FS),
    "direct": lambda: blocks.IIR.from_tf([0.3, 0.5, 0.2], [1.0, -1.2, 0.5], form="direct"),
    "direct_delayed": lambda: blocks.IIR.from_tf([0.0, 0.5, 0.2], [1.0, -1.2, 0.5], form="direct"),
}


@pytest.mark.parametrize("case", sorted(IIR_CASES))
def test_iir_contract(case, check_contract):
    check_contract(IIR_CASES[case], {"in": _x(400, 5)})


# -- parameter validation --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "param"),
    [
        (lambda: blocks.IIR.from_sos(np.ones((2, 5))), "sos"),
        (lambda: blocks.IIR.from_sos(np.ones((2, 6, 1))), "sos"),
        (lambda: blocks.IIR.from_sos([[1.0, 0.0, 0.0, 0.0, 0.1, 0.0]]), "sos"),
        (lambda: blocks.IIR.from_sos([[1.0, 0.0, 0.0, 1.0, np.nan, 0.0]]), "sos"),
        (lambda: blocks.IIR.from_tf([1.0], [0.0, 1.0]), "a"),
        (lambda: blocks.IIR.from_tf([], [1.0]), "b"),
        (lambda: blocks.IIR.from_tf([1.0], [1.0, 0.5], form="lattice"), "form"),
        (lambda: blocks.IIR(sos=[[1.0, 0, 0, 1.0, 0, 0]], form="modal"), "form"),
        (lambda: blocks.IIR.from_zpk([0.1, 0.2], [0.5], 1.0), "z"),
        (lambda: blocks.IIR.from_modes([(100.0, 0.1)], fs=FS), "modes[0]"),
        (lambda: blocks.IIR.from_modes([], fs=FS), "modes"),
        (lambda: blocks.IIR.from_modes([(100.0, 0.1, 1.0)], fs=-1.0), "fs"),
        (lambda: blocks.IIR.from_modes([(np.nan, 0.1, 1.0)], fs=FS), "modes[0]"),
        (lambda: blocks.IIR.from_modes([(1.0, 0.1, 1.0), ("a", 1, 1)], fs=FS), "modes[1]"),
        (lambda: blocks.IIR.from_modes([(100.0, 0.1, 1.0)], fs=FS, direct="x"), "direct"),
        (lambda: blocks.IIR.from_modes([(100.0, 0.1, 1.0)], fs=FS, direct=np.nan), "direct"),
        (lambda: blocks.IIR.from_zpk([], [0.5], np.nan), "k"),
        (lambda: blocks.IIR.from_zpk([], ["a"], 1.0), "p"),
        (lambda: blocks.IIR.from_zpk([np.inf], [0.5], 1.0), "z"),
        (lambda: blocks.IIR.from_tf([1.0], [1.0, 0.5]).freqresp([1.0], fs=-1.0), "fs"),
    ],
)
def test_iir_parameter_errors_name_block_and_parameter(make, param):
    with pytest.raises(blocks.BlockError) as info:
        make()
    assert isinstance(info.value, ValueError)
    assert "IIR" in str(info.value) and f"'{param}'" in str(info.value)
