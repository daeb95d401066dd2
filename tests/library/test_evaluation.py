"""Tests of freqsep.library.evaluation against closed forms and direct Wiener solutions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep.library import evaluation as ev

FS = 41760.0


def test_power_reduction_closed_form() -> None:
    x = np.random.default_rng(0).standard_normal(1000)
    assert ev.power_reduction_db(x, 0.1 * x) == pytest.approx(20.0, abs=1e-12)


def test_band_powers_sum_to_total_and_locate_a_tone() -> None:
    n = 2**16
    k = np.arange(n)
    x = np.sin(2 * np.pi * 7000.0 * k / FS)  # band 1 of 4 (5220-10440 Hz)
    pb = ev.band_powers(x, FS, 4)
    assert pb.sum() == pytest.approx(0.5, rel=1e-2)
    assert pb[1] / pb.sum() > 0.999


def test_fullband_optimum_equals_direct_wiener_solution() -> None:
    rng = np.random.default_rng(1)
    n = 20000
    a = signal.lfilter([1.0], [1.0, -0.6], rng.standard_normal(n))
    r1 = ([0.0, 0.5, 0.2], [1.0, -0.3, 0.1])
    r2 = ([0.0, 0.0, 0.3], [1.0, 0.4])
    d = signal.lfilter([0.3, -0.2, 0.1, 0.05], [1.0], a) + 0.01 * rng.standard_normal(n)
    res = ev.fullband_fir_optimum(a, d, [r1, r2], 3)
    # Wiener: normal equations R w = -p from sample correlations, built independently
    z1 = signal.lfilter(*r1, a)
    z2 = signal.lfilter(*r2, a)
    cols = [np.concatenate([np.zeros(j), z[: n - j]]) for z in (z1, z2) for j in range(3)]
    x = np.stack(cols, axis=1)
    w = np.linalg.solve(x.T @ x, -x.T @ d)
    np.testing.assert_allclose(np.concatenate(res.weights), w, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(res.residual, d + x @ w, atol=1e-10)


def test_structure_optimum_exact_cancellation() -> None:
    """d generated exactly by the structure -> LS recovers the taps, reduction is huge."""
    rng = np.random.default_rng(2)
    n = 20000
    a = rng.standard_normal(n)
    bank = np.array([signal.firwin(33, 0.5), signal.firwin(33, 0.5, pass_zero=False)])
    r = ([0.0, 1.0, 0.5], [1.0, -0.2])
    w_true = [np.array([0.7, -0.2, 0.1]), np.array([-0.4, 0.3, 0.05])]
    d = np.zeros(n)
    for i in range(2):
        ai = signal.lfilter(bank[i], [1.0], a)
        d -= signal.lfilter(*r, signal.lfilter(w_true[i], [1.0], ai))
    res = ev.structure_optimum(a, d, bank, [0, 0], [r], 3)
    for i in range(2):
        np.testing.assert_allclose(res.weights[i], w_true[i], atol=1e-8)
    assert res.reduction_db > 150.0


def test_controller_error_and_model_error_closed_form() -> None:
    taps = np.array([1.0, 0.5])
    band1 = (FS / 8, FS / 4)
    ce = ev.controller_error(2.0 * taps, taps, band1, FS)
    assert ce.max_abs_gain_db == pytest.approx(20 * np.log10(2.0), abs=1e-9)
    assert ce.max_abs_phase_deg == pytest.approx(0.0, abs=1e-9)
    assert ce.median_relative == pytest.approx(1.0, abs=1e-12)
    # a pure one-sample delay: phase difference = -omega, max over the inner half of band 0
    ce = ev.controller_error([0.0, 1.0], [1.0], (0.0, FS / 8), FS)
    assert ce.max_abs_phase_deg == pytest.approx(360.0 * 3.0 / 32.0, rel=1e-9)
    assert np.all((ce.freqs >= FS / 32) & (ce.freqs <= 3 * FS / 32))
    band2 = (FS / 4, 3 * FS / 8)
    med, f, curve = ev.model_error(([0.0, 1.1], [1.0, -0.5]), ([0.0, 1.0], [1.0, -0.5]), band2, FS)
    assert med == pytest.approx(0.1, abs=1e-12)
    assert np.all((f >= FS / 4) & (f <= 3 * FS / 8))


def test_responses_equal_scipy_freqz() -> None:
    f = np.linspace(10.0, 20000.0, 50)
    b, a = [0.0, 0.5, 0.2], [1.0, -1.2, 0.5]
    _, h = signal.freqz(b, a, worN=f, fs=FS)
    np.testing.assert_allclose(ev.ba_response(b, a, f, FS), h, rtol=1e-12)
    _, h = signal.freqz([0.3, -0.1, 0.05], [1.0], worN=f, fs=FS)
    np.testing.assert_allclose(ev.fir_response([0.3, -0.1, 0.05], f, FS), h, rtol=1e-12)


def test_band_powers_with_explicit_edges_split_the_total() -> None:
    x = np.random.default_rng(3).standard_normal(2**15)
    uniform = ev.band_powers(x, FS, 4)
    explicit = ev.band_powers(x, FS, [(0.0, FS / 8), (FS / 8, FS / 2)])
    assert explicit[0] == pytest.approx(uniform[0], rel=1e-12)
    assert explicit[1] == pytest.approx(uniform[1:].sum(), rel=1e-12)


def test_ideal_controller_cancels() -> None:
    p = ([0.0, 0.0, 1.0], [1.0, -0.5])
    s = ([1.0], [1.0])
    r = ([0.0, 0.5], [1.0])
    f = np.linspace(100.0, 20000.0, 5)
    w = ev.ideal_controller_response(p, s, r, f, FS)
    pr = ev.ba_response(*p, f, FS) + ev.ba_response(*r, f, FS) * w
    np.testing.assert_allclose(np.abs(pr), 0.0, atol=1e-12)


def test_evaluation_window_follows_the_schedule() -> None:
    st = ev.EvaluationSettings()
    assert ev.evaluation_window(10_000, 4_000, st) == slice(4_000, 10_000)
    assert ev.evaluation_window(10_000, 9_500, st) == slice(7_500, 10_000)  # too late
    assert ev.evaluation_window(10_000, -1, st) == slice(7_500, 10_000)  # never finished


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="region_actuator"):
        ev.structure_optimum(np.ones(10), np.ones(10), np.ones((2, 3)), [0], [([1.0], [1.0])], 2)
    with pytest.raises(ValueError, match="same length"):
        ev.fullband_fir_optimum(np.ones(10), np.ones(9), [([1.0], [1.0])], 2)
    with pytest.raises(TypeError, match="num, den"):
        ev.fullband_fir_optimum(np.ones(10), np.ones(10), [1.0], 2)


def test_fullband_bounds_reproduce_notes() -> None:
    """NOTES: full-band FIR on a, both actuators, 4 / 16 taps -> 5.3 / 8.5 dB (within 0.5 dB).

    Signals from freqsep.library.scenario (peaks on one shared white source, noise std 1 % of
    the PES); tests/library/test_scenario.py checks the rest of the NOTES table.
    """
    import json
    from pathlib import Path

    from freqsep.library.scenario import VibrationScenario, make_signals

    path = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "aafc"
    path = path / "models_extracted.json"
    if not path.is_file():
        raise FileNotFoundError(f"authors' models missing at {path} (needed by this test)")
    m = {
        k: (np.array(v["num"]), np.array(v["den"])) for k, v in json.loads(path.read_text()).items()
    }
    s = make_signals(VibrationScenario(), m["TF_vib2pes"], m["TF_vib2acc"], 2**17, FS, seed=0)
    for taps, expected in ((4, 5.3), (16, 8.5)):
        red = ev.fullband_fir_optimum(s.a, s.d, [m["VCM"], m["MA"]], taps, skip=5000).reduction_db
        assert abs(red - expected) < 0.5, (taps, red)
