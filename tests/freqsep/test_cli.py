"""The command line: --help, and one 'freqsep: error:' line (exit 2) for a user mistake."""

import subprocess
import sys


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


def test_drive_command_prints_the_loop_figures(tmp_path):
    out = run("drive", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "2897.8 Hz" in out.stdout and "55.63 deg" in out.stdout and "+5.92 dB" in out.stdout
    assert len(list(tmp_path.glob("*.png"))) >= 4
    assert (tmp_path / "drive.json").exists()
