"""Streaming evaluation (freqsep.library.evaluation): WelchAccumulator, LeastSquaresAccumulator,
RunEvaluator, against scipy.signal.welch, numpy.linalg.lstsq and one-chunk / whole-array runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from freqsep.library import evaluation as ev
from freqsep.library.filterbank import cosine_modulated_bank

FS = 41760.0
MODEL_MAT = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "aafc" / "Model.mat"


def _cuts(n: int, rng: np.random.Generator, longest: int) -> list[int]:
    """Random chunk boundaries 0 = c_0 < ... < c_m = n, many chunks of 1..longest samples."""
    cuts = [0]
    while cuts[-1] < n:
        step = int(rng.integers(1, 8)) if rng.random() < 0.2 else int(rng.integers(1, longest))
        cuts.append(min(n, cuts[-1] + step))
    return cuts


def _welch(x: np.ndarray, nperseg: int, cuts: list[int]) -> ev.WelchAccumulator:
    acc = ev.WelchAccumulator(FS, nperseg)
    for c0, c1 in zip(cuts[:-1], cuts[1:], strict=True):
        acc.update(x[c0:c1])
    return acc


@pytest.mark.parametrize(
    ("n", "nperseg"),
    [(50_000, 4096), (20_001, 1001), (1000, 4096), (4096, 4096), (6143, 4096), (6144, 4096)],
)
def test_welch_accumulator_equals_scipy_welch(n: int, nperseg: int) -> None:
    rng = np.random.default_rng(n + nperseg)
    x = signal.lfilter([1.0], [1.0, -0.9], rng.standard_normal(n)) + 3.0  # coloured, offset
    f_ref, p_ref = signal.welch(x, fs=FS, window="hann", nperseg=min(nperseg, n))
    for trial in range(4):
        cuts = [0, n] if trial == 0 else _cuts(n, rng, 3 * nperseg if trial < 3 else nperseg // 3)
        f, pxx = _welch(x, nperseg, cuts).psd()
        np.testing.assert_allclose(f, f_ref, rtol=1e-15, atol=0)
        np.testing.assert_allclose(pxx, p_ref, rtol=1e-12, atol=0)


def test_welch_accumulator_band_powers_integrate_scipy_welch() -> None:
    rng = np.random.default_rng(7)
    x = rng.standard_normal(30_000)
    f, pxx = signal.welch(x, fs=FS, window="hann", nperseg=4096)
    edges = [(0.0, 3000.0), (3000.0, 12000.0), (12000.0, FS / 2)]
    ref = [np.sum(pxx[(f >= lo) & ((f < hi) | (hi >= FS / 2))]) * (f[1] - f[0]) for lo, hi in edges]
    acc = _welch(x, 4096, _cuts(x.size, rng, 9000))
    np.testing.assert_allclose(acc.band_powers(edges), ref, rtol=1e-12)
    np.testing.assert_allclose(ev.band_powers(x, FS, edges), ref, rtol=1e-12)
    np.testing.assert_allclose(acc.band_powers(4).sum(), np.sum(pxx) * (f[1] - f[0]), rtol=1e-12)


def test_welch_accumulator_rejects_bad_input() -> None:
    acc = ev.WelchAccumulator(FS)
    with pytest.raises(ValueError, match="no samples"):
        acc.psd()
    with pytest.raises(ValueError, match="1-D"):
        acc.update(np.ones((3, 2)))
    with pytest.raises(ValueError, match="nperseg"):
        ev.WelchAccumulator(FS, 0)


def _narrowband_problem(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """12 lags of two narrow-band signals (white noise through two Q = 100 peaks at 500 and
    520 Hz): columns with condition number ~1e7 (the normal equations' is ~1e14)."""
    rng = np.random.default_rng(seed)
    cols = []
    for f0 in (500.0, 520.0):
        z = rng.standard_normal(n)
        for _ in range(2):
            z = signal.lfilter(*signal.iirpeak(f0, 100.0, fs=FS), z)
        cols.append(ev.lagged_regressors(z, 12))
    x = np.hstack(cols)
    d = x @ rng.standard_normal(x.shape[1]) + 0.01 * rng.standard_normal(n)
    return x, d


def test_least_squares_accumulator_equals_lstsq_on_ill_conditioned_regressors() -> None:
    x, d = _narrowband_problem(60_000, 1)
    assert np.linalg.cond(x) > 1e6  # lagged narrow-band columns: ill-conditioned
    w_ref = np.linalg.lstsq(x, -d, rcond=None)[0]
    r_ref = d + x @ w_ref
    red_ref = 10 * np.log10(np.sum(d * d) / np.sum(r_ref * r_ref))
    rng = np.random.default_rng(2)
    for trial in range(4):
        cuts = [0, d.size] if trial == 0 else _cuts(d.size, rng, 20_000)
        acc = ev.LeastSquaresAccumulator(x.shape[1])
        for c0, c1 in zip(cuts[:-1], cuts[1:], strict=True):
            acc.update(x[c0:c1], d[c0:c1])
        w, red = acc.solve()
        r = d + x @ w
        assert np.sum(r * r) == pytest.approx(np.sum(r_ref * r_ref), rel=1e-9)
        assert red == pytest.approx(red_ref, abs=1e-9)
        # weights agree to ~1e-8 (the normal equations: 2e-3, they square cond(X))
        np.testing.assert_allclose(w, w_ref, rtol=0, atol=1e-6 * np.max(np.abs(w_ref)))


def test_least_squares_accumulator_merge_and_errors() -> None:
    x, d = _narrowband_problem(5000, 3)
    whole = ev.LeastSquaresAccumulator(x.shape[1])
    whole.update(x, d)
    first, second = ev.LeastSquaresAccumulator(x.shape[1]), ev.LeastSquaresAccumulator(x.shape[1])
    first.update(x[:1234], d[:1234])
    second.update(x[1234:], d[1234:])
    first.merge(second)
    assert first.rows == whole.rows == d.size
    assert first.solve()[1] == pytest.approx(whole.solve()[1], abs=1e-9)
    with pytest.raises(ValueError, match="no rows"):
        ev.LeastSquaresAccumulator(3).solve()
    with pytest.raises(ValueError, match="shape"):
        whole.update(np.ones((4, 3)), np.ones(4))


# ---- RunEvaluator -------------------------------------------------------------------------

R_VCM = ([0.0, 0.5, 0.2], [1.0, -1.6, 0.8])
R_MA = ([0.0, 0.0, 0.3], [1.0, -0.5])


def _synthetic_run(n: int, seed: int) -> dict:
    """A resonant vibration seen by a and d, and a PES e with part of it removed."""
    rng = np.random.default_rng(seed)
    vib = signal.lfilter(*signal.iirpeak(3000.0, 5.0, fs=FS), rng.standard_normal(n))
    vib += 0.3 * rng.standard_normal(n)
    a = signal.lfilter([0.8, 0.1], [1.0, -0.2], vib)
    d = signal.lfilter([0.0, 0.0, 0.4, -0.1], [1.0, -0.7], vib) + 0.01 * rng.standard_normal(n)
    e = d - 0.6 * signal.lfilter([0.0, 1.0], [1.0, -0.7], d)
    return {"a": a, "d": d, "e": e}


def _setup(actuators: list, fs: float = FS) -> dict:
    return {
        "fs": fs,
        "bank": cosine_modulated_bank(4, 65),
        "bands": [(b * fs / 8, (b + 1) * fs / 8) for b in range(4)],
        "region_actuator": [0, 0, 1, 1],
        "actuators": actuators,
        "n_taps": 4,
    }


def _finals(actuators: list, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    models = [(np.asarray(m[0]) * 1.05, m[1]) for m in (actuators[0],) * 2 + (actuators[1],) * 2]
    return {"region_models": models, "controller_taps": [rng.standard_normal(4) for _ in range(4)]}


def _feed(
    evaluator: ev.RunEvaluator, sig: dict, cuts: list[int], done_at: int, late: bool = False
) -> None:
    """Feed chunks; done_at is passed from the chunk it lies in (``late``: from the next one)."""
    for c0, c1 in zip(cuts[:-1], cuts[1:], strict=True):
        known = 0 <= done_at < (c0 if late else c1)
        passed = done_at if known else -1
        evaluator.update(sig["a"][c0:c1], sig["d"][c0:c1], sig["e"][c0:c1], passed)


def _figures(r: ev.RunEvaluation) -> np.ndarray:
    """Every dB figure (and controller figure) of an evaluation, flat."""
    out = [r.total_db, *r.per_band_db, r.structure.reduction_db, r.fullband.reduction_db]
    for reg in r.regions:
        c = reg.controller
        out += [reg.attenuation_db, c.max_abs_gain_db, c.max_abs_phase_deg, c.median_relative]
    return np.array(out)


def _assert_same(r1: ev.RunEvaluation, r2: ev.RunEvaluation, atol_db: float) -> None:
    assert r1.window == r2.window
    np.testing.assert_allclose(_figures(r1), _figures(r2), rtol=0, atol=atol_db)
    for w1, w2 in zip(
        r1.structure.weights + r1.fullband.weights,
        r2.structure.weights + r2.fullband.weights,
        strict=True,
    ):
        np.testing.assert_allclose(w1, w2, rtol=1e-9, atol=1e-12 * np.max(np.abs(w2)))


SHORT = ev.EvaluationSettings(bound_min_samples=100_000, welch_nperseg=2048)


@pytest.mark.parametrize("done_at", [-1, 40_000, 210_000, 299_500])
def test_run_evaluator_chunkings_agree(done_at: int) -> None:
    """n = 300k, fallback 225k, bounds tail 200k: valid early / between tail and fallback /
    too late / never; passed with its chunk or one chunk late."""
    n = 300_000
    sig = _synthetic_run(n, 4)
    acts = [R_VCM, R_MA]

    def run(cuts: list[int], late: bool = False) -> ev.RunEvaluation:
        evaluator = ev.RunEvaluator(**_setup(acts), n=n, settings=SHORT)
        _feed(evaluator, sig, cuts, done_at, late)
        return evaluator.result(done_at, **_finals(acts))

    one = run([0, n])
    expected_start = ev.evaluation_window(n, done_at, SHORT).start
    assert one.window == slice(expected_start, n)
    assert one.structure.residual is None and one.fullband.residual is None
    rng = np.random.default_rng(done_at + 10)
    for trial in range(3):
        _assert_same(run(_cuts(n, rng, 60_000), late=trial == 2), one, 1e-9)


def test_run_evaluator_bounds_equal_whole_run_lstsq() -> None:
    """The bounds' regressors run from sample 0: equal to the whole-array optimum (numpy lstsq)
    over the whole run with skip = first bound row."""
    n = 300_000
    sig = _synthetic_run(n, 5)
    acts = [R_VCM, R_MA]
    setup = _setup(acts)
    for done_at in (40_000, -1):
        r = ev.evaluate_run(**sig, **setup, done_at=done_at, settings=SHORT, **_finals(acts))
        first = min(r.window.start, n - SHORT.bound_min_samples) + 2 * 65
        s = ev.structure_optimum(
            sig["a"], sig["d"], setup["bank"], [0, 0, 1, 1], acts, 4, skip=first
        )
        f = ev.fullband_fir_optimum(sig["a"], sig["d"], acts, SHORT.fullband_taps, skip=first)
        assert r.structure.reduction_db == pytest.approx(s.reduction_db, abs=1e-9)
        assert r.fullband.reduction_db == pytest.approx(f.reduction_db, abs=1e-9)
        np.testing.assert_allclose(np.concatenate(r.structure.weights), np.concatenate(s.weights))
        win = r.window
        assert r.total_db == pytest.approx(ev.power_reduction_db(sig["d"][win], sig["e"][win]))
        f, s_ee = signal.welch(sig["e"][win], fs=FS, window="hann", nperseg=2048)
        np.testing.assert_allclose(r.spectra[0], f)
        np.testing.assert_allclose(r.spectra[2], s_ee, rtol=1e-12)
        np.testing.assert_allclose(
            r.per_band_db,
            ev.band_reduction_db(sig["d"][win], sig["e"][win], FS, setup["bands"], 2048),
            rtol=0,
            atol=1e-9,
        )


def test_evaluate_run_does_not_depend_on_its_chunk() -> None:
    n = 120_000
    sig = _synthetic_run(n, 6)
    acts = [R_VCM, R_MA]
    kw = {**sig, **_setup(acts), "done_at": 30_000, **_finals(acts)}
    _assert_same(ev.evaluate_run(**kw, chunk=7_777), ev.evaluate_run(**kw), 1e-9)


def test_run_evaluator_on_the_paper_models() -> None:
    """Model.mat, the NOTES scenario, 600k samples, e = d / 2: random chunkings agree."""
    if not MODEL_MAT.is_file():
        raise FileNotFoundError(f"authors' models missing at {MODEL_MAT} (needed by this test)")
    from freqsep.library import drives
    from freqsep.library.scenario import VibrationScenario, make_signals

    dr = drives.from_mat(MODEL_MAT)
    n = 600_000
    s = make_signals(VibrationScenario(), dr.P, dr.S_D, n, dr.fs, seed=0)
    sig = {"a": s.a, "d": s.d, "e": 0.5 * s.d}
    acts = [dr.R("vcm"), dr.R("ma")]
    finals = {
        "region_models": [(dr.R(x).num, dr.R(x).den) for x in ("vcm", "vcm", "ma", "ma")],
        "controller_taps": [np.array([0.1, 0.0, 0.0, 0.0])] * 4,
    }
    setup = _setup(acts, dr.fs)
    one = ev.evaluate_run(**sig, **setup, done_at=100_000, chunk=n, **finals)
    assert one.window == slice(100_000, n)
    assert one.total_db == pytest.approx(20 * np.log10(2.0), abs=1e-9)
    np.testing.assert_allclose(one.per_band_db, 20 * np.log10(2.0), atol=1e-9)
    assert abs(one.structure.reduction_db - 5.35) < 0.2  # the NOTES' 4-tap structure bound
    rng = np.random.default_rng(11)
    for late in (False, True):
        evaluator = ev.RunEvaluator(**setup, n=n)
        _feed(evaluator, sig, _cuts(n, rng, 200_000), 100_000, late)
        _assert_same(evaluator.result(100_000, **finals), one, 1e-9)


def _array_bytes(obj: object, seen: set[int] | None = None) -> int:
    """Bytes of every numpy array reachable from ``obj`` (attributes, containers)."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return obj.nbytes
    if isinstance(obj, dict):
        return sum(_array_bytes(k, seen) + _array_bytes(v, seen) for k, v in obj.items())
    if isinstance(obj, (list, tuple, set)):
        return sum(_array_bytes(v, seen) for v in obj)
    if hasattr(obj, "__dict__"):
        return _array_bytes(vars(obj), seen)
    return 0


def test_run_evaluator_memory_does_not_grow_with_n() -> None:
    acts = [R_VCM, R_MA]
    chunk = 20_000
    rng = np.random.default_rng(8)
    sizes = {}
    for n in (100_000, 1_000_000):
        evaluator = ev.RunEvaluator(**_setup(acts), n=n)
        for _ in range(n // chunk):
            a, d = rng.standard_normal(chunk), rng.standard_normal(chunk)
            evaluator.update(a, d, 0.5 * d)
        sizes[n] = _array_bytes(evaluator)
        assert evaluator.result(-1, **_finals(acts)).total_db == pytest.approx(6.02, abs=0.01)
    # the same bytes up to the Welch accumulators' open segments (< nperseg samples each)
    assert abs(sizes[1_000_000] - sizes[100_000]) <= 4 * 4096 * 8
    assert sizes[1_000_000] < 3 * chunk * 8 + 1_000_000  # one pending chunk + accumulators


def test_run_evaluator_misuse_raises() -> None:
    acts = [R_VCM, R_MA]
    n = 50_000
    sig = _synthetic_run(n, 9)
    evaluator = ev.RunEvaluator(**_setup(acts), n=n)
    evaluator.update(sig["a"][:10_000], sig["d"][:10_000], sig["e"][:10_000])
    evaluator.update(sig["a"][10_000:20_000], sig["d"][10_000:20_000], sig["e"][10_000:20_000])
    with pytest.raises(ValueError, match="already"):  # two chunks late
        evaluator.update(sig["a"][20_000:21_000], sig["d"][20_000:21_000], sig["e"][:1000], 5_000)
    evaluator.update(sig["a"][20_000:30_000], sig["d"][20_000:30_000], sig["e"][20_000:30_000])
    with pytest.raises(ValueError, match="samples fed"):
        evaluator.result(-1, **_finals(acts))
    with pytest.raises(ValueError, match="more than n"):
        evaluator.update(np.ones(n), np.ones(n), np.ones(n))
    with pytest.raises(ValueError, match="one length"):
        evaluator.update(np.ones(3), np.ones(3), np.ones(2))
    evaluator.update(
        sig["a"][30_000:40_000], sig["d"][30_000:40_000], sig["e"][30_000:40_000], 35_000
    )
    with pytest.raises(ValueError, match="changed"):
        evaluator.update(sig["a"][40_000:], sig["d"][40_000:], sig["e"][40_000:], 36_000)
    with pytest.raises(ValueError, match="region_actuator"):
        ev.RunEvaluator(**{**_setup(acts), "region_actuator": [0, 0, 1, 2]}, n=n)
