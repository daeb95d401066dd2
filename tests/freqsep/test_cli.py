"""The command line: --help, and one 'freqsep: error:' line (exit 2) for a user mistake."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "freqsep", *args], capture_output=True, text=True, timeout=300
    )


def test_help_lists_the_commands():
    out = run("--help")
    assert out.returncode == 0
    for cmd in ("run", "drive", "bench"):
        assert cmd in out.stdout
    run_help = run("run", "--help")
    assert "--samples" in run_help.stdout and "--out" in run_help.stdout


def test_missing_config_is_one_error_line_without_traceback(tmp_path):
    out = run("run", str(tmp_path / "nope.toml"))
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert out.stderr.strip().startswith("freqsep: error:") and "nope.toml" in out.stderr


def test_bad_override_is_reported(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[regions]\ncount = 2\nactuator = 'nope'\n")
    out = run("run", str(cfg))
    assert out.returncode == 2
    assert "unknown actuator 'nope'" in out.stderr and "Traceback" not in out.stderr


BENCHMARK_JSON = (
    Path(__file__).resolve().parents[2].parent
    / "shared"
    / "data"
    / "atsumi"
    / "atsumi_benchmark.json"
)


def test_drive_command_prints_the_loop_figures(tmp_path):
    # expected figures: the benchmark JSON's margins of the nominal loop, computed there from the
    # benchmark's own matrices by an independent script (numpy/scipy, cross-checked with
    # python-control), not by freqsep
    if not BENCHMARK_JSON.is_file():
        pytest.fail(f"missing {BENCHMARK_JSON} (../shared beside the repository)", pytrace=False)
    ref = json.loads(BENCHMARK_JSON.read_text())["sanity_check_computed"]["nominal_case2"]
    gm_db = min(gm for _, gm in ref["phase_crossovers_Hz_GM_dB"] if gm > 0)
    out = run("drive", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    for label, value in (
        ("gain crossover", f"{ref['first_gain_crossover_Hz']:.1f} Hz"),
        ("phase margin", f"{ref['phase_margin_deg_at_first_crossover']:.2f} deg"),
        ("gain margin", f"{gm_db:.2f} dB"),
        ("peak |S|", f"{ref['peak_S_dB']:+.2f} dB at {ref['peak_S_f_Hz'] / 1e3:.2f} kHz"),
        ("closed loop", f"stable (max |pole| {ref['closed_loop_max_abs_pole']:.5f})"),
    ):
        pattern = re.escape(label) + r"\s+" + re.escape(value)
        assert re.search(pattern, out.stdout), (label, value, out.stdout)
    assert len(list(tmp_path.glob("*.png"))) >= 4
    # drive.json and the table: the 3-sigma of all nine cases, against the benchmark manual's
    # Figure 8 as the benchmark JSON transcribes it (to about +-0.002 % of the track pitch)
    report = json.loads((tmp_path / "drive.json").read_text())
    perf = json.loads(BENCHMARK_JSON.read_text())["reported_performance"]
    manual = perf["three_sigma_yc_percent_track_pitch"]["values_case1_to_9"]
    assert [c["case"] for c in report["cases"]] == list(range(1, 10))
    for c, ref3 in zip(report["cases"], manual, strict=True):
        assert abs(c["three_sigma_percent"] - ref3) <= 0.01, (c["case"], c["three_sigma_percent"])
        assert f"{c['three_sigma_percent']:14.3f}" in out.stdout
        assert c["phase_margin_deg"] > 40 and c["stable"]


def _strict(name):
    raise ValueError(f"metrics.json holds {name}, which is not JSON")


def test_a_short_run_writes_strict_json_metrics_and_its_figures(tmp_path):
    # 1e5 samples: shorter than the built-in schedule, so W_1..W_3 are still zero (infinite
    # controller errors) and the schedule does not finish; figures on
    out = run("run", "--samples", "100000", "--quiet", "--save-signals", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr
    text = (tmp_path / "metrics.json").read_text()
    m = json.loads(text, parse_constant=_strict)  # NaN, Infinity and -Infinity raise
    assert any("did not finish" in note for note in m["notes"])
    nulls = [r for r in m["regions"] if r["controller_gain_error_db_max"] is None]
    assert nulls and any("W_1 is still zero" in note for note in m["notes"])
    assert "NOT FINISHED" in out.stdout
    schema = json.loads((tmp_path / "metrics_schema.json").read_text())
    assert "notes" in schema
    assert (tmp_path / "signals.npz").is_file() and "signals.npz" in out.stdout
    for name in ("bank", "models", "controllers", "pes_spectra", "pes_trace", "coefficients"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000, name


def test_config_list_and_check(tmp_path):
    out = run("config", "--list")
    assert out.returncode == 0 and "regions.lambda_q" in out.stdout
    out = run("config", "--set", "seed=3")
    assert out.returncode == 0 and "valid" in out.stdout and "seed 3" in out.stdout
