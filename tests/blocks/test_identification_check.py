"""IdentificationCheck (blocks/identification_check.py): the in-band model error against a NumPy
reference of its definition, the gating of the controller's adaptation, and the block contract."""

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks

FS = 41_760.0
N_A, N_B, N_M, T = 2, 2, 3, 256
BAND = (4_000.0, 9_000.0)
A_TRUE = np.poly([0.8 * np.exp(0.9j), 0.8 * np.exp(-0.9j)]).real  # 1 - sum thA z^-j
B_TRUE = np.array([0.4, -0.25])  # z^-1, z^-2


def _theta(a_poly=A_TRUE, b=B_TRUE, m=(0.1, 0.2, 0.3)):
    return np.concatenate([-a_poly[1:], b, m])


def _impulse(b, a, taps=T):
    return signal.lfilter(np.r_[0.0, b], a, np.r_[1.0, np.zeros(taps - 1)])


def _reference_error(theta, g, points=64, x=None):
    """The definition, in NumPy: median over the band of |B/A X - G| / |G|."""
    f = np.linspace(max(BAND[0], 1.0), min(BAND[1], 0.999 * FS / 2), points)
    _, rh = signal.freqz(np.r_[0.0, theta[N_A : N_A + N_B]], np.r_[1.0, -theta[:N_A]], f, fs=FS)
    _, gm = signal.freqz(g, [1.0], f, fs=FS)
    if x is not None:
        rh = rh * signal.freqz(x, [1.0], f, fs=FS)[1]
    return float(np.median(np.abs(rh - gm) / np.abs(gm)))


def _check(**kw):
    return blocks.IdentificationCheck(N_A, N_B, N_A + N_B + N_M, T, BAND, fs=FS, **kw)


def _run(run_block, block, theta, g, identify, adapt=None):
    n = identify.size
    inputs = {
        "adapt": np.ones(n) if adapt is None else adapt,
        "theta": np.tile(theta, (n, 1)),
        "g": np.tile(g, (n, 1)),
        "identify": identify,
        "noise": np.zeros(n),
    }
    return run_block(block, inputs, n)["enable"]


def test_model_error_is_the_median_relative_error_in_band(make_rig):
    g = _impulse(B_TRUE, A_TRUE)
    for theta in (_theta(), _theta(b=B_TRUE * 1.3), _theta(A_TRUE * [1, 1.05, 1.0])):
        rig = make_rig(_check(every=10))
        n = 30
        rig.run(
            n,
            {
                "adapt": np.ones(n),
                "theta": np.tile(theta, (n, 1)),
                "g": np.tile(g, (n, 1)),
                "identify": np.ones(n),
                "noise": np.zeros(n),
            },
        )
        np.testing.assert_allclose(
            rig.state()["error"][0], _reference_error(theta, g), rtol=1e-9, atol=1e-12
        )
        assert rig.state()["checks"][0] == 3
    # an exact model of the plant G describes: only G's truncation (256 taps, poles at 0.8)
    assert _reference_error(_theta(), g) < 1e-6
    # a 30 % gain error is a 30 % model error
    np.testing.assert_allclose(_reference_error(_theta(b=B_TRUE * 1.3), g), 0.3, rtol=1e-6)


def test_excitation_filter_is_part_of_the_model(make_rig):
    """A band-limited excitation: G is R times the excitation's filter h, and so is the model."""
    h = signal.firwin(33, [3_000.0, 10_000.0], fs=FS, pass_zero=False)
    g = np.convolve(_impulse(B_TRUE, A_TRUE), h)[:T]
    n = 10
    ins = {
        "adapt": np.ones(n),
        "theta": np.tile(_theta(), (n, 1)),
        "g": np.tile(g, (n, 1)),
        "identify": np.ones(n),
        "noise": np.zeros(n),
    }
    errors = []
    for x in (h, None):
        rig = make_rig(_check(every=n, excitation_filter=x))
        rig.run(n, ins)
        errors.append(rig.state()["error"][0])
        np.testing.assert_allclose(
            errors[-1], _reference_error(_theta(), g, x=x), rtol=1e-9, atol=1e-12
        )
    assert errors[0] < 1e-3 and errors[1] > 0.5  # without h: the filter's delay, a phase error


def test_a_poor_model_withholds_adaptation_from_the_end_of_identification(run_block):
    """Identification for 100 samples, then the scheduler's adapt on: with a model 30 % off the
    gate passes adapt at threshold 0.5 and blocks it at threshold 0.2; before the first
    evaluation (every 1000 samples: none during identification) it passes."""
    g = _impulse(B_TRUE, A_TRUE)
    n, end = 300, 100
    identify = np.r_[np.ones(end), np.zeros(n - end)]
    adapt = 1.0 - identify
    theta = _theta(b=B_TRUE * 1.3)
    good = _run(run_block, _check(every=1000, threshold=0.5), theta, g, identify, adapt)
    np.testing.assert_array_equal(good, adapt)
    poor = _run(run_block, _check(every=1000, threshold=0.2), theta, g, identify, adapt)
    # judged at the first sample with identify off (end), used from the next
    np.testing.assert_array_equal(poor[: end + 1], adapt[: end + 1])
    assert np.all(poor[end + 1 :] == 0.0)


def test_periodic_evaluation_while_identifying(make_rig):
    """While identify is on the model is judged every `every` samples: a model that becomes
    good clears the flag."""
    g = _impulse(B_TRUE, A_TRUE)
    rig = make_rig(_check(every=50, threshold=0.2))
    bad, good = _theta(b=-B_TRUE), _theta()
    n = 100
    ins = {
        "adapt": np.ones(n),
        "g": np.tile(g, (n, 1)),
        "identify": np.ones(n),
        "noise": np.zeros(n),
    }
    out = rig.run(n, {**ins, "theta": np.tile(bad, (n, 1))})["enable"]
    # judged at the 50th and 100th identifying sample (index 49, 99), used from the next
    assert np.all(out[:50] == 1.0) and np.all(out[50:] == 0.0) and rig.state()["poor"][0] == 1
    np.testing.assert_allclose(rig.state()["error"][0], 2.0, rtol=1e-9)
    out = rig.run(n, {**ins, "theta": np.tile(good, (n, 1))})["enable"]
    assert np.all(out[:50] == 0.0) and np.all(out[50:] == 1.0) and rig.state()["poor"][0] == 0


def _reference_noise_ratio(g, noise, points=64):
    """sqrt(T) noise / median over the band of |G|, in NumPy."""
    f = np.linspace(max(BAND[0], 1.0), min(BAND[1], 0.999 * FS / 2), points)
    _, gm = signal.freqz(g, [1.0], f, fs=FS)
    return float(np.sqrt(g.size) * noise / np.median(np.abs(gm)))


def test_significant_says_whether_g_stands_above_its_own_noise(make_rig):
    """The noise ratio is its definition; ``significant`` is 1 until a judgement finds the
    ratio above ``noise_max``, and it does not depend on whether R_hat agrees (``enable``)."""
    g = _impulse(B_TRUE, A_TRUE)
    n = 100
    per_unit = _reference_noise_ratio(g, 1.0)  # the ratio per unit of noise
    noise = np.r_[np.full(50, 0.5 / per_unit), np.full(50, 2.0 / per_unit)]  # ratios 0.5, then 2
    for theta, agree in ((_theta(), True), (_theta(b=-B_TRUE), False)):
        rig = make_rig(_check(every=25, threshold=0.2, noise_max=1.0))
        ins = {
            "adapt": np.ones(n),
            "theta": np.tile(theta, (n, 1)),
            "g": np.tile(g, (n, 1)),
            "identify": np.ones(n),
            "noise": noise,
        }
        out = rig.run(n, ins)
        np.testing.assert_allclose(
            rig.state()["noise_ratio"][0], _reference_noise_ratio(g, noise[-1]), rtol=1e-9
        )
        assert rig.state()["noise_ratio"][0] == pytest.approx(2.0, rel=1e-9)
        # judged at 24, 49 (ratio 0.5), 74 (ratio 2), 99: used from the next sample
        np.testing.assert_array_equal(out["significant"], np.r_[np.ones(75), np.zeros(25)])
        expected = np.ones(n) if agree else np.r_[np.ones(25), np.zeros(75)]
        np.testing.assert_array_equal(out["enable"], expected)


def test_identification_check_contract(check_contract):
    n = 400
    g = _impulse(B_TRUE, A_TRUE)
    theta = np.tile(_theta(), (n, 1))
    bad_theta = theta.copy()
    bad_theta[200] = _theta(b=-B_TRUE)  # judged at 200 (every sample): the gate shuts at 201
    bad_g = np.tile(g, (n, 1))
    bad_g[200] = -g
    bad_noise = np.full(n, 1e-3)
    bad_noise[200] = 1e3  # G not significant at 200: its gate shuts at 201
    check_contract(
        lambda: _check(every=1, threshold=0.5),
        {
            "adapt": np.random.default_rng(3).uniform(0.0, 1.0, n),
            "theta": theta,
            "g": np.tile(g, (n, 1)),
            "identify": np.ones(n),
            "noise": np.full(n, 1e-3),
        },
        perturb={"theta": bad_theta, "g": bad_g, "noise": bad_noise},
        # identify only times the evaluations (the model is the same either way)
        later_effect={"adapt": None, "theta": 1, "g": 1, "identify": None, "noise": 1},
    )
