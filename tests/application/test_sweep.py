"""``freqsep sweep`` on Dask: the grid, the results against plain runs, a killed worker, an
interrupted sweep resumed, a scheduler on the loopback address with its own worker
processes."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys

import pytest
from dask.distributed import Client, LocalCluster

import freqsep
from freqsep.application import sweep as sw
from freqsep.cli import main

SWEEP = """
base = "builtin"
[set]
samples = 120000
[grid]
"models.case" = [1, 3]
seed = [0, 1]
"""
POINTS = 4
COMPARED = ("attenuation_db.total", "attenuation_db.per_band.0", "bounds_db.structure")


@pytest.fixture(scope="module")
def cluster():
    """A scheduler on 127.0.0.1 with two worker processes (each behind a nanny, which
    restarts a killed worker)."""
    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as c:
        assert c.scheduler_address.startswith("tcp://127.0.0.1:")
        yield c


@pytest.fixture(scope="module")
def uninterrupted(cluster, tmp_path_factory):
    """``freqsep sweep SWEEP --scheduler <loopback>`` run once for the module: (sweep file,
    output folder, exit status, what it printed)."""
    folder = tmp_path_factory.mktemp("sweep")
    path = folder / "small.toml"
    path.write_text(SWEEP)
    out = folder / "out"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(
            ["sweep", str(path), "--out", str(out), "--scheduler", cluster.scheduler_address]
        )
    return path, out, code, printed.getvalue()


@pytest.fixture
def sweep_file(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SWEEP)
    return path


def _stable(rows):
    """The rows without what depends on the worker and the clock."""
    drop = ("worker", "wall_seconds")
    return [
        {k: v for k, v in r.items() if k not in drop and not k.endswith(("_seconds", "per_second"))}
        for r in rows
    ]


def test_grid_times_zip_gives_the_points_with_stable_ids(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        'base = "builtin"\n[grid]\nseed = [0, 1, 2]\n'
        '[zip]\nname = ["a", "b"]\n"schedule.warmup" = [50000, 60000]\n'
    )
    s = sw.load_sweep(path)
    assert len(s.points) == 6
    assert s.varied == ["seed", "name", "schedule.warmup"]
    assert s.points[1].keys == {"seed": 0, "name": "b", "schedule.warmup": 60000}
    assert len({p.id for p in s.points}) == 6
    assert sw.load_sweep(path).points[4].id == s.points[4].id  # ids do not change


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("bogus = 1\n[grid]\nseed = [0]\n", "unknown key(s) bogus"),
        ('[zip]\nseed = [0, 1]\nname = ["a"]\n', "equal lengths"),
        ("[grid]\nseed = 3\n", "[grid] seed: must be a non-empty list"),
        ('[grid]\n"schedule.warmup" = [1000, -5]\n', "point schedule.warmup=-5"),
        ('base = "missing.toml"\n', "no config file"),
    ],
)
def test_a_wrong_sweep_file_is_named_before_anything_runs(tmp_path, capsys, text, says):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert says in err and str(path) in err, err
    assert not (tmp_path / "o" / "rows.jsonl").exists()


def test_sweep_on_a_loopback_scheduler_equals_plain_runs(cluster, uninterrupted, tmp_path, capsys):
    sweep_file, out, code, said = uninterrupted
    argv = ["sweep", str(sweep_file), "--out", str(out), "--scheduler", cluster.scheduler_address]
    assert code == 0
    assert f"{POINTS} points: {POINTS} ok, 0 failed" in said
    table = next(out.glob("results.*"))
    rows = sw.read_table(table)
    assert len(rows) == POINTS and {r["status"] for r in rows} == {"ok"}
    workers = {r["worker"] for r in rows}
    assert all(w.split(":")[1] != str(os.getpid()) for w in workers)  # not this process
    sweep = sw.load_sweep(sweep_file)
    for p, row in zip(sweep.points, rows, strict=True):
        assert row["point"] == p.id
        assert (row["key.models.case"], row["key.seed"]) == (p.keys["models.case"], p.keys["seed"])
        saved = json.loads((out / "runs" / p.id / "metrics.json").read_text())
        assert saved["attenuation_db"]["total"] == row["attenuation_db.total"]
    # the first and the last point (both keys differ) against plain `freqsep run`s
    for p, row in ((sweep.points[0], rows[0]), (sweep.points[-1], rows[-1])):
        folder = tmp_path / f"plain-{p.id}"
        case, seed = p.keys["models.case"], p.keys["seed"]
        cmd = [sys.executable, "-m", "freqsep", "run", "--out", str(folder), "--quiet"]
        cmd += ["--no-figures", "--samples", "120000", "--seed", str(seed)]
        cmd += ["--set", f"models.case={case}"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        flat = sw.flatten_metrics(json.loads((folder / "metrics.json").read_text()))
        for key in COMPARED:
            assert row[key] == flat[key], (p.keys, key)  # bit for bit
    assert (out / "attenuation.png").stat().st_size > 10_000
    record = json.loads((out / "sweep.json").read_text())
    assert record["sweep_text"] == SWEEP and record["freqsep_version"] == freqsep.__version__
    assert record["kernels"] == "called"  # FREQSEP_INLINE=0 in the suite (tests/conftest.py)
    # a second sweep into the same folder without --resume is refused, and runs nothing
    assert main(argv) == 2
    assert "give --resume" in capsys.readouterr().err


def test_a_killed_worker_loses_and_duplicates_no_point(cluster, sweep_file, tmp_path):
    client = Client(cluster.scheduler_address)
    killed = []

    def kill_a_busy_worker(counts, elapsed):
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    try:
        res = sw.run_sweep(
            sw.load_sweep(sweep_file),
            tmp_path / "out",
            scheduler=cluster.scheduler_address,
            progress=kill_a_busy_worker,
        )
    finally:
        client.close()
    assert killed, "no worker was busy after the first point"
    ids = [r["point"] for r in res.rows]
    assert sorted(ids) == sorted(p.id for p in sw.load_sweep(sweep_file).points)
    assert {r["status"] for r in res.rows} == {"ok"}
    lines = (tmp_path / "out" / sw.ROWS).read_text().splitlines()
    assert len(lines) == POINTS  # each point recorded exactly once


def test_an_interrupted_sweep_resumes_without_rerunning_finished_points(
    cluster, sweep_file, uninterrupted, tmp_path
):
    out = tmp_path / "out"
    sweep = sw.load_sweep(sweep_file)

    def stop_after_two(counts, elapsed):
        if counts["done"] >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(sweep, out, scheduler=cluster.scheduler_address, progress=stop_after_two)
    first = sw.finished_rows(out)
    assert len(first) == 2
    stamps = {i: (out / "runs" / i / "metrics.json").stat().st_mtime_ns for i in first}
    res = sw.run_sweep(sweep, out, scheduler=cluster.scheduler_address, resume=True)
    assert (res.ran, res.skipped) == (POINTS - 2, 2)
    for i, stamp in stamps.items():  # not run again
        assert (out / "runs" / i / "metrics.json").stat().st_mtime_ns == stamp
    whole = next(uninterrupted[1].glob("results.*"))
    assert _stable(sw.read_table(res.table)) == _stable(sw.read_table(whole))


def test_kernels_are_called_unless_inlining_is_asked_for(monkeypatch, tmp_path, sweep_file):
    from freqsep.application import experiment
    from freqsep.graphs.compiler import INLINE_ENV

    monkeypatch.delenv(INLINE_ENV, raising=False)
    assert sw.sweep_inline() is False and sw.sweep_inline(True) is True
    monkeypatch.setenv(INLINE_ENV, "1")
    assert sw.sweep_inline() is True and sw.sweep_inline(False) is False
    monkeypatch.setenv(INLINE_ENV, "0")
    assert sw.sweep_inline() is False
    sweep = sw.load_sweep(sweep_file)
    called, inlined = sw.structures(sweep, False), sw.structures(sweep, True)
    assert len(set(called.values())) == 1 and set(called.values()).isdisjoint(inlined.values())

    def seen(cfg, **kw):  # what run_point hands the run
        raise RuntimeError(f"inline={kw.get('inline')}")

    monkeypatch.setattr(experiment, "run_experiment", seen)
    for inline in (False, True):
        row = sw.run_point(sw.BUILTIN, {"seed": 0}, "p", str(tmp_path), False, inline)
        assert row["status"] == sw.FAILED and row["error"] == f"RuntimeError: inline={inline}"


ROWS_WITH_GAPS = [
    {"point": "a", "key.seed": 0, "attenuation_db.total": 4.613524512345678, "status": "ok"},
    {"point": "b", "key.seed": 1, "status": "failed", "error": 'ValueError: x, "y"\nz'},
]


def test_the_table_is_parquet_with_pyarrow_and_reads_back_exactly(tmp_path):
    path = sw.write_table(ROWS_WITH_GAPS, tmp_path)
    assert path.name == "results.parquet"
    import pyarrow.parquet as pq

    assert pq.read_table(path).num_rows == 2
    back = sw.read_table(path)
    assert back[0] == {**ROWS_WITH_GAPS[0], "error": None}
    assert back[1] == {**ROWS_WITH_GAPS[1], "attenuation_db.total": None}


def test_the_table_is_csv_without_a_parquet_engine_and_reads_back_exactly(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # `import pyarrow` raises ImportError
    path = sw.write_table(ROWS_WITH_GAPS, tmp_path)
    assert path.name == "results.csv" and not (tmp_path / "results.parquet").exists()
    back = sw.read_table(path)
    assert back[0] == {**ROWS_WITH_GAPS[0], "error": None}
    assert back[1] == {**ROWS_WITH_GAPS[1], "attenuation_db.total": None}


def test_progress_line_counts_and_time_left():
    line = sw.progress_line({"done": 3, "failed": 1, "running": 2, "total": 8}, 40.0)
    assert line == "4/8 points: 3 done, 1 failed, 2 running, 0 m 40 s left"


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    row = sw.run_point(
        "builtin", {"samples": 10, "vibration.kind": "file"}, "x", str(tmp_path), False
    )
    assert row["status"] == "failed"
    assert "vibration" in row["error"], row["error"]
    assert not (tmp_path / "runs" / "x" / "metrics.json").exists()


def test_an_unreachable_scheduler_is_one_error_line(sweep_file, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sw, "CONNECT_SECONDS", 1)
    argv = ["sweep", str(sweep_file), "--out", str(tmp_path / "o")]
    assert main([*argv, "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach a Dask scheduler" in err and "Traceback" not in err, err
