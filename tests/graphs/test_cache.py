"""The compile cache: per-user folder, checked before use; atomic, hash-checked entries.

Each test runs a small graph (noise -> IIR -> Probe, checked against scipy.signal.lfilter) in a
subprocess with its own FREQSEP_CACHE_DIR (read when freqsep is imported) and an empty TMPDIR,
which must stay empty: there is no shared fallback folder.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = r"""
import json, os, sys, time
import numpy as np
from scipy import signal
go = os.environ.get("GO_FILE")
if go:  # import freqsep and compile together with the other process
    open(f"{go}.ready.{os.getpid()}", "w").close()
    while not os.path.exists(go):
        time.sleep(0.001)
from freqsep import blocks, graphs
x = np.random.default_rng(1).standard_normal(4000)
b, a = [0.2, 0.5, 0.2], [1.0, -1.1, 0.45]
g = graphs.Graph(fs=1000.0)
g.add("w", blocks.ArraySource(x))
g.add("H", blocks.IIR.from_tf(b, a))
g.add("y", blocks.Probe())
g.chain("w", "H", "y")
from freqsep.graphs.compiler import default_inline
before = g.compiled_in_cache(default_inline())
sim = g.compile()
y = sim.run(len(x))["y"]
ref = signal.lfilter(b, a, x)
print(json.dumps({
    "error": float(np.max(np.abs(y - ref)) / np.max(np.abs(ref))),
    "path": None if sim._compiled.path is None else str(sim._compiled.path),
    "digest": __import__("hashlib").sha256(np.ascontiguousarray(y).tobytes()).hexdigest(),
    "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR"),
    "compiled_before": before,
    "compiled_after": g.compiled_in_cache(default_inline()),
    "other_mode_after": g.compiled_in_cache(not default_inline()),
}))
"""


def _env(cache: Path | str, tmpdir: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "GO_FILE")}
    env.update(FREQSEP_CACHE_DIR=str(cache), TMPDIR=str(tmpdir), **extra)
    return env


def _start(env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", SCRIPT],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(proc: subprocess.Popen) -> tuple[dict, str]:
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert "Traceback" not in err, err
    res = json.loads(out.strip().splitlines()[-1])
    assert res["error"] < 1e-12
    return res, err


def _run(env: dict[str, str]) -> tuple[dict, str]:
    return _finish(_start(env))


def _lines(err: str, prefix: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith(prefix)]


@pytest.fixture
def tmpdir_empty(tmp_path: Path):
    d = tmp_path / "tmpdir"
    d.mkdir()
    yield d
    assert not any(d.iterdir()), f"something was written to TMPDIR: {list(d.iterdir())}"


def _world_writable(base: Path) -> Path:
    d = base / "shared"
    d.mkdir()
    d.chmod(0o777)
    return d


def _regular_file(base: Path) -> Path:
    f = base / "afile"
    f.write_text("not a folder\n")
    return f


def _symlink(base: Path) -> Path:
    (base / "real").mkdir(mode=0o700)
    (base / "link").symlink_to(base / "real")
    return base / "link"


def _other_owner(base: Path) -> Path:
    d = base / "theirs"
    d.mkdir(mode=0o700)
    os.chown(d, 65534, 65534)
    return d


def _read_only(base: Path) -> Path:
    d = base / "ro"
    d.mkdir(mode=0o500)
    return d


UNUSABLE = {
    "world-writable": (_world_writable, "writable by group or others"),
    "regular file": (_regular_file, "not a directory"),
    "symlink": (_symlink, "symbolic link"),
}
# Only root can give a folder to another uid, and root writes into a mode-0500 folder anyway:
# each user runs the case that applies to it.
if os.geteuid() == 0:
    UNUSABLE["other owner"] = (_other_owner, "owned by uid 65534")
else:
    UNUSABLE["read-only"] = (_read_only, "not writable")


@pytest.mark.parametrize("case", list(UNUSABLE))
def test_unusable_cache_folder_warns_once_and_compiles_in_memory(case, tmp_path, tmpdir_empty):
    make, reason = UNUSABLE[case]
    cache = make(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    res, err = _run(_env(cache, tmpdir_empty))
    warnings = _lines(err, "freqsep: warning:")
    assert len(warnings) == 1, err
    assert warnings[0].startswith(f"freqsep: warning: cache directory {cache} is not usable (")
    assert reason in warnings[0] and warnings[0].endswith("; compiling in memory")
    assert res["path"] is None  # in memory, no file
    assert res["numba_cache_dir"] is None  # Numba is not pointed at it either
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written there


def test_garbage_under_the_entry_name_is_rebuilt(tmp_path, tmpdir_empty):
    cache = tmp_path / "cache"
    first, err = _run(_env(cache, tmpdir_empty))
    assert not _lines(err, "freqsep:"), err
    entry = Path(first["path"])
    assert entry.parent == cache / "graphs" and entry.name.startswith("fsgraph_")
    good = entry.read_bytes()
    for bad in (b"def run_graph(:\n  garbage\x00", good[: len(good) // 2]):
        entry.write_bytes(bad)
        res, err = _run(_env(cache, tmpdir_empty))
        notice = f"freqsep: notice: rebuilt corrupted cache entry {entry}"
        assert _lines(err, "freqsep:") == [notice], err
        assert res["path"] == str(entry) and res["digest"] == first["digest"]
        assert entry.read_bytes() == good
    res, err = _run(_env(cache, tmpdir_empty))  # and the rebuilt entry is used as it is
    assert not _lines(err, "freqsep:"), err


def test_cache_folders_are_private(tmp_path, tmpdir_empty):
    cache = tmp_path / "new" / "cache"
    res, _ = _run(_env(cache, tmpdir_empty))
    for d in (tmp_path / "new", cache, cache / "graphs", cache / "numba"):
        assert d.stat().st_mode & 0o777 == 0o700, d
    # one Numba folder per version of the kernel sources (a cached kernel would otherwise keep
    # code compiled from an older version of a helper it calls from another module)
    numba_dir = Path(res["numba_cache_dir"])
    assert numba_dir.parent == cache / "numba" and len(numba_dir.name) == 16
    assert any((cache / "numba").iterdir())  # Numba cached there


def test_two_processes_compiling_into_one_empty_cache_agree(tmp_path, tmpdir_empty):
    cache = tmp_path / "cache"
    go = tmp_path / "go"
    procs = [_start(_env(cache, tmpdir_empty, GO_FILE=str(go))) for _ in range(2)]
    deadline = time.monotonic() + 60
    while len(list(tmp_path.glob("go.ready.*"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)  # both have imported NumPy and SciPy and wait for the go file
    go.touch()
    results = [_finish(p) for p in procs]
    (a, err_a), (b, err_b) = results
    assert not _lines(err_a + err_b, "freqsep:"), err_a + err_b
    assert a["digest"] == b["digest"] and a["path"] == b["path"]
    entry = Path(a["path"])
    names = sorted(p.name for p in (cache / "graphs").iterdir())  # no .tmp left behind
    assert names == sorted([entry.name, entry.stem + ".compiled"])
    third, _ = _run(_env(cache, tmpdir_empty))
    assert third["digest"] == a["digest"]
    # the marker says the loop is compiled (what `freqsep run` reads to choose a compile mode),
    # for this mode only
    assert not a["compiled_before"] and not b["compiled_before"]
    assert a["compiled_after"] and third["compiled_before"] and not third["other_mode_after"]


def test_no_shared_fixed_fallback_path_in_the_sources():
    folders = ["blocks", "graphs", "library", "freqsep", "benchmarks"]
    hits = [
        str(f.relative_to(ROOT))
        for folder in folders
        for f in (ROOT / folder).rglob("*.py")
        if "gettempdir" in f.read_text()
    ]
    assert not hits, hits
