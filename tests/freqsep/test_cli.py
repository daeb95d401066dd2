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
    assert (tmp_path / "drive.json").exists()
