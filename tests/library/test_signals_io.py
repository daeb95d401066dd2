"""Signal files: freqsep.library.signals_io (reading .npz/.npy/.mat/.csv, writing .npz)."""

from __future__ import annotations

import tracemalloc
import zipfile

import numpy as np
import pytest

from freqsep.library import signals_io as sio
from freqsep.library.signals_io import NpzWriter, SignalsIOError, open_array, open_record

FS = 41_760.0


def _signals(n=5000, seed=0):
    rng = np.random.default_rng(seed)
    return {"a": rng.standard_normal(n), "d": rng.standard_normal(n), "vib": rng.standard_normal(n)}


def test_stored_npz_members_are_memory_maps_with_the_exact_numbers(tmp_path):
    x = _signals()
    path = tmp_path / "rec.npz"
    np.savez(path, fs=FS, **x)
    rec = open_record(path)
    assert rec.fs == FS and rec.length == 5000 and set(rec.arrays) == {"a", "d", "vib"}
    for name, v in x.items():
        assert isinstance(rec.arrays[name], np.memmap)
        assert np.array_equal(np.asarray(rec.arrays[name]).view(np.uint64), v.view(np.uint64))


def test_compressed_npz_members_stream_forward_and_rewind(tmp_path):
    x = _signals(20_000)
    path = tmp_path / "rec.npz"
    np.savez_compressed(path, **x)
    a = open_record(path).arrays["a"]
    assert not isinstance(a, np.ndarray) and len(a) == 20_000
    parts = [sio.read_chunk(a, k, 3000) for k in range(0, 20_000, 3000)]
    assert np.array_equal(np.concatenate(parts), x["a"])
    assert np.array_equal(sio.read_chunk(a, 100, 7), x["a"][100:107])  # back: reopens
    assert np.array_equal(sio.read_chunk(a, 19_990, 10), x["a"][-10:])  # forward: skips
    assert np.array_equal(np.asarray(a), x["a"])


def test_npy_pair_mat_and_csv_records(tmp_path):
    x = _signals(1000)
    np.save(tmp_path / "acc.npy", x["a"].astype(np.float32))
    np.save(tmp_path / "pes.npy", x["d"])
    rec = open_record(paths={"a": tmp_path / "acc.npy", "d": tmp_path / "pes.npy"}, fs=FS)
    assert rec.fs == FS and isinstance(rec.arrays["a"], np.memmap)
    assert np.array_equal(sio.read_chunk(rec.arrays["a"], 0, 1000), x["a"].astype(np.float32))

    from matio import save_to_mat

    save_to_mat(
        str(tmp_path / "r.mat"), {"Acc": x["a"][None, :], "Dist": x["d"][:, None], "Fs": FS}
    )
    rec = open_record(tmp_path / "r.mat", names={"a": "Acc", "d": "Dist"}, fs="Fs")
    assert rec.fs == FS
    assert np.array_equal(np.asarray(rec.arrays["a"]), x["a"])
    assert np.array_equal(np.asarray(rec.arrays["d"]), x["d"])

    np.savetxt(tmp_path / "h.csv", np.c_[x["a"], x["d"]], delimiter=",", header="acc,pes",
               comments="")  # fmt: skip
    rec = open_record(tmp_path / "h.csv", names={"a": "acc", "d": "pes"})
    assert rec.fs is None and np.allclose(rec.arrays["d"], x["d"], rtol=1e-15)
    np.savetxt(tmp_path / "n.csv", np.c_[x["a"], x["d"]], delimiter=";")
    rec = open_record(tmp_path / "n.csv", names={"a": 0, "d": 1})
    assert np.allclose(rec.arrays["a"], x["a"], rtol=1e-15)


def test_errors_name_the_file_and_the_array(tmp_path):
    x = _signals(100)
    path = tmp_path / "rec.npz"
    np.savez(path, a=x["a"], d=x["d"][:99], fs=FS)
    with pytest.raises(SignalsIOError, match=r"rec.npz: array 'd'.* 99 samples .*'a'.* 100"):
        open_record(path)
    np.savez(path, a=x["a"], pes=x["d"])
    with pytest.raises(
        SignalsIOError, match=r"rec.npz: no array 'd' \(signal 'd'\); it holds: a, pes"
    ):
        open_record(path)
    with pytest.raises(SignalsIOError, match=r"holds fs = 41760 Hz but fs = 40000 Hz"):
        np.savez(path, a=x["a"], d=x["d"], fs=FS)
        open_record(path, fs=40_000.0)
    np.savez(path, a=np.ones((10, 10)), d=np.ones(10))
    with pytest.raises(
        SignalsIOError, match=r"array 'a': must be a 1-D record, got shape \(10, 10\)"
    ):
        open_record(path)
    np.savez(path, a=np.array(["x"] * 10), d=np.ones(10))
    with pytest.raises(SignalsIOError, match="must hold real numbers"):
        open_record(path)
    with pytest.raises(SignalsIOError, match="missing.npz: file not found"):
        open_record(tmp_path / "missing.npz")
    (tmp_path / "bad.txt").write_text("1,2\n")
    with pytest.raises(SignalsIOError, match=r"unknown signal file type '.txt'"):
        open_array(tmp_path / "bad.txt")
    (tmp_path / "broken.npz").write_bytes(b"not a zip")
    with pytest.raises(SignalsIOError, match="broken.npz: not a readable .npz"):
        open_record(tmp_path / "broken.npz")


def test_npz_writer_streams_and_the_result_memory_maps(tmp_path):
    n = 10_000
    x = np.random.default_rng(1).standard_normal(n)
    path = tmp_path / "out" / "signals.npz"
    w = NpzWriter(path, {"a": n, "e": n})
    for k in range(0, n, 3333):
        w.write("a", x[k : k + 3333])
        w.write("e", -x[k : k + 3333])
    w.scalar("fs", FS)
    w.scalar("eval_start", np.int64(123))
    assert w.close() == path
    assert [p.name for p in path.parent.iterdir()] == ["signals.npz"]  # parts removed
    with zipfile.ZipFile(path) as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_STORED}
    z = np.load(path)
    assert np.array_equal(z["a"], x) and np.array_equal(z["e"], -x)
    assert float(z["fs"]) == FS and int(z["eval_start"]) == 123
    assert isinstance(sio.open_arrays(path)["a"], np.memmap)
    w = NpzWriter(path, {"a": n})
    w.write("a", x[:10])
    with pytest.raises(SignalsIOError, match="'a' got 10 of its 10000 samples"):
        w.close()
    assert [p.name for p in path.parent.iterdir()] == ["signals.npz"]


def test_reading_a_long_record_keeps_memory_flat(tmp_path):
    """4e6 samples (32 MB per array), read in 65,536-sample chunks: peak traced memory of a few
    chunks, not of the record."""
    n, chunk = 4_000_000, 65_536
    path = tmp_path / "long.npz"
    with NpzWriter(path, {"a": n, "d": n}) as w:
        rng = np.random.default_rng(2)
        for k in range(0, n, 1 << 20):
            m = min(1 << 20, n - k)
            w.write("a", rng.standard_normal(m))
            w.write("d", rng.standard_normal(m))
        w.close()
    for compress in (False, True):
        if compress:
            z = np.load(path)
            np.savez_compressed(path, a=z["a"], d=z["d"])
            del z
        rec = open_record(path)
        tracemalloc.start()
        total = 0.0
        for k in range(0, n, chunk):
            total += float(sio.read_chunk(rec.arrays["d"], k, chunk).sum())
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert np.isfinite(total)
        assert peak < 8 * chunk * 8, (compress, peak)  # < 4 MB for a 32 MB array
