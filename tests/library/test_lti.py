"""Tests of freqsep.library.lti against scipy.signal, python-control and closed forms."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal as sg

from freqsep.library import lti

FS = 41_760.0
F = np.linspace(0.0, FS / 2, 513)


def _stable_tf(rng, order, b0_zero=False):
    poles = 0.95 * np.exp(1j * rng.uniform(0.1, 3.0, order // 2))
    a = np.real(np.poly(np.concatenate([poles, poles.conj()])))
    b = rng.standard_normal(order + 1)
    if b0_zero:
        b[0] = 0.0
    return b, a


# ------------------------------------------------------------------------------- DiscreteTF


@pytest.mark.parametrize("b0_zero", [False, True])
def test_tf_freqresp_equals_freqz(b0_zero):
    b, a = _stable_tf(np.random.default_rng(1), 8, b0_zero)
    tf = lti.DiscreteTF(b, a, FS)
    _, ref = sg.freqz(b, a, worN=F, fs=FS)
    np.testing.assert_allclose(tf.freqresp(F), ref, rtol=1e-13, atol=0)


def test_tf_b0_zero_kept_in_impulse_and_state_space():
    b, a = _stable_tf(np.random.default_rng(2), 6, b0_zero=True)
    tf = lti.DiscreteTF(b, a, FS)
    imp = np.zeros(200)
    imp[0] = 1.0
    ref = sg.lfilter(b, a, imp)
    assert tf.num[0] == 0.0 and tf.impulse(200)[0] == 0.0
    np.testing.assert_allclose(tf.impulse(200), ref, rtol=0, atol=1e-14)
    ss = tf.to_ss()
    assert ss.D[0, 0] == 0.0
    np.testing.assert_allclose(ss.impulse(200), ref, rtol=0, atol=1e-12)
    _, h = sg.freqz(b, a, worN=F, fs=FS)
    np.testing.assert_allclose(ss.freqresp(F), h, rtol=1e-10)


def test_tf_normalises_and_rejects_bad_coefficients():
    tf = lti.DiscreteTF([2.0, 1.0], [2.0, -1.0], FS)
    np.testing.assert_allclose(tf.den, [1.0, -0.5])
    np.testing.assert_allclose(tf.num, [1.0, 0.5])
    with pytest.raises(lti.LTIError, match="den\\[0\\]"):
        lti.DiscreteTF([1.0], [0.0, 1.0], FS)
    with pytest.raises(lti.LTIError, match="fs"):
        lti.DiscreteTF([1.0], [1.0], -3.0)


# ------------------------------------------------------------------------------ DiscreteSOS


def test_sos_freqresp_simulate_and_ss():
    sos = sg.butter(6, [1000, 5000], btype="bandpass", fs=FS, output="sos")
    m = lti.DiscreteSOS(sos, FS)
    _, ref = sg.sosfreqz(sos, worN=F, fs=FS)
    np.testing.assert_allclose(m.freqresp(F), ref, rtol=1e-10, atol=1e-14)
    u = np.random.default_rng(3).standard_normal(3000)
    np.testing.assert_allclose(m.simulate(u), sg.sosfilt(sos, u), rtol=0, atol=1e-13)
    np.testing.assert_allclose(m.to_ss().simulate(u), sg.sosfilt(sos, u), rtol=0, atol=1e-10)
    with pytest.raises(lti.LTIError, match="\\(n_sections, 6\\)"):
        lti.DiscreteSOS(np.zeros((2, 5)), FS)


# ----------------------------------------------------------------------- DiscreteStateSpace


def _random_ss(rng, n=6, m=1, p=1):
    A = rng.standard_normal((n, n))
    A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


def test_ss_freqresp_and_simulate_equal_scipy():
    A, B, C, D = _random_ss(np.random.default_rng(4))
    m = lti.DiscreteStateSpace(A, B, C, D, FS)
    w = 2 * np.pi * F[1:] / FS
    _, ref = sg.dfreqresp((A, B, C, D, 1 / FS), w=w)
    np.testing.assert_allclose(m.freqresp(F[1:]), ref, rtol=1e-11)
    u = np.random.default_rng(5).standard_normal(500)
    _, y, _ = sg.dlsim((A, B, C, D, 1 / FS), u)
    np.testing.assert_allclose(m.simulate(u), y[:, 0], rtol=0, atol=1e-12)


def test_ss_mimo_shapes_and_select():
    A, B, C, D = _random_ss(np.random.default_rng(6), n=5, m=2, p=3)
    m = lti.DiscreteStateSpace(A, B, C, D, FS)
    H = m.freqresp(F[:7])
    assert H.shape == (7, 3, 2)
    sub = m.select(2, 1)
    np.testing.assert_allclose(sub.freqresp(F[:7]), H[:, 2, 1], rtol=1e-12)
    u = np.random.default_rng(7).standard_normal((300, 2))
    _, y, _ = sg.dlsim((A, B, C, D, 1 / FS), u)
    np.testing.assert_allclose(m.simulate(u), y, rtol=0, atol=1e-12)


def test_block_diagonal_simulation_equals_dense():
    modes = [(0.0, 0.0, 1.0), (3000.0, 0.02, -0.5), (9000.0, 0.01, 0.3)]
    d = lti.modal(modes, gain=2.0).c2d(FS)
    assert d.block_sizes == (2, 2, 2)
    dense = lti.DiscreteStateSpace(d.A, d.B, d.C, d.D, FS)
    u = np.random.default_rng(8).standard_normal(2000)
    np.testing.assert_allclose(d.simulate(u), dense.simulate(u), rtol=1e-13, atol=1e-13)


def test_held_resample_equals_held_input_then_decimation():
    A, B, C, D = _random_ss(np.random.default_rng(9), n=4)
    m = lti.DiscreteStateSpace(A, B, C, D, 2 * FS)
    u = np.random.default_rng(10).standard_normal(400)
    y_fast = m.simulate(np.repeat(u, 3))[::3]
    slow = m.held_resample(3)
    assert slow.fs == pytest.approx(2 * FS / 3)
    np.testing.assert_allclose(slow.simulate(u), y_fast, rtol=0, atol=1e-12)


# -------------------------------------------------------------------------- modal builder


def test_modal_zoh_equals_python_control_mode_by_mode():
    fs = 1.008e6
    modes = [(0.0, 0.0, 1.0)] + [
        (f, z, k)
        for f, z, k in zip(
            [5300, 6100, 8050, 9600, 14800, 21000, 26000, 26600, 29000, 32200, 38300, 44800],
            [0.02, 0.04, 0.01, 0.03, 0.01, 0.02, 0.012, 0.007, 0.01, 0.03, 0.01, 0.01],
            [-1.0, 0.1, 0.04, -0.7, -0.2, 3.0, -3.2, 2.1, -1.5, 2.0, -0.2, -0.5],
            strict=True,
        )
    ]
    gain = 3.7976e7
    d = lti.modal(modes, gain=gain).c2d(fs)
    f = np.logspace(2, np.log10(0.45 * fs), 400)
    z = np.exp(2j * np.pi * f / fs)
    ref = np.zeros_like(z)
    for fm, zeta, kappa in modes:
        w = 2 * np.pi * fm
        g = control.tf([gain * kappa], [1.0, 2 * zeta * w, w * w])
        ref += control.c2d(control.ss(g), 1 / fs, "zoh")(z)
    np.testing.assert_allclose(d.freqresp(f), ref, rtol=1e-8)


def test_rigid_body_zoh_closed_form():
    T = 1 / FS
    d = lti.modal([(0.0, 0.0, 1.0)], gain=5.0).c2d(FS)
    f = np.array([10.0, 100.0, 1000.0, 10000.0])
    z = np.exp(2j * np.pi * f / FS)
    ref = 5.0 * T * T / 2 * (z + 1) / (z - 1) ** 2
    np.testing.assert_allclose(d.freqresp(f), ref, rtol=1e-10)


def test_continuous_freqresp_equals_scipy_and_balancing_keeps_it():
    num, den = [3.0, 2.0e4], [1.0, 300.0, 2.5e6, 4.6e7]
    c = lti.ContinuousStateSpace.from_tf(num, den)
    f = np.logspace(0, 4, 50)
    _, ref = sg.freqs(num, den, worN=2 * np.pi * f)
    np.testing.assert_allclose(c.freqresp(f), ref, rtol=1e-11)
    np.testing.assert_allclose(c.balanced().freqresp(f), ref, rtol=1e-11)
    two = c.balanced().then(c.balanced())
    np.testing.assert_allclose(two.freqresp(f), ref * ref, rtol=1e-10)
    np.testing.assert_allclose(c.plus(c).freqresp(f), 2 * ref, rtol=1e-11)


def test_small_expm_equals_scipy():
    rng = np.random.default_rng(11)
    for scale in (1e-4, 0.3, 5.0):
        M = rng.standard_normal((4, 4)) * scale
        ref = scipy.linalg.expm(M)
        np.testing.assert_allclose(lti._expm(M), ref, rtol=1e-12, atol=1e-14 * np.abs(ref).max())


# ---------------------------------------------------------------------------- composition


def test_series_parallel_feedback_against_polynomial_products():
    rng = np.random.default_rng(12)
    b1, a1 = _stable_tf(rng, 4, b0_zero=True)
    b2, a2 = _stable_tf(rng, 4)
    g1, g2 = lti.DiscreteTF(b1, a1, FS), lti.DiscreteTF(b2, a2, FS)
    _, h1 = sg.freqz(b1, a1, worN=F, fs=FS)
    _, h2 = sg.freqz(b2, a2, worN=F, fs=FS)
    s = lti.series(g1, g2)
    p = lti.parallel(g1, g2)
    fb = lti.feedback(g1, g2)  # g1 / (1 + g1 g2)
    for model, ref in ((s, h1 * h2), (p, h1 + h2), (fb, h1 / (1 + h1 * h2))):
        np.testing.assert_allclose(model.freqresp(F), ref, rtol=1e-9)
        # the realisation itself (not only the factor formula) has that response
        raw = lti.DiscreteStateSpace(model.A, model.B, model.C, model.D, FS)
        np.testing.assert_allclose(raw.freqresp(F), ref, rtol=1e-8)
    u = rng.standard_normal(400)
    y1 = sg.lfilter(b1, a1, u)
    np.testing.assert_allclose(s.simulate(u), sg.lfilter(b2, a2, y1), rtol=0, atol=1e-10)
    np.testing.assert_allclose(
        (g2 @ g1).freqresp(F), h1 * h2, rtol=1e-9
    )  # @ is "right operand first"
    np.testing.assert_allclose((g1 - g2).freqresp(F), h1 - h2, rtol=1e-9, atol=1e-12)
    with pytest.raises(lti.LTIError, match="sample rates differ"):
        lti.series(g1, lti.DiscreteTF(b2, a2, 2 * FS))


def test_delay_is_pure_shift():
    d = lti.delay(3, FS)
    np.testing.assert_allclose(d.impulse(6), [0, 0, 0, 1, 0, 0])
    np.testing.assert_allclose(d.freqresp(F), np.exp(-3j * 2 * np.pi * F / FS), rtol=1e-13)


# -------------------------------------------------------------------------------- as_model


def test_as_model_accepts_control_scipy_tuples_and_sos():
    b, a = [0.0, 0.2, 0.1], [1.0, -0.5, 0.06]
    _, ref = sg.freqz(b, a, worN=F, fs=FS)
    # python-control: descending powers of z, numerator shorter than the denominator
    ctf = control.tf([0.2, 0.1], [1.0, -0.5, 0.06], 1 / FS)
    css = control.ss(ctf)
    stf = sg.dlti([0.2, 0.1], [1.0, -0.5, 0.06], dt=1 / FS)
    sss = stf.to_ss()
    for obj in (ctf, css, stf, sss, (b, a), lti.DiscreteTF(b, a, FS)):
        m = lti.as_model(obj, fs=FS)
        np.testing.assert_allclose(m.freqresp(F), ref, rtol=1e-9, err_msg=type(obj).__name__)
    sos = np.array([[0.0, 0.2, 0.1, 1.0, -0.5, 0.06]])  # one section with b0 = 0
    np.testing.assert_allclose(lti.as_model(sos, fs=FS).freqresp(F), ref, rtol=1e-12)
    # b0 = 0 of a control TF is the same one-sample delay as lfilter's leading zero
    np.testing.assert_allclose(
        lti.as_model(ctf).impulse(20), sg.lfilter(b, a, np.eye(20)[0]), atol=1e-15
    )


def test_as_model_errors_name_the_problem():
    ctf = control.tf([1.0], [1.0, -0.5], 1e-3)
    with pytest.raises(lti.LTIError, match=r"dt=0\.001.*fs=1000.*fs=41760"):
        lti.as_model(ctf, fs=FS)
    with pytest.raises(lti.LTIError, match="continuous"):
        lti.as_model(control.tf([1.0], [1.0, 2.0]))
    with pytest.raises(lti.LTIError, match="accepted: .*python-control"):
        lti.as_model("not a model")
    with pytest.raises(lti.LTIError, match="needs fs"):
        lti.as_model(([1.0], [1.0]))


# ------------------------------------------------------------------------------- to_block


@pytest.mark.parametrize("kind", ["tf", "sos", "ss"])
def test_to_block_runs_like_the_model(kind):
    from freqsep import blocks, graphs

    rng = np.random.default_rng(13)
    b, a = _stable_tf(rng, 4, b0_zero=True)
    model = {
        "tf": lti.DiscreteTF(b, a, FS),
        "sos": lti.DiscreteSOS(sg.butter(4, 3000, fs=FS, output="sos"), FS),
        "ss": lti.modal([(2000.0, 0.05, 1.0), (7000.0, 0.02, -0.4)], gain=1e6).c2d(FS),
    }[kind]
    u = rng.standard_normal(1000)
    g = graphs.Graph(fs=FS)
    g.add("u", blocks.ArraySource(u))
    g.add("H", model.to_block())
    g.add("y", blocks.Probe())
    g.chain("u", "H", "y")
    y = g.compile().run(u.size)["y"]
    ref = model.simulate(u)
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-10 * np.max(np.abs(ref)))


# ------------------------------------------------------------ markov and sampled simulation


def _random_system(rng, n, m, p, blocks=None):
    if blocks is None:
        Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
        A = Q @ np.diag(rng.uniform(-0.97, 0.97, n)) @ Q.T
    else:
        A = scipy.linalg.block_diag(
            *[0.9 * np.linalg.qr(rng.standard_normal((b, b)))[0] for b in blocks]
        )
    return lti.DiscreteStateSpace(
        A,
        rng.standard_normal((n, m)),
        rng.standard_normal((p, n)),
        rng.standard_normal((p, m)),
        FS,
        blocks,
    )


@pytest.mark.parametrize("n_states", [5, 40])
def test_markov_equals_the_recursion_of_a_unit_impulse_on_each_input(n_states):
    # 40 states go through the doubling of matrix products, 5 through the recursion itself
    sys = _random_system(np.random.default_rng(n_states), n_states, 3, 2)
    H = sys.markov(301)
    assert H.shape == (301, 2, 3)
    for i in range(3):
        U = np.zeros((301, 3))
        U[0, i] = 1.0
        ref = sys.simulate(U)
        np.testing.assert_allclose(H[:, :, i], ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    np.testing.assert_array_equal(H[0], sys.D)


def test_impulse_shapes_follow_the_inputs_and_outputs():
    rng = np.random.default_rng(3)
    assert _random_system(rng, 30, 1, 1).impulse(7).shape == (7,)
    assert _random_system(rng, 30, 1, 2).impulse(7).shape == (7, 2)
    assert _random_system(rng, 30, 2, 2).impulse(7).shape == (7, 2, 2)
    with pytest.raises(lti.LTIError, match="positive"):
        _random_system(rng, 3, 1, 1).markov(0)


@pytest.mark.parametrize("factor", [1, 3, 20])
@pytest.mark.parametrize("blocks", [None, (2, 2, 3)])
def test_simulate_sampled_equals_every_factor_th_sample_of_simulate(factor, blocks):
    rng = np.random.default_rng(factor)
    sys = _random_system(rng, 7, 2, 2, blocks)
    u = rng.standard_normal((1001, 2))  # 1001 = 50 * 20 + 1: the last kept sample is the last one
    ref = sys.simulate(u)[::factor]
    got = sys.simulate_sampled(u, factor)
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    siso = _random_system(rng, 4, 1, 1)
    x = rng.standard_normal(998)
    np.testing.assert_allclose(
        siso.simulate_sampled(x, factor), siso.simulate(x)[::factor], rtol=0, atol=1e-12 * 30
    )
    with pytest.raises(lti.LTIError, match="factor"):
        sys.simulate_sampled(u, 0)
