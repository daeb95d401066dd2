"""Malformed input never ends in a traceback: a matrix over TOML files, CLI flags, data files and
the graph API.

Each CLI case runs ``freqsep.cli.main([...])`` in-process and checks: exit status 2, exactly one
stderr line ``freqsep: error: ...`` that names the key, file or block, and no "Traceback". Every
case fails in validation, before anything is compiled or simulated, so the matrix is fast. A few
cases run the real command in a subprocess. Graph-API cases check the exception type and
message.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

from freqsep import blocks, graphs
from freqsep.cli import main

# -- helpers -----------------------------------------------------------------------------------


def one_error_line(capsys, argv: list[str], *names: str) -> str:
    """Run the command; assert exit 2 and one 'freqsep: error:' line naming every ``names``."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    lines = err.rstrip("\n").split("\n")
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("freqsep: error: "), line
    for name in names:
        assert name in line, (name, line)
    return line


def toml(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


TF_MODELS = """
[models]
kind = "tf"
fs = 40000.0
actuators = ["vcm"]
P = {num = [0.0, 1.0], den = [1.0, -0.5]}
S_D = {num = [1.0], den = [1.0]}
"R:vcm" = {num = [0.0, 0.5], den = [1.0, -0.3]}
"""

# -- TOML files: (case id, file content, words the error line must hold) ------------------------

TOML_CASES = [
    ("fs-string", 'fs = "abc"', ["fs", "'abc'"]),
    ("fs-mismatch", "fs = 1000.0", ["fs = 1000.0", "models"]),
    ("fs-bool", "fs = true", ["fs"]),
    ("seed-float", "seed = 1.5", ["seed", "1.5"]),
    ("seed-negative", "seed = -1", ["seed", ">= 0"]),
    ("seed-bool", "seed = true", ["seed", "True"]),
    ("samples-float", "samples = 2.5", ["samples", "whole number"]),
    ("samples-too-short", "samples = 5", ["samples = 5", "at least", "check_every"]),
    ("samples-string", 'samples = "many"', ["samples"]),
    ("samples-bool", "samples = true", ["samples"]),
    ("record-every-zero", "record_every = 0", ["record_every", ">= 1"]),
    ("name-number", "name = 3", ["name", "string"]),
    ("unknown-top-key", "sample = 300000", ["unknown key 'sample'"]),
    ("models-not-table", "models = 3", ["'models' must be a table"]),
    ("regions-lambda-bool", "[regions]\nlambda_q = true", ["regions.lambda_q", "True"]),
    ("regions-lambda-range", "[regions]\nlambda_q = 1.5", ["lambda_q", "(0, 1]"]),
    ("regions-lambda-list-bool", "[regions]\nlambda_s = [1.0, true, 1.0, 1.0]", ["lambda_s[1]"]),
    ("regions-n_a-zero", "[regions]\nn_a = 0", ["n_a", ">= 1"]),
    ("regions-n_a-float", "[regions]\nn_a = 2.5", ["regions.n_a", "whole number"]),
    ("regions-n_q-string", '[regions]\nn_q = [4, 4, "x", 4]', ["regions.n_q[2]"]),
    ("regions-n_q-unequal", "[regions]\nn_q = [4, 4, 3, 4]", ["n_q", "same"]),
    ("excitation-huge", "[regions]\nexcitation = 1e300", ["excitation", "max_command"]),
    ("excitation-negative", "[regions]\nexcitation = -1.0", ["excitation", ">= 0"]),
    ("excitation-nan", "[regions]\nexcitation = nan", ["regions.excitation", "nan"]),
    ("excitation-inf", "[regions]\nexcitation = inf", ["regions.excitation", "inf"]),
    ("excitation-bool", "[regions]\nexcitation = false", ["regions.excitation", "False"]),
    ("regions-count-zero", "[regions]\ncount = 0", ["regions.count", ">= 1"]),
    ("regions-count-bool", "[regions]\ncount = true", ["regions.count"]),
    ("regions-actuator", '[regions]\nactuator = "nope"', ["actuator", "'nope'", "vcm, ma"]),
    ("regions-p0", "[regions]\np0_s = 0.0", ["p0_s", "positive"]),
    ("regions-unknown", "[regions]\nbogus = 1", ["unknown key 'regions.bogus'"]),
    ("regions-length", "[regions]\nn_b = [5, 5]", ["regions.n_b has 2 values for 4 regions"]),
    ("regions-edges", '[regions]\nedges_hz = "x"', ["regions.edges_hz"]),
    ("schedule-warmup-zero", "[schedule]\nwarmup = 0", ["schedule.warmup", ">= 1"]),
    ("schedule-warmup-float", "[schedule]\nwarmup = 1.5", ["schedule.warmup"]),
    ("schedule-tol", "[schedule]\ntol = -1.0", ["schedule.tol"]),
    ("schedule-error", '[schedule]\nerror = "both"', ["schedule.error", "'both'"]),
    ("schedule-mode-number", "[schedule]\nmode = 3", ["schedule.mode"]),
    ("schedule-flag-int", "[schedule]\nidentify_during_control = 1", ["identify_during_control"]),
    ("schedule-check-bool", "[schedule]\ncheck_every = true", ["schedule.check_every"]),
    ("schedule-unknown", "[schedule]\nbogus = 1", ["unknown key 'schedule.bogus'"]),
    ("models-kind", '[models]\nkind = "excel"', ["models.kind", "'excel'"]),
    ("models-case-range", "[models]\ncase = 10", ["models.case", "1..9"]),
    ("models-case-bool", "[models]\ncase = true", ["models.case"]),
    ("models-mat-no-path", '[models]\nkind = "mat"', ["models.path", "required"]),
    (
        "models-mat-missing",
        '[models]\nkind = "mat"\npath = "/nonexistent/Model.mat"',
        ["models.path", "not found", "/nonexistent/Model.mat"],
    ),
    (
        "models-max-command-low",
        "[models]\nmax_command = 0.5\n[regions]\nexcitation = 1.0",
        ["excitation", "max_command"],
    ),
    ("models-max-command-neg", "[models]\nmax_command = -1.0", ["models.max_command"]),
    ("models-max-command-actuator", "[models]\nmax_command = {pzt = 1.0}", ["max_command.pzt"]),
    ("models-pes-unit", "[models]\npes_unit = 3", ["models.pes_unit"]),
    ("models-unknown", "[models]\nbogus = 1", ["unknown key 'models.bogus'"]),
    ("tf-no-fs", TF_MODELS.replace("fs = 40000.0\n", ""), ["models.fs"]),
    ("tf-fs-string", TF_MODELS.replace("fs = 40000.0", 'fs = "fast"'), ["models.fs"]),
    ("tf-P-missing", TF_MODELS.replace("P = {num = [0.0, 1.0], den = [1.0, -0.5]}\n", ""), ["P"]),
    ("tf-P-number", TF_MODELS.replace("P = {num = [0.0, 1.0], den = [1.0, -0.5]}", "P = 3"), ["P"]),
    ("tf-P-no-den", TF_MODELS.replace(", den = [1.0, -0.5]}", "}"), ["models.P", "den"]),
    ("tf-actuators", TF_MODELS.replace('["vcm"]', "[1, 2]"), ["models.actuators"]),
    ("tf-P-unstable", TF_MODELS.replace("-0.5]", "-1.5]"), ["models.P", "unstable", "1.5"]),
    ("bank-taps-float", "[bank]\ntaps = 2.5", ["bank.taps"]),
    ("bank-taps-small", "[bank]\ntaps = 3", ["bank_taps", ">= 8"]),
    ("bank-unknown", "[bank]\nbogus = 1", ["unknown key 'bank.bogus'"]),
    ("vibration-kind", '[vibration]\nkind = "nope"', ["vibration.kind", "'nope'"]),
    ("vibration-q-bool", '[vibration]\nkind = "peaks"\nq = true', ["vibration.q"]),
    ("vibration-rms-string", '[vibration]\nvib_rms = "loud"', ["vibration.vib_rms"]),
    ("vibration-peaks-empty", '[vibration]\nkind = "peaks"\npeaks_hz = []', ["peaks_hz"]),
    ("vibration-not-table", "vibration = 3", ["'vibration' must be a table"]),
    ("evaluation-taps", "[evaluation]\nfullband_taps = 0", ["evaluation.fullband_taps"]),
    ("evaluation-unknown", "[evaluation]\nbogus = 1", ["unknown key 'evaluation.bogus'"]),
    ("not-toml", "samples = [1,", ["c.toml", "not valid TOML"]),
]


@pytest.mark.parametrize("case, text, names", TOML_CASES, ids=[c[0] for c in TOML_CASES])
def test_toml_mistakes_are_one_line(case, text, names, tmp_path, capsys):
    cfg = toml(tmp_path, text)
    one_error_line(capsys, ["run", str(cfg), "--out", str(tmp_path / "out")], *names)


# -- CLI flags -----------------------------------------------------------------------------------

FLAG_CASES = [
    ("seed-negative", ["run", "--seed", "-1"], ["--seed", ">= 0"]),
    ("seed-float", ["run", "--seed", "1.5"], ["--seed", "1.5"]),
    ("samples-too-short", ["run", "--samples", "5"], ["samples = 5", "at least 20,000"]),
    ("samples-float", ["run", "--samples", "2.5"], ["--samples", "2.5"]),
    ("samples-word", ["run", "--samples", "abc"], ["--samples", "abc"]),
    ("samples-zero", ["run", "--samples", "0"], ["--samples", ">= 1"]),
    ("set-no-equals", ["run", "--set", "samples"], ["--set 'samples'", "KEY=VALUE"]),
    ("set-no-key", ["run", "--set", "=3"], ["--set '=3'"]),
    ("set-no-value", ["run", "--set", "seed="], ["--set 'seed='"]),
    ("set-bad-dots", ["run", "--set", "schedule..warmup=3"], ["schedule..warmup"]),
    ("set-fs-string", ["run", "--set", 'fs="abc"'], ["fs", "'abc'"]),
    ("set-fs-bare-word", ["run", "--set", "fs=abc"], ["fs", "'abc'"]),
    ("set-seed-float", ["run", "--set", "seed=1.5"], ["seed", "1.5"]),
    ("set-lambda-bool", ["run", "--set", "regions.lambda_q=true"], ["regions.lambda_q"]),
    ("set-excitation-huge", ["run", "--set", "regions.excitation=1e300"], ["excitation"]),
    ("set-into-number", ["run", "--set", "samples.x=1"], ["'samples' is not a table"]),
    ("set-unknown-key", ["run", "--set", "schedule.bogus=1"], ["schedule.bogus"]),
    ("unknown-flag", ["run", "--bogus"], ["--bogus"]),
    ("two-configs", ["run", "a.toml", "b.toml"], ["b.toml"]),
    ("unknown-command", ["frobnicate"], ["frobnicate"]),
    ("no-command", [], ["command"]),
    ("missing-config", ["run", "/nonexistent/c.toml"], ["/nonexistent/c.toml"]),
    ("config-check", ["config", "--set", "seed=1.5"], ["seed", "1.5"]),
    ("drive-case-word", ["drive", "benchmark:abc"], ["benchmark:abc", "1..9"]),
    ("drive-case-range", ["drive", "benchmark:12"], ["benchmark:12", "1..9"]),
    ("drive-case-flag", ["drive", "--case", "0"], ["--case"]),
    ("drive-not-mat", ["drive", "notmat.txt"], ["notmat.txt", ".mat"]),
    ("drive-missing-mat", ["drive", "/nonexistent/Model.mat"], ["/nonexistent/Model.mat"]),
]


@pytest.mark.parametrize("case, argv, names", FLAG_CASES, ids=[c[0] for c in FLAG_CASES])
def test_flag_mistakes_are_one_line(case, argv, names, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_error_line(capsys, argv, *names)


def test_out_that_is_a_file_fails_before_the_run(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("")
    one_error_line(capsys, ["run", "--out", str(target)], "--out", "taken", "not a folder")


def test_out_that_cannot_be_made_fails_before_the_run(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("")
    one_error_line(capsys, ["run", "--out", str(target / "sub")], "--out", "cannot write")


def test_drive_out_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("")
    one_error_line(capsys, ["drive", "--out", str(target)], "--out", "taken")


# -- data files ----------------------------------------------------------------------------------


def test_config_that_is_binary(tmp_path, capsys):
    p = tmp_path / "c.toml"
    p.write_bytes(b"\xff\xfe\x00\x01binary")
    one_error_line(capsys, ["run", str(p)], "c.toml")


def test_config_that_is_a_folder(tmp_path, capsys):
    one_error_line(capsys, ["run", str(tmp_path)], str(tmp_path), "folder")


def test_model_mat_that_is_text(tmp_path, capsys):
    fake = tmp_path / "Model.mat"
    fake.write_text("not a MAT-file\n")
    cfg = toml(tmp_path, f'[models]\nkind = "mat"\npath = "{fake}"\n')
    one_error_line(capsys, ["run", str(cfg)], "models.path", "Model.mat")


def test_drive_mat_that_is_text(tmp_path, capsys):
    fake = tmp_path / "fake.mat"
    fake.write_text("not a MAT-file\n")
    one_error_line(capsys, ["drive", str(fake), "--out", str(tmp_path / "o")], "fake.mat")


def _signals(tmp_path: Path, name: str = "sig.npz", **arrays) -> Path:
    p = tmp_path / name
    np.savez(p, **arrays)
    return p


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


FILE_CASES = [
    ("missing-file", lambda d: d / "nope.npz", ["nope.npz"]),
    ("no-d", lambda d: _signals(d, a=np.zeros(30_000)), ["sig.npz", "'d'"]),
    ("bad-zip", lambda d: _write(d / "bad.npz", b"PK\x03\x04junk"), ["bad.npz"]),
    ("unequal-lengths", lambda d: _signals(d, a=np.zeros(30_000), d=np.zeros(20_000)), ["sig"]),
    (
        "wrong-fs",
        lambda d: _signals(d, a=np.zeros(30_000), d=np.zeros(30_000), fs=np.array(1000.0)),
        ["1000", "Hz"],
    ),
    ("csv-of-words", lambda d: _write(d / "s.csv", b"a,d\nfoo,bar\n"), ["s.csv"]),
]


@pytest.mark.parametrize("case, make, names", FILE_CASES, ids=[c[0] for c in FILE_CASES])
def test_signal_file_mistakes_are_one_line(case, make, names, tmp_path, capsys):
    path = make(tmp_path)
    cfg = toml(tmp_path, f'[vibration]\nkind = "file"\npath = "{path}"\n')
    one_error_line(capsys, ["run", str(cfg), "--out", str(tmp_path / "o")], *names)


# -- classification: freqsep's errors are one line, a bug shows its traceback -------------------


def test_a_run_stopped_by_non_finite_values_is_one_line(tmp_path, capsys, monkeypatch):
    from freqsep.application import experiment

    def stopped(*args, **kwargs):
        raise graphs.NonFiniteError(
            "block 'ident0' (SubbandIdentifier) produced a non-finite value (NaN or Inf) on "
            "output 'out' at sample 12345",
            block="ident0",
            port="out",
            sample=12345,
        )

    monkeypatch.setattr(experiment, "run_experiment", stopped)
    one_error_line(capsys, ["run", "--out", str(tmp_path), "--quiet"], "ident0", "12345")


def test_an_internal_error_shows_its_traceback_and_asks_for_a_report(tmp_path, capsys, monkeypatch):
    from freqsep.application import experiment

    def bug(*args, **kwargs):
        raise ValueError("some internal invariant broke")

    monkeypatch.setattr(experiment, "run_experiment", bug)
    code = main(["run", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 1
    assert "Traceback" in err and "some internal invariant broke" in err
    assert err.rstrip().splitlines()[-1].startswith("freqsep: internal error, please report it")


def test_help_lists_the_config_keys_and_kinds(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["run", "--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    for word in ("models.kind", "benchmark, mat, tf", "case", "vibration.kind", "peaks"):
        assert word in out, word


def test_config_list_prints_every_key_with_default_and_meaning(capsys):
    import dataclasses

    from freqsep.application import RegionSpec, ScheduleSpec
    from freqsep.library.evaluation import EvaluationSettings

    assert main(["config", "--list"]) == 0
    out = capsys.readouterr().out
    keys = {line.split()[0] for line in out.splitlines()[1:] if line.startswith("  ")}
    expected = {f"regions.{f.name}" for f in dataclasses.fields(RegionSpec)} - {"regions.band_hz"}
    expected |= {f"schedule.{f.name}" for f in dataclasses.fields(ScheduleSpec)}
    expected |= {f"evaluation.{f.name}" for f in dataclasses.fields(EvaluationSettings)}
    expected |= {"samples", "seed", "fs", "models.kind", "models.case", "vibration.kind"}
    assert expected <= keys, expected - keys
    assert "lambda_q" in out and "0.99999" in out and "forgetting factor" in out


# -- a few as the real command ---------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, name",
    [
        (["run", "--seed", "-1"], "--seed"),
        (["run", "--set", 'fs="abc"'], "fs"),
        (["drive", "notmat.txt"], "notmat.txt"),
    ],
)
def test_the_command_prints_one_line(argv, name, tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "freqsep", *argv],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    lines = done.stderr.rstrip("\n").split("\n")
    assert len(lines) == 1 and lines[0].startswith("freqsep: error: ") and name in lines[0]


# -- the graph API -------------------------------------------------------------------------------


def _loop_graph() -> graphs.Graph:
    g = graphs.Graph(fs=1000.0)
    g.add("w", blocks.ArraySource(np.ones(100)))
    g.add("y", blocks.Probe())
    g.connect("w", "y")
    return g


@pytest.mark.parametrize("n", [2.7, 3.0, True, -1, "5", None])
def test_simulation_run_takes_whole_sample_counts_only(n):
    sim = _loop_graph().compile(debug=True)
    with pytest.raises(graphs.GraphError, match=r"run\(n\): n must be a whole number"):
        sim.run(n)
    assert sim.samples == 0


def test_simulation_run_takes_numpy_integers():
    sim = _loop_graph().compile(debug=True)
    assert sim.run(np.int64(3))["y"].shape == (3,)


def test_a_nan_in_an_array_source_says_where_it_is():
    x = np.zeros(100_000)
    x[4321] = np.nan
    with pytest.raises(blocks.BlockError) as err:
        blocks.ArraySource(x)
    msg = str(err.value)
    assert "sample 4321" in msg and "'out'" in msg and "x[4321] is nan" in msg
    assert len(msg) < 300  # no dump of the array


def test_a_nan_in_a_two_column_source_names_the_element():
    x = np.zeros((50, 2))
    x[7, 1] = np.inf
    with pytest.raises(blocks.BlockError, match=r"sample 7, element 1 of output 'out'"):
        blocks.ArraySource(x)


def test_a_nan_in_streamed_data_names_the_block_and_the_sample():
    g = graphs.Graph(fs=1000.0)
    g.add("w", blocks.ArraySource(width=1))
    g.add("y", blocks.Probe())
    g.connect("w", "y")
    sim = g.compile(debug=True)
    sim.run(10, inputs={"w": np.ones(10)})
    chunk = np.ones(10)
    chunk[3] = np.nan
    with pytest.raises(blocks.BlockError, match=r"block 'w': .*at sample 13 of output 'out'"):
        sim.run(10, inputs={"w": chunk})


def test_an_unstable_iir_warns_with_its_pole_radius():
    with pytest.warns(blocks.iir.UnstableFilterWarning, match=r"pole radius is 1\.5 \(> 1\)"):
        blocks.IIR.from_tf([1.0], [1.0, -1.5])
    with pytest.warns(blocks.iir.UnstableFilterWarning, match="pole radius"):
        blocks.IIR.from_tf([1.0], [1.0, -2.2, 1.2], form="direct")


def test_stable_and_marginal_iirs_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        blocks.IIR.from_tf([0.0, 0.5, 0.2], [1.0, -1.2, 0.5])
        blocks.IIR.from_tf([1.0], [1.0, -2.0, 1.0])  # double integrator: on the unit circle
        blocks.IIR.from_modes([(0.0, 0.0, 1.0), (1000.0, 0.01, 1.0)], fs=50_000.0)


def test_a_non_finite_output_stops_the_run_naming_the_block():
    g = graphs.Graph(fs=1000.0)
    g.add("w", blocks.ArraySource(np.ones(2000)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", blocks.iir.UnstableFilterWarning)
        g.add("H", blocks.IIR.from_tf([0.0, 1.0], [1.0, -10.0]))
    g.add("y", blocks.Probe())
    g.chain("w", "H", "y")
    sim = g.compile(debug=True)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(graphs.NonFiniteError, match=r"block 'H' \(IIR\).*output 'out'"):
            sim.run(2000)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"lambda_q": True}, r"regions\[0\]\.lambda_q: must be in \(0, 1\], got True"),
        ({"n_a": 2.0}, r"regions\[0\]\.n_a: must be a whole number >= 1"),
        ({"excitation": 1e300}, r"regions\[0\]\.excitation: 1e\+300 is above .*max_command"),
        ({"excitation": float("nan")}, r"regions\[0\]\.excitation: must be a finite level"),
    ],
)
def test_spec_rejects_booleans_non_integers_and_out_of_range_levels(change, match):
    from freqsep.application import FreqSepSpec, RegionSpec, SpecError

    with pytest.raises(SpecError, match=match):
        FreqSepSpec(
            fs=1000.0,
            actuators={"vcm": ([0.0, 1.0], [1.0])},
            P=([0.0, 1.0], [1.0]),
            S_D=([1.0], [1.0]),
            regions=[RegionSpec(actuator="vcm", **change), RegionSpec(actuator="vcm")],
        )


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("seed", -1, r"seed: must be a whole number >= 0"),
        ("seed", 1.5, r"seed: must be a whole number >= 0"),
        ("samples", True, r"samples: must be a whole number >= 1"),
        ("max_command", {"pzt": 1.0}, r"max_command: unknown actuator 'pzt'"),
    ],
)
def test_spec_rejects_bad_run_settings(field, value, match):
    from freqsep.application import FreqSepSpec, RegionSpec, SpecError

    with pytest.raises(SpecError, match=match):
        FreqSepSpec(
            fs=1000.0,
            actuators={"vcm": ([0.0, 1.0], [1.0])},
            P=([0.0, 1.0], [1.0]),
            S_D=([1.0], [1.0]),
            regions=[RegionSpec(actuator="vcm"), RegionSpec(actuator="vcm")],
            **{field: value},
        )
