"""Tests of the chunked scenario signals: freqsep.library.scenario.signal_stream.

The reference is a frozen copy of the whole-array code that ``make_signals`` and
``default_vibration`` had before streaming (``_reference_*`` below): every streamed chunking must
give its arrays bit for bit with ``method="dense"``, and within 1e-8 relative (RMS) with
``method="auto"``.
"""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as sg

from freqsep.library import drives, lti
from freqsep.library import scenario as scn
from freqsep.library.drives import vibration
from freqsep.library.drives.vibration import (
    PairwiseSum,
    VibrationStream,
    default_vibration,
    streaming_std,
)
from freqsep.library.scenario import (
    BenchmarkScenario,
    ScenarioError,
    ScenarioSignals,
    SignalStream,
    VibrationScenario,
    make_signals,
    signal_stream,
)

FS = 41760.0
MODEL_MAT = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "aafc" / "Model.mat"
FIELDS = ("vib", "a", "v_b", "n", "d")
P_TOY = ([0.0, 0.0, 0.4, 0.1], [2.0, -1.0, 0.4])  # a[0] != 1: lfilter normalises
S_TOY = ([0.3, 0.2], [1.0, 0.3])


# ------------------------------------------------------------------ frozen whole-array reference


def _reference_filter(model):
    if hasattr(model, "simulate"):
        return lambda u: np.asarray(model.simulate(u), dtype=np.float64).reshape(-1)
    b, a = model
    return lambda u: sg.lfilter(np.asarray(b, float), np.asarray(a, float), u)


def _reference_default_vibration(n, fs, seed=0, rms=30.0, band_hz=(300.0, 12_000.0)):
    rng = np.random.default_rng(seed)
    sos = sg.butter(2, list(band_hz), btype="bandpass", fs=fs, output="sos")
    x = sg.sosfilt(sos, rng.standard_normal(n + 2000))[2000:]
    return rms * x / np.std(x)


def _reference_make_signals(sc, P, S_D, n, fs, seed) -> dict[str, np.ndarray]:
    if isinstance(sc, BenchmarkScenario):
        vib = _reference_default_vibration(n, fs, seed, sc.vib_rms, tuple(sc.band_hz))
        acc = _reference_filter(S_D)(vib)
        v_b = _reference_filter(P)(vib)
        base = drives.benchmark_pes_noise(sc.case)[-int(round(fs)) :] * sc.pes_scale
        noise = np.resize(base, n) if sc.benchmark_noise else np.zeros(n)
        return dict(vib=vib, a=acc, v_b=v_b, n=noise, d=v_b + noise)
    rng = np.random.default_rng(seed)
    vib = np.zeros(n)
    source = rng.standard_normal(n) if sc.shared_source else None
    for f0 in sc.peaks_hz:
        b, a = sg.iirpeak(f0, sc.q, fs=fs)
        x = source if source is not None else rng.standard_normal(n)
        c = sg.lfilter(b, a, x)
        vib += c / np.std(c)
    acc = _reference_filter(S_D)(vib)
    v_b = _reference_filter(P)(vib)
    noise = sc.noise_fraction * np.std(v_b) * rng.standard_normal(n)
    return dict(vib=vib, a=acc, v_b=v_b, n=noise, d=v_b + noise)


# ------------------------------------------------------------------ helpers


def _cuts(n: int, seed: int, k: int = 6) -> list[int]:
    """A random chunking of n samples: k cuts, chunks of 1 sample and of 0 included."""
    rng = np.random.default_rng(seed)
    cuts = np.sort(np.r_[rng.integers(0, n, k), 1, 1, n - 1])
    return [int(m) for m in np.diff(np.r_[0, cuts, n])]


def _drain(stream: SignalStream, sizes: list[int]) -> dict[str, np.ndarray]:
    parts = [stream.next(m) for m in sizes]
    assert stream.remaining == 0 and stream.position == stream.n
    return {f: np.concatenate([getattr(p, f) for p in parts]) for f in FIELDS}


def _assert_same(got: dict | ScenarioSignals, ref: dict) -> None:
    for f in FIELDS:
        g = getattr(got, f) if isinstance(got, ScenarioSignals) else got[f]
        assert g.dtype == np.float64 and g.shape == ref[f].shape, f
        np.testing.assert_array_equal(g, ref[f], err_msg=f)


def _rel_rms(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((x - ref) ** 2) / np.mean(ref**2)))


# ------------------------------------------------------------------ exact streaming std


def test_pairwise_sum_equals_numpy_sum_bit_for_bit_for_any_chunking() -> None:
    rng = np.random.default_rng(0)
    lengths = list(range(0, 300)) + [int(k) for k in rng.integers(300, 2_000_000, 25)]
    for n in lengths:
        x = rng.standard_normal(n) * 10.0 ** rng.uniform(-4, 4, n)
        acc = PairwiseSum(n)
        i = 0
        while i < n:
            k = int(rng.integers(0, 200 if rng.random() < 0.5 else 300_000))
            acc.add(x[i : i + k])
            i += k
        assert acc.value() == np.sum(x), n
    with pytest.raises(ValueError, match="fed"):
        PairwiseSum(3).value()
    with pytest.raises(ValueError, match="fed"):
        PairwiseSum(3).add(np.ones(4))


def test_streaming_std_is_np_std_exactly_or_to_1e_15_in_one_pass() -> None:
    rng = np.random.default_rng(1)
    x = 3.0 + rng.standard_normal(1_234_567) * np.linspace(0.1, 5.0, 1_234_567)
    y = sg.lfilter(*sg.iirpeak(2000.0, 20.0, fs=FS), x)

    def chunks():
        for i in range(0, x.size, 100_000):
            yield x[i : i + 100_000], y[i : i + 100_000]

    sx, sy = streaming_std(chunks, x.size)
    assert sx == np.std(x) and sy == np.std(y)
    fx, fy = streaming_std(chunks, x.size, exact=False)
    assert abs(fx / np.std(x) - 1) < 1e-15 and abs(fy / np.std(y) - 1) < 1e-15


# ------------------------------------------------------------------ default vibration


def test_default_vibration_is_unchanged_and_streams_bit_for_bit() -> None:
    fs = drives.FS
    for n, seed in ((5, 0), (2001, 3), (70_000, 7)):
        np.testing.assert_array_equal(
            default_vibration(n, fs, seed=seed), _reference_default_vibration(n, fs, seed)
        )
    ref = _reference_default_vibration(70_000, fs, 7, rms=12.0, band_hz=(500.0, 9000.0))
    for seed in range(3):
        st = VibrationStream(70_000, fs, 7, rms=12.0, band_hz=(500.0, 9000.0), pass_chunk=4096)
        parts = [st.next(m) for m in _cuts(70_000, seed)]
        assert st.std == np.std(
            sg.sosfilt(st.sos, np.random.default_rng(7).standard_normal(72_000))[2000:]
        )
        np.testing.assert_array_equal(np.concatenate(parts), ref)
    with pytest.raises(ValueError, match="band_hz"):
        VibrationStream(100, fs, band_hz=(300.0, 30_000.0))


# ------------------------------------------------------------------ peaked scenario, bit for bit


@pytest.mark.parametrize(
    "sc",
    [
        VibrationScenario(),
        VibrationScenario(peaks_hz=(3000.0, 9000.0, 15000.0), shared_source=False, q=8.0),
        VibrationScenario(noise_fraction=0.0),
        VibrationScenario(peaks_hz=(5000.0,), noise_fraction=0.3, shared_source=False),
    ],
    ids=["shared", "independent", "no-noise", "one-peak"],
)
def test_chunked_stream_equals_make_signals_bit_for_bit(sc: VibrationScenario) -> None:
    n = 30_000
    ref = _reference_make_signals(sc, P_TOY, S_TOY, n, FS, 11)
    _assert_same(make_signals(sc, P_TOY, S_TOY, n, FS, 11), ref)
    for seed in range(3):
        stream = signal_stream(sc, P_TOY, S_TOY, n, FS, 11, pass_chunk=1000 + 997 * seed)
        _assert_same(_drain(stream, _cuts(n, seed)), ref)
    # the whole run in one chunk after the passes (normalisations from the passes)
    stream = signal_stream(sc, P_TOY, S_TOY, n, FS, 11).prepare()
    _assert_same(stream.next(n), ref)


@pytest.mark.parametrize("shared", [True, False])
def test_lti_models_stream_bit_for_bit(shared: bool) -> None:
    sc = VibrationScenario(peaks_hz=(2500.0, 11000.0), shared_source=shared)
    b, a = sg.butter(4, 6000.0, fs=FS)
    P = lti.DiscreteTF(*P_TOY, FS).to_ss()  # dense state space
    S = lti.DiscreteSOS(sg.tf2sos(b, a), FS)
    n = 25_000
    ref = _reference_make_signals(sc, P, S, n, FS, 2)
    for method in ("dense", "auto"):  # small models: auto runs them as realised too
        _assert_same(make_signals(sc, P, S, n, FS, 2, method=method), ref)
        stream = signal_stream(sc, P, S, n, FS, 2, method, pass_chunk=3000)
        _assert_same(_drain(stream, _cuts(n, 5)), ref)


def test_normalisation_is_the_whole_run_std() -> None:
    sc = VibrationScenario(shared_source=False)
    n = 20_000
    rng = np.random.default_rng(4)
    stds = [
        np.std(sg.lfilter(*sg.iirpeak(f, 20.0, fs=FS), rng.standard_normal(n))) for f in sc.peaks_hz
    ]
    ref = _reference_make_signals(sc, P_TOY, S_TOY, n, FS, 4)
    got = signal_stream(sc, P_TOY, S_TOY, n, FS, 4, pass_chunk=999).normalisation()
    assert got["std_peaks"] == tuple(stds)
    assert got["std_v_b"] == np.std(ref["v_b"])
    assert got["noise_scale"] == 0.01 * np.std(ref["v_b"])
    whole = signal_stream(sc, P_TOY, S_TOY, n, FS, 4)
    whole.next(n)
    assert whole.normalisation() == got


def test_one_pass_std_stays_within_1e_12() -> None:
    sc = VibrationScenario()
    n = 40_000
    ref = _reference_make_signals(sc, P_TOY, S_TOY, n, FS, 9)
    st = signal_stream(sc, P_TOY, S_TOY, n, FS, 9, exact_std=False, pass_chunk=4096)
    got = _drain(st, _cuts(n, 1))
    for f in FIELDS:
        assert _rel_rms(got[f], ref[f]) < 1e-12, f


def test_whole_run_in_one_chunk_runs_no_pass(monkeypatch) -> None:
    def refuse(*args, **kwargs):
        raise AssertionError("a normalisation pass ran")

    monkeypatch.setattr(scn, "streaming_std", refuse)
    monkeypatch.setattr(vibration, "streaming_std", refuse)
    make_signals(VibrationScenario(), P_TOY, S_TOY, 5000, FS, 0)
    default_vibration(5000, drives.FS)
    with pytest.raises(AssertionError, match="pass"):
        signal_stream(VibrationScenario(), P_TOY, S_TOY, 5000, FS, 0).next(10)


# ------------------------------------------------------------------ the benchmark drive


@pytest.fixture(scope="module")
def bench_drive() -> drives.Drive:
    return drives.benchmark(2)


def test_benchmark_scenario_streams_bit_for_bit_and_auto_within_1e_8(bench_drive) -> None:
    P, S = bench_drive.path("P"), bench_drive.path("S_D")
    fs = bench_drive.fs
    n = 60_000  # beyond the 50,400-sample period of the benchmark noise: the repeat is crossed
    sc = BenchmarkScenario()
    ref = _reference_make_signals(sc, P, S, n, fs, 1)
    dense = signal_stream(sc, P, S, n, fs, 1, "dense", pass_chunk=8192)
    _assert_same(_drain(dense, [1, 50_399, 3, 9597]), ref)
    auto = _drain(signal_stream(sc, P, S, n, fs, 1, pass_chunk=8192), _cuts(n, 2))
    for f in ("vib", "a", "n"):
        np.testing.assert_array_equal(auto[f], ref[f])
    assert _rel_rms(auto["v_b"], ref["v_b"]) < 1e-8
    assert np.sqrt(np.mean((auto["d"] - ref["d"]) ** 2)) < 1e-8 * np.sqrt(np.mean(ref["v_b"] ** 2))
    off = BenchmarkScenario(benchmark_noise=False, vib_rms=5.0, band_hz=(100.0, 5000.0))
    ref = _reference_make_signals(off, P_TOY, S_TOY, n, fs, 3)
    _assert_same(_drain(signal_stream(off, P_TOY, S_TOY, n, fs, 3), _cuts(n, 3)), ref)


def test_peaked_scenario_on_the_benchmark_drive_auto_within_1e_8(bench_drive) -> None:
    # the 1e9 (nm) scale of the application's runs, kept as a factor so that "auto" can run
    # P factor by factor (P.scaled(1e9) has no factors: auto would run it dense)
    P = lti.series(bench_drive.path("P"), lti.DiscreteTF([1e9], [1.0], bench_drive.fs))
    S = bench_drive.path("S_D")
    sc = VibrationScenario(peaks_hz=(800.0, 2500.0, 5000.0, 9000.0))
    n = 40_000
    stream = signal_stream(sc, P, S, n, bench_drive.fs, 0, "dense", pass_chunk=9000)
    dense = _drain(stream, _cuts(n, 4))
    _assert_same(dense, _reference_make_signals(sc, P, S, n, bench_drive.fs, 0))
    auto = _drain(signal_stream(sc, P, S, n, bench_drive.fs, 0, pass_chunk=9000), _cuts(n, 5))
    assert "modal" in P.simulator("auto").describe()
    for f in FIELDS:
        assert _rel_rms(auto[f], dense[f]) < 1e-8, f


def test_authors_models_auto_equals_dense() -> None:
    if not MODEL_MAT.is_file():
        pytest.fail(f"the authors' models are missing at {MODEL_MAT}", pytrace=False)
    drv = drives.from_mat(MODEL_MAT)
    P, S = drv.path("P"), drv.path("S_D")
    sc = VibrationScenario()
    n = 50_000
    dense = make_signals(sc, P, S, n, drv.fs, 0)
    _assert_same(dense, _reference_make_signals(sc, P, S, n, drv.fs, 0))
    auto = _drain(signal_stream(sc, P, S, n, drv.fs, 0), _cuts(n, 6))
    for f in FIELDS:
        assert _rel_rms(auto[f], getattr(dense, f)) < 1e-8, f


# ------------------------------------------------------------------ memory, API and errors


def _peak_bytes(n: int, chunk: int) -> int:
    stream = signal_stream(VibrationScenario(), P_TOY, S_TOY, n, FS, 0, pass_chunk=chunk)
    tracemalloc.start()
    tracemalloc.reset_peak()
    for _ in stream.chunks(chunk):
        pass
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def test_memory_does_not_grow_with_n() -> None:
    chunk = 2**14
    _peak_bytes(50_000, chunk)  # first use: compiled kernels and caches load
    small, large = _peak_bytes(200_000, chunk), _peak_bytes(2_000_000, chunk)
    assert large < 1.05 * small + 65_536, (small, large)
    assert large < 20 * chunk * 8  # about ten chunk-sized arrays, not the 16 MB of one signal


def test_next_chunks_and_bad_arguments() -> None:
    st = signal_stream(VibrationScenario(), P_TOY, S_TOY, 1000, FS, 0)
    assert isinstance(st, SignalStream) and (st.n, st.remaining) == (1000, 1000)
    empty = st.next(0)
    assert all(getattr(empty, f).shape == (0,) for f in FIELDS) and st.remaining == 1000
    sizes = [c.d.size for c in st.chunks(300)]
    assert sizes == [300, 300, 300, 100] and st.remaining == 0
    with pytest.raises(ScenarioError, match="remaining"):
        st.next(1)
    with pytest.raises(ScenarioError, match="method"):
        signal_stream(VibrationScenario(), P_TOY, S_TOY, 1000, FS, 0, method="fast")
    with pytest.raises(ScenarioError, match="pass_chunk"):
        signal_stream(VibrationScenario(), P_TOY, S_TOY, 1000, FS, 0, pass_chunk=0)
    with pytest.raises(ScenarioError, match="P: .*fs"):
        signal_stream(VibrationScenario(), lti.DiscreteTF(*P_TOY, 2 * FS), S_TOY, 1000, FS, 0)
    with pytest.raises(TypeError, match="S_D"):
        signal_stream(VibrationScenario(), P_TOY, "model", 1000, FS, 0)
    # other inputs of lti.as_model: an SOS array, a scipy dlti
    sos = sg.butter(6, 5000.0, fs=FS, output="sos")
    b, a = sg.sos2tf(sos)
    via_sos = make_signals(VibrationScenario(), P_TOY, sos, 3000, FS, 0)
    via_dlti = make_signals(VibrationScenario(), P_TOY, sg.dlti(b, a, dt=1 / FS), 3000, FS, 0)
    np.testing.assert_allclose(via_sos.a, via_dlti.a, rtol=1e-9, atol=1e-12)


class _SimulateOnly:
    """An object with ``.simulate(u)`` only (not an lti model)."""

    def simulate(self, u):
        return sg.lfilter(*S_TOY, u)


def test_simulate_only_objects_run_whole_but_not_in_chunks() -> None:
    sc = VibrationScenario()
    ref = _reference_make_signals(sc, P_TOY, _SimulateOnly(), 4000, FS, 0)
    _assert_same(make_signals(sc, P_TOY, _SimulateOnly(), 4000, FS, 0), ref)
    st = signal_stream(sc, P_TOY, _SimulateOnly(), 4000, FS, 0)
    with pytest.raises(ScenarioError, match="S_D .*chunk"):
        st.next(100)
