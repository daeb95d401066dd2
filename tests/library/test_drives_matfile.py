"""drives.from_mat on the authors' Model.mat against the plain-number copy models_extracted.json.

Both files live in ``../shared/data/aafc`` beside the repository (never in it); the tests fail,
not skip, when they are missing.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as sg

from freqsep.library import drives
from freqsep.library.drives import report

AAFC = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "aafc"
MODEL_MAT = AAFC / "Model.mat"
EXTRACTED = AAFC / "models_extracted.json"

VARIABLES = {"P": "TF_vib2pes", "S_D": "TF_vib2acc", "R:vcm": "VCM", "R:ma": "MA"}


def _require(path: Path) -> Path:
    if not path.is_file():
        pytest.fail(
            f"missing authors' data file {path}: the tests need ../shared/data/aafc beside the "
            "repository (Model.mat and models_extracted.json)",
            pytrace=False,
        )
    return path


@pytest.fixture(scope="module")
def drive():
    return drives.from_mat(_require(MODEL_MAT))


@pytest.fixture(scope="module")
def extracted():
    return json.loads(_require(EXTRACTED).read_text())


def test_drive_interface(drive):
    assert drive.actuators == ("vcm", "ma")
    assert set(drive.paths) == {"P", "S_D", "R:vcm", "R:ma"}
    assert drive.fs == pytest.approx(41_760.0, rel=1e-12)
    assert drive.loop is None


@pytest.mark.parametrize("key", list(VARIABLES))
def test_responses_equal_freqz_of_extracted_coefficients(drive, extracted, key):
    var = extracted[VARIABLES[key]]
    b, a = np.asarray(var["num"], float), np.asarray(var["den"], float)
    assert drive.fs == pytest.approx(1.0 / var["Ts"], rel=1e-12)
    f = np.linspace(0.0, drive.fs / 2, 4001)
    _, ref = sg.freqz(b, a, worN=f, fs=drive.fs)
    h = drive.freqresp(key, f)
    assert np.max(np.abs(h - ref) / np.abs(ref)) < 1e-9


@pytest.mark.parametrize("key", ["R:vcm", "R:ma"])
def test_b0_zero_is_kept(drive, extracted, key):
    var = extracted[VARIABLES[key]]
    b, a = np.asarray(var["num"], float), np.asarray(var["den"], float)
    assert b[0] == 0.0 and drive.path(key).num[0] == 0.0
    imp = np.zeros(600)
    imp[0] = 1.0
    ref = sg.lfilter(b, a, imp)
    h = drive.path(key).impulse(600)
    assert h[0] == 0.0
    np.testing.assert_allclose(h, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))


def test_block_of_b0_zero_model_runs_like_lfilter(drive, extracted):
    from freqsep import blocks, graphs

    var = extracted["VCM"]
    b, a = np.asarray(var["num"], float), np.asarray(var["den"], float)
    u = np.random.default_rng(0).standard_normal(4000)
    g = graphs.Graph(fs=drive.fs)
    g.add("u", blocks.ArraySource(u))
    g.add("R", drive.R("vcm").to_block())
    g.add("y", blocks.Probe())
    g.chain("u", "R", "y")
    y = g.compile().run(u.size)["y"]
    ref = sg.lfilter(b, a, u)
    assert np.max(np.abs(y - ref)) < 1e-9 * np.max(np.abs(ref))


def test_report_figures_match_the_field_notes(drive):
    # NOTES.md "The paper's models": dB at 100 Hz / 1 kHz / 5 kHz / 10 kHz / 20 kHz
    notes = {
        "P": [-18.0, 1.7, -10.4, -18.7, -28.4],
        "S_D": [-25.2, -22.7, -8.4, -6.6, -24.4],
        "R:vcm": [-12.9, -5.4, -8.5, -24.8, -39.8],
        "R:ma": [-47.1, -38.9, -35.3, -32.8, -19.3],
    }
    rep = report.loop_report(drive)
    assert "loop" not in rep
    for key, ref in notes.items():
        got = list(rep["paths"][key]["magnitude_dB"].values())
        np.testing.assert_allclose(got, ref, atol=0.051, err_msg=key)
    assert rep["paths"]["P"]["max_abs_pole"] == pytest.approx(0.9999977, abs=1e-7)


def test_plot_drive_writes_pngs(drive, tmp_path):
    paths = report.plot_drive(drive, tmp_path)
    assert len(paths) == 4
    for p in paths:
        assert p.is_file() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert ":" not in p.name


def test_errors_name_file_and_variable(tmp_path):
    missing = tmp_path / "nope.mat"
    with pytest.raises(FileNotFoundError, match="nope.mat"):
        drives.from_mat(missing)
    with pytest.raises(drives.MatFileError, match="NoSuchVar"):
        drives.from_mat(
            _require(MODEL_MAT),
            variables={"P": "NoSuchVar", "S_D": "TF_vib2acc", "R:vcm": "VCM"},
        )
    with pytest.raises(drives.DriveError, match="R:ma"):
        drives.Drive(fs=1.0, actuators=("vcm", "ma"), paths={})
