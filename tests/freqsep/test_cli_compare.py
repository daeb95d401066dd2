"""``freqsep compare`` on the built-in drive (no model file needed): files, help, mistakes."""

from __future__ import annotations

import json
import subprocess
import sys

import matplotlib.image

from freqsep.cli import main


def test_compare_writes_json_and_figure(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(
        ["compare", "--algorithms", "fxrls_oracle", "--samples", "30000", "--out", str(out)]
    )
    stdout, err = capsys.readouterr()
    assert code == 0, err
    data = json.loads((out / "compare.json").read_text())
    assert list(data["algorithms"]) == ["fxrls_oracle"]
    row = data["algorithms"]["fxrls_oracle"]
    assert set(row) == {
        "attenuation_db",
        "bounds_db",
        "ns_per_sample",
        "adapted_parameters",
        "converge_samples",
    }
    img = matplotlib.image.imread(out / "compare.png")
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200 and img.shape[2] in (3, 4)
    assert img[..., :3].std() > 0.01  # not a blank image
    assert "fxrls_oracle" in stdout and "compare.json" in stdout


def test_compare_help_exits_zero():
    res = subprocess.run(
        [sys.executable, "-m", "freqsep.cli", "compare", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    assert "--algorithms" in res.stdout and "compare.json" in res.stdout


def _one_error_line(capsys, argv):
    code = main(argv)
    _, err = capsys.readouterr()
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.rstrip("\n").split("\n")
    assert len(lines) == 1, err
    assert lines[0].startswith("freqsep: error: ")
    return lines[0]


def test_unknown_algorithm_is_one_line_exit_2(capsys, tmp_path):
    line = _one_error_line(
        capsys, ["compare", "--algorithms", "freqsep,fxmagic", "--out", str(tmp_path)]
    )
    assert "'fxmagic'" in line
    for valid in ("freqsep", "fxrls_oracle", "fxrls", "fxlms"):
        assert valid in line


def test_bad_compare_key_in_config_is_one_line_exit_2(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("samples = 30000\n[compare]\nn_taps = 16\nexcitaton = 1.0\n")
    line = _one_error_line(capsys, ["compare", str(cfg), "--out", str(tmp_path / "o")])
    assert "compare.excitaton" in line and str(cfg) in line


def test_run_with_a_baseline_algorithm_equals_compare_of_that_algorithm(tmp_path, capsys):
    from freqsep.application.compare import compare

    out = tmp_path / "run"
    argv = ["run", "--set", "algorithm=fxrls_oracle", "--samples", "30000", "--out", str(out)]
    code = main([*argv, "--no-figures"])
    stdout, err = capsys.readouterr()
    assert code == 0, err
    m = json.loads((out / "metrics.json").read_text())
    assert m["algorithm"] == "fxrls_oracle" and m["samples"] == 30000
    # the same numbers as the compare API on the same config, computed apart from the CLI
    ref = compare(None, ["fxrls_oracle"], overrides={"samples": 30000})["algorithms"]
    row = ref["fxrls_oracle"]
    assert m["attenuation_db"] == row["attenuation_db"] and m["bounds_db"] == row["bounds_db"]
    assert m["adapted_parameters"] == row["adapted_parameters"]
    assert "fxrls_oracle" in stdout and not (out / "compare.png").exists()


def test_run_with_an_unknown_algorithm_names_the_key_and_the_choices(capsys, tmp_path):
    line = _one_error_line(
        capsys, ["run", "--set", "algorithm=fxnope", "--out", str(tmp_path / "x")]
    )
    assert "algorithm" in line and "'fxlms'" in line and "'fxnope'" in line
    line = _one_error_line(
        capsys,
        ["run", "--set", "algorithm=fxlms", "--save-signals", "--out", str(tmp_path / "y")],
    )
    assert "--save-signals" in line and "freqsep" in line
