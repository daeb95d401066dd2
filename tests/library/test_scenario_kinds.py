"""The scenario kinds beyond the peaked one: spectrum components (peak, band, drift), records
(files, arrays) and runout; each streamed chunk by chunk."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as sg

from freqsep.library import scenario as scn
from freqsep.library.scenario import (
    ArrayScenario,
    BandComponent,
    DriftComponent,
    FileScenario,
    PeakComponent,
    ScenarioError,
    SpectrumScenario,
    VibrationScenario,
    make_signals,
    signal_stream,
)

FS = 41_760.0
P_TOY = ([0.0, 0.0, 0.4, 0.1], [2.0, -1.0, 0.4])
S_TOY = ([0.3, 0.2], [1.0, 0.3])
FIELDS = ("vib", "a", "v_b", "n", "d")


def _chunked(sc, n, sizes, seed=3, **kw):
    st = signal_stream(sc, P_TOY, S_TOY, n, FS, seed, "dense", **kw)
    parts = [st.next(m) for m in sizes]
    assert st.remaining == 0
    return {f: np.concatenate([getattr(p, f) for p in parts]) for f in FIELDS}, st


def _mixed(shared=True, **kw):
    return SpectrumScenario(
        (
            PeakComponent(2000.0, 20.0, 0.0),
            BandComponent(500.0, 9000.0, 4, -10.0),
            DriftComponent(6000.0, 6600.0, 30.0, -6.0, "log"),
        ),
        shared_source=shared,
        **kw,
    )


@pytest.mark.parametrize("shared", [True, False])
def test_spectrum_streams_bit_for_bit_for_any_chunking(shared):
    n = 200_000
    whole = make_signals(_mixed(shared), P_TOY, S_TOY, n, FS, 3)
    got, _ = _chunked(_mixed(shared), n, [1, 4095, 60_000, n - 64_096], pass_chunk=30_000)
    for f in FIELDS:
        assert np.array_equal(got[f], getattr(whole, f)), f


def test_each_component_has_its_level_at_the_vibration():
    n = 100_000
    for c in (
        PeakComponent(7000.0, 20.0, -12.0),
        PeakComponent(7000.0, 20.0, 3.0, bandwidth_db=5.0),
        BandComponent(0.0, 3000.0, 2, -20.0),
        BandComponent(15_000.0, FS / 2, 3, 6.0),
        DriftComponent(3000.0, 3300.0, 20.0, -3.0),
    ):
        got, st = _chunked(SpectrumScenario((c,), noise_fraction=0.0), n, [n // 3, n - n // 3])
        assert np.std(got["vib"]) == pytest.approx(10 ** (c.level_db / 20), rel=1e-12), c
        assert st.normalisation()["gains"] == (10 ** (c.level_db / 20),)
        assert np.all(got["n"] == 0.0)


def test_peak_bandwidth_db_is_matlabs_iirpeak_and_3db_is_scipys():
    c3 = PeakComponent(7000.0, 20.0, bandwidth_db=10 * np.log10(2))
    b, a = scn._peak_ba(c3, FS)
    b0, a0 = sg.iirpeak(7000.0, 20.0, fs=FS)
    assert np.allclose(b, b0, rtol=1e-12) and np.allclose(a, a0, rtol=1e-12)
    # MATLAB iirpeak(w0, bw, 5): the response is 5 dB down at the band edges f0 -+ bw/2 (approx.)
    b5, a5 = scn._peak_ba(PeakComponent(7000.0, 20.0, bandwidth_db=5.0), FS)
    _, h = sg.freqz(b5, a5, worN=[6825.0, 7000.0, 7175.0], fs=FS)
    assert 20 * np.log10(abs(h[1])) == pytest.approx(0.0, abs=1e-9)
    assert 20 * np.log10(abs(h[[0, 2]])) == pytest.approx([-5.0, -5.0], abs=0.1)


def _drift_reference(c, w, n):
    """The time-varying biquad in plain Python (float64, same recursion)."""
    y = np.zeros_like(w)
    x1 = x2 = y1 = y2 = 0.0
    for k in range(w.size):
        t = k / (n - 1)
        f = (
            c.start_hz * (c.end_hz / c.start_hz) ** t
            if c.law == "log"
            else (c.start_hz + (c.end_hz - c.start_hz) * t)
        )
        w0 = 2 * np.pi * f / FS
        g = 1 / (1 + np.tan(w0 / c.q / 2))
        y[k] = (1 - g) * (w[k] - x2) + 2 * g * np.cos(w0) * y1 - (2 * g - 1) * y2
        x2, x1, y2, y1 = x1, w[k], y1, y[k]
    return y


@pytest.mark.parametrize("law", ["linear", "log"])
def test_drift_is_a_time_varying_peak_exact_across_chunks(law):
    n = 20_000
    c = DriftComponent(2000.0, 8000.0, 30.0, law=law)
    f = scn._DriftFilter(c, FS, n)
    w = np.random.default_rng(0).standard_normal(n)
    y = np.concatenate([f.run(w[:777], 0), f.run(w[777:5000], 777), f.run(w[5000:], 5000)])
    assert np.allclose(y, _drift_reference(c, w, n), rtol=0, atol=1e-12)
    # it really moves: the power sits near 2 kHz at the start and near 8 kHz at the end
    big = DriftComponent(2000.0, 8000.0, 30.0, law=law)
    m = 400_000
    y = scn._DriftFilter(big, FS, m).run(np.random.default_rng(1).standard_normal(m), 0)
    for part, f0 in ((y[:8000], 2000.0), (y[-8000:], 8000.0)):  # 2 % of the run each
        freqs, p = sg.welch(part, fs=FS, nperseg=1024)
        assert abs(freqs[np.argmax(p)] - f0) < 350.0  # the window spans up to 221 Hz of f(k)


def test_runout_goes_into_the_pes_path_only():
    n = 100_000
    base = VibrationScenario(noise_fraction=0.0)
    ro = VibrationScenario(
        noise_fraction=0.0, rro_hz=(120.0, 240.0), rro_amplitude=(0.5, 0.25), nrro_level=0.1
    )
    plain, _ = _chunked(base, n, [n])
    got, _ = _chunked(ro, n, [3000, n - 3000])
    assert np.array_equal(got["a"], plain["a"]) and np.array_equal(got["v_b"], plain["v_b"])
    r = got["d"] - plain["d"]
    assert np.allclose(got["n"], got["d"] - got["v_b"], rtol=0, atol=1e-15)
    k = np.arange(n)
    sines = 0.5 * np.sin(2 * np.pi * 120 * k / FS) + 0.25 * np.sin(2 * np.pi * 240 * k / FS)
    assert np.std(r - sines) == pytest.approx(0.1, rel=0.02)
    again, _ = _chunked(ro, n, [n])  # one chunk: the same numbers
    assert np.array_equal(again["d"], got["d"])
    with pytest.raises(ScenarioError, match="rro_amplitude has 1 values for 2 rro_hz"):
        VibrationScenario(rro_hz=(1.0, 2.0), rro_amplitude=(1.0,))
    with pytest.raises(ScenarioError, match="rro_hz is given but rro_amplitude is 0"):
        SpectrumScenario((PeakComponent(1000.0),), rro_hz=(50.0,))
    with pytest.raises(ScenarioError, match="rro_hz entry 30000.0 Hz is not below fs/2"):
        signal_stream(VibrationScenario(rro_hz=(30_000.0,), rro_amplitude=1.0), P_TOY, S_TOY,
                      100, FS, 0)  # fmt: skip


def test_file_and_array_records_give_their_arrays_exactly(tmp_path):
    n = 50_000
    rng = np.random.default_rng(4)
    a, d, rro = rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n)
    np.savez(tmp_path / "rec.npz", a=a, d=d, rro=rro, fs=FS)
    for sc in (FileScenario(tmp_path / "rec.npz"), ArrayScenario({"a": a, "d": d, "rro": rro})):
        assert sc.samples == n
        got, st = _chunked(sc, n, [12_345, n - 12_345])
        assert np.array_equal(got["a"], a) and np.array_equal(got["v_b"], d)
        assert np.array_equal(got["d"], d + rro) and np.array_equal(got["n"], rro)
        assert st.normalisation()["record_samples"] == n
    looped, _ = _chunked(FileScenario(tmp_path / "rec.npz", loop=True), 2 * n + 10, [n - 5, n + 15])
    assert np.array_equal(looped["a"], np.concatenate([a, a, a[:10]]))


def test_record_errors_name_the_file_the_array_and_the_sample(tmp_path):
    n = 1000
    a = np.ones(n)
    d = np.ones(n)
    d[700] = np.nan
    np.savez(tmp_path / "rec.npz", a=a, d=d, fs=FS)
    st = signal_stream(FileScenario(tmp_path / "rec.npz"), P_TOY, S_TOY, n, FS, 0)
    st.next(500)
    with pytest.raises(ScenarioError, match=r"rec.npz: array 'd': sample 700 is nan"):
        st.next(500)
    with pytest.raises(ScenarioError, match=r"holds 1000 samples but the run asks for 1001"):
        signal_stream(FileScenario(tmp_path / "rec.npz"), P_TOY, S_TOY, n + 1, FS, 0)
    with pytest.raises(ScenarioError, match=r"sample rate is 41760 Hz but the run's is 20000 Hz"):
        signal_stream(FileScenario(tmp_path / "rec.npz"), P_TOY, S_TOY, n, 20_000.0, 0)
    with pytest.raises(ScenarioError, match="give path .* or both a_path and d_path"):
        FileScenario(a_path=tmp_path / "a.npy")
    with pytest.raises(ScenarioError, match="signal 'd' is missing"):
        ArrayScenario({"a": a})
    with pytest.raises(ScenarioError, match="unknown signal 'pes'"):
        ArrayScenario({"a": a, "d": a, "pes": a})


def test_spectrum_argument_errors():
    with pytest.raises(ScenarioError, match="at least one component"):
        SpectrumScenario(())
    with pytest.raises(ScenarioError, match="drift: law must be 'linear' or 'log'"):
        DriftComponent(1000.0, 2000.0, law="exp")
    with pytest.raises(ScenarioError, match=r"band: need 0 <= lo_hz < hi_hz"):
        BandComponent(3000.0, 1000.0)
    with pytest.raises(ScenarioError, match="band: order must be a whole number 1..12"):
        BandComponent(100.0, 1000.0, order=2.5)
    with pytest.raises(ScenarioError, match="peak: frequency_hz 25000 is not below fs/2"):
        signal_stream(SpectrumScenario((PeakComponent(25_000.0),)), P_TOY, S_TOY, 100, FS, 0)
    with pytest.raises(ScenarioError, match=r"band: \[0, fs/2\] is not a band"):
        signal_stream(SpectrumScenario((BandComponent(0.0, FS),)), P_TOY, S_TOY, 100, FS, 0)
