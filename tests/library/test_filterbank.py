"""Tests of the cosine-modulated filter bank against the authors' banks, scipy and closed forms."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from freqsep.library.filterbank import (
    BankReport,
    FilterBankError,
    band_edges,
    bank_report,
    cosine_modulate,
    cosine_modulated_bank,
    design_prototype,
    plot_bank,
    synthesis_bank,
)

AAFC_DIR = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "aafc"
AUTHORS_BANKS = ("F3", "F4", "F5", "F7")


def _aafc_file(name: str) -> Path:
    path = AAFC_DIR / name
    if not path.is_file():
        pytest.fail(
            f"authors' reference file {path} is missing: these tests need the shared folder "
            f"'shared/data/aafc/{name}' beside the repository root"
        )
    return path


@pytest.fixture(scope="module")
def authors_banks() -> dict[str, np.ndarray]:
    data = json.loads(_aafc_file("filterbanks_extracted.json").read_text())
    return {key: np.asarray(data[key], dtype=np.float64) for key in AUTHORS_BANKS}


@pytest.fixture(scope="module")
def bank_4x65() -> np.ndarray:
    return cosine_modulated_bank(4, 65)


def _freqz_rows(h: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.array([signal.freqz(row, worN=w)[1] for row in h])


# ----------------------------------------------------------------------------- authors' banks


@pytest.mark.parametrize("key", AUTHORS_BANKS)
def test_reproduces_authors_bank(authors_banks: dict[str, np.ndarray], key: str) -> None:
    reference = authors_banks[key]
    n_bands = int(key[1:])
    assert reference.shape == (n_bands, 8 * n_bands)
    h = cosine_modulated_bank(n_bands)  # default L = 2 K N, K = 4
    assert h.dtype == np.float64
    assert h.shape == reference.shape
    assert np.max(np.abs(h - reference)) < 1e-5


def test_reproduces_authors_mat_file() -> None:
    import matio

    mat = matio.load_from_mat(str(_aafc_file("FilterBank.mat")))
    for key in AUTHORS_BANKS:
        reference = np.vstack(
            [np.asarray(row, dtype=np.float64).ravel() for row in mat[key].ravel()]
        )
        h = cosine_modulated_bank(reference.shape[0], reference.shape[1])
        assert np.max(np.abs(h - reference)) < 1e-5, key


# ----------------------------------------------------------------------------- design


def test_paper_bank_reaches_105_db(bank_4x65: np.ndarray) -> None:
    report = bank_report(bank_4x65)
    assert isinstance(report, BankReport)
    assert (report.n_bands, report.n_taps) == (4, 65)
    assert report.stopband_attenuation_db >= 105.0
    assert report.aliasing_db <= -100.0
    assert report.passband_ripple_db <= 0.05
    assert report.distortion_gain == pytest.approx(1.0 / 4.0, rel=1e-3)


def test_modulation_formula_elementwise() -> None:
    rng = np.random.default_rng(1)
    p = rng.standard_normal(13)
    n_bands = 3
    h = cosine_modulate(p, n_bands)
    for k in range(n_bands):
        for n in range(p.size):
            arg = (math.pi / n_bands) * (k + 0.5) * (n - 6.0) + (-1) ** k * math.pi / 4.0
            assert h[k, n] == pytest.approx(2.0 * p[n] * math.cos(arg), abs=1e-15)


def test_prototype_is_remez_design_at_a_local_optimum() -> None:
    n_bands, n_taps = 4, 65
    p, w_p = design_prototype(n_bands, n_taps)
    assert 0.0 < w_p < math.pi / n_bands
    # the same equiripple design written with MATLAB-style edges (1 = Nyquist)
    again = signal.remez(
        n_taps, [0.0, w_p / math.pi, 1.0 / n_bands, 1.0], [1.0, 0.0], weight=[5.0, 1.0], fs=2.0
    )
    np.testing.assert_allclose(p, again, atol=1e-12)
    np.testing.assert_allclose(p, p[::-1], atol=1e-15)  # linear phase

    def complementarity_error(q: np.ndarray) -> float:
        w = np.linspace(0.0, math.pi / n_bands, 1025)  # 2N divides 4096: exact mirror
        power = np.abs(signal.freqz(q, worN=w)[1]) ** 2
        return float(np.max(np.abs(power + power[::-1] - 1.0)))

    best = complementarity_error(p)
    assert best < 0.01
    for delta in (-1e-3, 1e-3):
        q = signal.remez(
            n_taps,
            [0.0, (w_p + delta) / math.pi, 1.0 / n_bands, 1.0],
            [1.0, 0.0],
            weight=[5.0, 1.0],
            fs=2.0,
        )
        assert complementarity_error(q) > best


def test_default_length_and_overlap_factor() -> None:
    assert cosine_modulated_bank(3).shape == (3, 24)
    assert cosine_modulated_bank(3, overlap_factor=2).shape == (3, 12)
    assert cosine_modulated_bank(5, 23).shape == (5, 23)


def test_each_filter_peaks_inside_its_band() -> None:
    n_bands = 7
    h = cosine_modulated_bank(n_bands, 56)
    w = np.linspace(0.0, math.pi, 7001)
    mag = np.abs(_freqz_rows(h, w))
    for k in range(n_bands):
        peak = w[np.argmax(mag[k])]
        assert k * math.pi / n_bands <= peak <= (k + 1) * math.pi / n_bands
        assert np.max(mag[k]) == pytest.approx(1.0, abs=0.01)


def test_synthesis_bank_is_time_reversal(bank_4x65: np.ndarray) -> None:
    f = synthesis_bank(bank_4x65)
    n_taps = bank_4x65.shape[1]
    for k in range(bank_4x65.shape[0]):
        for n in range(n_taps):
            assert f[k, n] == bank_4x65[k, n_taps - 1 - n]


# ----------------------------------------------------------------------------- report vs scipy


@pytest.mark.parametrize(("n_bands", "n_taps"), [(4, 65), (7, 56)])
def test_report_agrees_with_freqz(n_bands: int, n_taps: int) -> None:
    h = cosine_modulated_bank(n_bands, n_taps)
    f = h[:, ::-1]
    report = bank_report(h)
    w = np.linspace(0.0, math.pi, 24001)
    hw = _freqz_rows(h, w)
    for k in range(n_bands):
        stop = np.abs(w - (k + 0.5) * math.pi / n_bands) >= math.pi / n_bands
        attenuation = -20.0 * np.log10(np.abs(hw[k, stop]).max() / np.abs(hw[k]).max())
        assert report.band_attenuation_db[k] == pytest.approx(attenuation, abs=0.3)
    assert report.stopband_attenuation_db == pytest.approx(min(report.band_attenuation_db))

    t0 = np.abs(np.sum(_freqz_rows(f, w) * hw, axis=0)) / n_bands
    assert report.distortion_gain == pytest.approx(t0.mean(), rel=1e-4)
    ripple = 20.0 * np.log10(t0.max() / t0.min())
    assert report.passband_ripple_db == pytest.approx(ripple, rel=0.05)

    w_full = np.linspace(0.0, 2.0 * math.pi, 24001)
    fw = _freqz_rows(f, w_full)
    alias = max(
        np.abs(np.sum(fw * _freqz_rows(h, w_full - 2.0 * math.pi * l / n_bands), axis=0)).max()
        for l in range(1, n_bands)
    )
    expected = 20.0 * np.log10(alias / n_bands / t0.mean())
    assert report.aliasing_db == pytest.approx(expected, abs=1.0)


def test_attenuation_is_relative_to_peak_gain(bank_4x65: np.ndarray) -> None:
    plain = bank_report(bank_4x65)
    scaled = bank_report(2.0 * bank_4x65)
    assert scaled.stopband_attenuation_db == pytest.approx(plain.stopband_attenuation_db)
    assert scaled.aliasing_db == pytest.approx(plain.aliasing_db)
    assert scaled.distortion_gain == pytest.approx(4.0 * plain.distortion_gain)


# ----------------------------------------------------------------------------- reconstruction


def test_distortion_is_a_delay(bank_4x65: np.ndarray) -> None:
    n_bands, n_taps = bank_4x65.shape
    f = synthesis_bank(bank_4x65)
    t0 = sum(np.convolve(f[k], bank_4x65[k]) for k in range(n_bands)) / n_bands
    assert int(np.argmax(np.abs(t0))) == n_taps - 1
    report = bank_report(bank_4x65)
    off = np.delete(t0, n_taps - 1)
    bound = t0[n_taps - 1] * (10.0 ** (report.passband_ripple_db / 20.0) - 1.0)
    assert np.max(np.abs(off)) <= bound
    assert t0[n_taps - 1] == pytest.approx(1.0 / n_bands, rel=3e-3)


@pytest.mark.parametrize(("n_bands", "n_taps"), [(4, 65), (8, 65)])
def test_decimated_analysis_synthesis_reconstructs(n_bands: int, n_taps: int) -> None:
    h = cosine_modulated_bank(n_bands, n_taps)
    f = synthesis_bank(h)
    x = np.random.default_rng(7).standard_normal(8000)
    y = np.zeros(x.size * 2)
    for k in range(n_bands):
        sub = signal.upfirdn(h[k], x, up=1, down=n_bands)
        out = signal.upfirdn(f[k], sub, up=n_bands, down=1)
        y[: out.size] += out
    report = bank_report(h)
    delay = n_taps - 1
    core = slice(2 * n_taps, x.size - 2 * n_taps)
    target = report.distortion_gain * x[core]
    error = y[core.start + delay : core.stop + delay] - target
    relative_rms = np.sqrt(np.mean(error**2) / np.mean(target**2))
    # |T0| deviation from its mean plus every alias term, as amplitude ratios
    bound = (10.0 ** (report.passband_ripple_db / 20.0) - 1.0) + (n_bands - 1) * 10.0 ** (
        report.aliasing_db / 20.0
    )
    assert relative_rms <= bound
    assert relative_rms < 0.02


# ----------------------------------------------------------------------------- edges and figure


def test_band_edges_match_paper_regions() -> None:
    # paper: Fs = 41,760 Hz, Nyquist 20,880 Hz, four uniform regions
    expected = [[0.0, 5220.0], [5220.0, 10440.0], [10440.0, 15660.0], [15660.0, 20880.0]]
    np.testing.assert_allclose(band_edges(4, 41760.0), expected, rtol=0, atol=1e-9)
    assert band_edges(7, 2.0).shape == (7, 2)


def test_plot_bank_draws_each_band() -> None:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    fs = 41760.0
    h = cosine_modulated_bank(4, 65)
    ax = plot_bank(h, fs)
    assert isinstance(ax, Axes)
    lines = ax.get_lines()
    assert len(lines) == 4
    for k, line in enumerate(lines):
        freq, db = line.get_xdata(), line.get_ydata()
        assert freq[0] == 0.0 and freq[-1] == pytest.approx(fs / 2.0)
        i = len(freq) // 3
        expected = 20.0 * np.log10(abs(signal.freqz(h[k], worN=[freq[i]], fs=fs)[1][0]))
        assert db[i] == pytest.approx(max(expected, -160.0), abs=1e-6)
    own = Figure().add_subplot()
    assert plot_bank(h, fs, ax=own) is own
    assert len(own.get_lines()) == 4


# ----------------------------------------------------------------------------- argument errors


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"n_bands": 1}, FilterBankError, "n_bands"),
        ({"n_bands": 4, "n_taps": 7}, FilterBankError, "n_taps"),
        ({"n_bands": 4.0}, TypeError, "n_bands"),
        ({"n_bands": 4, "n_taps": 65.0}, TypeError, "n_taps"),
        ({"n_bands": 4, "overlap_factor": 0}, FilterBankError, "overlap_factor"),
        ({"n_bands": 4, "weights": (5.0,)}, FilterBankError, "weights"),
        ({"n_bands": 4, "weights": (5.0, -1.0)}, FilterBankError, "weights"),
        ({"n_bands": 4, "n_taps": 400}, FilterBankError, "n_taps"),
    ],
)
def test_design_argument_errors(kwargs: dict, error: type, name: str) -> None:
    with pytest.raises(error, match=name):
        cosine_modulated_bank(**kwargs)


def test_other_argument_errors() -> None:
    with pytest.raises(FilterBankError, match="h must be a 2-D"):
        bank_report(np.ones(8))
    with pytest.raises(FilterBankError, match="h must be a 2-D"):
        synthesis_bank(np.ones((1, 8)))
    with pytest.raises(FilterBankError, match="finite"):
        bank_report(np.full((2, 8), np.nan))
    with pytest.raises(FilterBankError, match="f must have one row per band"):
        bank_report(np.ones((4, 8)), f=np.ones((3, 8)))
    with pytest.raises(FilterBankError, match="stop_edge"):
        bank_report(np.ones((4, 8)), stop_edge=math.pi)
    with pytest.raises(FilterBankError, match="n_grid"):
        bank_report(np.ones((4, 8)), n_grid=4)
    with pytest.raises(FilterBankError, match="fs"):
        band_edges(4, 0.0)
    with pytest.raises(FilterBankError, match="fs"):
        plot_bank(np.ones((4, 8)), -1.0)
    with pytest.raises(TypeError, match="h must hold real numbers"):
        bank_report(np.ones((4, 8), dtype=complex))
