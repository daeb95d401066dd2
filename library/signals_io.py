"""Signals from files and to files, with memory flat in the record's length where the format
allows it.

Reading (:func:`open_record`, :func:`open_array`, :func:`open_arrays`):

==========  ==============================================================================
format      how
==========  ==============================================================================
``.npz``    one array per member. Members stored uncompressed (:func:`numpy.savez`) are
            memory-mapped in place (no copy, nothing read until used); compressed members
            (:func:`numpy.savez_compressed`) are decompressed chunk by chunk as they are read
            in order (memory flat either way). A member ``fs`` (a scalar) is the sample rate.
``.npy``    one array, memory-mapped (``numpy.load(mmap_mode="r")``).
``.mat``    MATLAB 5 or 7.3, read with the ``mat-io`` package (``matio.load_from_mat``);
            variables are read whole (only the named ones).
``.csv``    columns named by the header line (or numbered from 0 without one); read whole.
==========  ==============================================================================

A record is 1-D: ``(n,)``, or ``(1, n)`` / ``(n, 1)`` as MATLAB stores vectors; any real dtype
(converted to float64 chunk by chunk when read, so float64 data is used bit for bit).
Every error is a :class:`SignalsIOError` naming the file and the array.

Writing (:class:`NpzWriter`): arrays of known length written chunk by chunk into ``.npy``
files (header first, then raw little-endian float64), zipped (stored, not compressed) into one
``.npz`` at :meth:`NpzWriter.close`; memory O(chunk) however long the arrays, and the result
memory-maps again with :func:`open_arrays`.
"""

from __future__ import annotations

import csv
import io
import math
import os
import shutil
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib import format as npy_format

__all__ = [
    "SignalsIOError",
    "SignalRecord",
    "open_arrays",
    "open_array",
    "open_record",
    "record_from_arrays",
    "read_chunk",
    "NpzWriter",
    "SUFFIXES",
]

SUFFIXES = (".npz", ".npy", ".mat", ".csv")
"""File formats :func:`open_record` reads."""


class SignalsIOError(ValueError):
    """A signal file cannot be read as asked; the message names the file and the array."""


# ------------------------------------------------------------------ arrays inside files


def _read_header(f, version: tuple[int, int]):
    """``(shape, fortran_order, dtype)`` of an ``.npy`` header after its magic string."""
    if version == (1, 0):
        return npy_format.read_array_header_1_0(f)
    return npy_format.read_array_header_2_0(f)


class _ZipMemberArray:
    """A 1-D array stored compressed in a ``.npz``, read chunk by chunk in order.

    Supports ``len``, ``shape``, ``dtype`` and slicing with step 1 (``x[k0:k1]``). Reading
    forwards streams; a slice before the current position reopens the member and skips to it.
    ``numpy.asarray`` reads the whole member.
    """

    def __init__(self, path: Path, member: str, shape: tuple[int, ...], dtype, fortran: bool):
        self.path, self.member = path, member
        self.shape = (int(np.prod(shape)),)
        self.dtype = np.dtype(dtype)
        self._stream = None
        self._pos = 0

    def __len__(self) -> int:
        return self.shape[0]

    @property
    def ndim(self) -> int:
        return 1

    def _open(self) -> None:
        self.close()
        zf = zipfile.ZipFile(self.path)
        stream = zf.open(self.member)
        version = npy_format.read_magic(stream)
        _read_header(stream, version)  # skip to the data
        self._zip, self._stream, self._pos = zf, stream, 0

    def close(self) -> None:
        if self._stream is not None:
            self._stream.close()
            self._zip.close()
            self._stream = None

    def _skip(self, count: int) -> None:
        item = self.dtype.itemsize
        while count > 0:
            got = self._stream.read(min(count, 1 << 16) * item)
            if not got:
                break
            count -= len(got) // item
            self._pos += len(got) // item

    def __getitem__(self, key):
        if not isinstance(key, slice):
            raise TypeError("a compressed .npz member is read by slices x[k0:k1]")
        start, stop, step = key.indices(len(self))
        if step != 1:
            raise TypeError("a compressed .npz member is read by slices with step 1")
        stop = max(stop, start)
        if self._stream is None or start < self._pos:
            self._open()
        self._skip(start - self._pos)
        count = stop - start
        raw = self._stream.read(count * self.dtype.itemsize)
        if len(raw) != count * self.dtype.itemsize:
            raise SignalsIOError(f"{self.path}: member {self.member!r} is truncated")
        self._pos += count
        return np.frombuffer(raw, dtype=self.dtype)

    def __array__(self, dtype=None, copy=None):
        out = self[0 : len(self)]
        return out if dtype is None else out.astype(dtype)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass


def _npz_members(path: Path) -> dict[str, Any]:
    """Every ``.npy`` member of a ``.npz``: memory maps (stored) or streamed readers."""
    out: dict[str, Any] = {}
    try:
        zf = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise SignalsIOError(f"{path}: not a readable .npz archive ({exc})") from None
    with zf, open(path, "rb") as f:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            key = info.filename[:-4]
            if info.compress_type == zipfile.ZIP_STORED and not info.flag_bits & 0x1:
                f.seek(info.header_offset)
                local = f.read(30)
                if local[:4] != b"PK\x03\x04":
                    raise SignalsIOError(f"{path}: member {key!r}: bad zip local header")
                skip = int.from_bytes(local[26:28], "little") + int.from_bytes(
                    local[28:30], "little"
                )
                f.seek(info.header_offset + 30 + skip)
                try:
                    version = npy_format.read_magic(f)
                    shape, fortran, dtype = _read_header(f, version)
                except ValueError as exc:
                    raise SignalsIOError(f"{path}: member {key!r}: {exc}") from None
                if dtype.hasobject:
                    raise SignalsIOError(f"{path}: array {key!r} holds Python objects")
                offset = f.tell()
                if math.prod(shape) == 0 or len(shape) == 0:
                    out[key] = np.load(io.BytesIO(zf.read(info)), allow_pickle=False)
                else:
                    out[key] = np.memmap(
                        path,
                        dtype=dtype,
                        mode="r",
                        offset=offset,
                        shape=shape,
                        order="F" if fortran else "C",
                    )
            else:
                with zf.open(info) as stream:
                    try:
                        version = npy_format.read_magic(stream)
                        shape, fortran, dtype = _read_header(stream, version)
                    except ValueError as exc:
                        raise SignalsIOError(f"{path}: member {key!r}: {exc}") from None
                if dtype.hasobject:
                    raise SignalsIOError(f"{path}: array {key!r} holds Python objects")
                if len(shape) == 0 or sum(s > 1 for s in shape) > 1:
                    out[key] = np.load(io.BytesIO(zf.read(info)), allow_pickle=False)
                else:
                    out[key] = _ZipMemberArray(path, info.filename, shape, dtype, fortran)
    return out


def _mat_variables(path: Path, names: Sequence[str] | None) -> dict[str, Any]:
    try:
        from matio import load_from_mat, whosmat
    except ImportError:  # pragma: no cover - a dependency of freqsep
        raise SignalsIOError(
            f"{path}: reading .mat files needs the 'mat-io' package (pip install mat-io)"
        ) from None
    try:
        present = set(whosmat(str(path)))
        wanted = None if names is None else [n for n in names if n in present]
        data = load_from_mat(str(path), variable_names=wanted)
    except Exception as exc:  # mat-io raises many kinds on a malformed file
        raise SignalsIOError(f"{path}: not a readable MAT-file ({exc})") from None
    return {k: v for k, v in data.items() if not k.startswith("__")}


def _csv_columns(path: Path) -> dict[str, np.ndarray]:
    try:
        with open(path, newline="") as f:
            head = f.readline()
            sample = head + f.readline()
    except (OSError, UnicodeDecodeError) as exc:
        raise SignalsIOError(f"{path}: cannot read ({exc})") from None
    try:
        delimiter = csv.Sniffer().sniff(sample, delimiters=",;\t ").delimiter
    except csv.Error:
        delimiter = ","
    cells = [c.strip() for c in next(csv.reader([head], delimiter=delimiter))]

    def number(c: str) -> bool:
        try:
            float(c)
        except ValueError:
            return False
        return True

    header = not all(number(c) for c in cells if c)
    names = cells if header else [str(i) for i in range(len(cells))]
    try:
        data = np.loadtxt(
            path, delimiter=delimiter, skiprows=1 if header else 0, ndmin=2, dtype=np.float64
        )
    except ValueError as exc:
        raise SignalsIOError(f"{path}: not a table of numbers ({exc})") from None
    if data.shape[1] != len(names):
        raise SignalsIOError(
            f"{path}: the header names {len(names)} columns, the rows hold {data.shape[1]}"
        )
    out = {name: np.ascontiguousarray(data[:, j]) for j, name in enumerate(names)}
    if header:
        out.update({str(j): out[name] for j, name in enumerate(names)})
    return out


def open_arrays(path: str | Path, names: Sequence[str] | None = None) -> dict[str, Any]:
    """Every array of a signal file by name (``.npz``: memory maps or streamed readers).

    ``.npy``: one array under the name ``"data"``. ``.mat``: only ``names`` when given.
    ``.csv``: one column per header name (and per column number as a string).
    """
    path = Path(path)
    if not path.is_file():
        raise SignalsIOError(f"{path}: file not found")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return _npz_members(path)
    if suffix == ".npy":
        try:
            return {"data": np.load(path, mmap_mode="r", allow_pickle=False)}
        except (OSError, ValueError) as exc:
            raise SignalsIOError(f"{path}: not a readable .npy file ({exc})") from None
    if suffix == ".mat":
        return _mat_variables(path, names)
    if suffix == ".csv":
        return _csv_columns(path)
    raise SignalsIOError(
        f"{path}: unknown signal file type {suffix!r}; use one of {', '.join(SUFFIXES)}"
    )


def _vector(x: Any, where: str) -> Any:
    """``x`` as a 1-D real array-like (memory maps stay memory maps)."""
    if isinstance(x, _ZipMemberArray):
        if not (np.issubdtype(x.dtype, np.integer) or np.issubdtype(x.dtype, np.floating)):
            raise SignalsIOError(f"{where}: must hold real numbers, got dtype {x.dtype}")
        return x
    if not isinstance(x, np.ndarray):
        try:
            x = np.asarray(x)
        except (TypeError, ValueError) as exc:
            raise SignalsIOError(f"{where}: not an array ({exc})") from None
    if x.dtype == bool or not (
        np.issubdtype(x.dtype, np.integer) or np.issubdtype(x.dtype, np.floating)
    ):
        raise SignalsIOError(f"{where}: must hold real numbers, got dtype {x.dtype}")
    if x.ndim == 1:
        return x
    if x.ndim >= 2 and sum(s > 1 for s in x.shape) <= 1 and x.size > 0:
        return x.reshape(-1)  # a row or column vector: one order of its elements
    raise SignalsIOError(f"{where}: must be a 1-D record, got shape {tuple(x.shape)}")


def _scalar(x: Any, where: str) -> float:
    arr = np.asarray(x)
    if arr.size != 1 or arr.dtype == bool or not np.issubdtype(arr.dtype, np.number):
        raise SignalsIOError(f"{where}: must be one number (the sample rate in Hz), got {x!r:.60}")
    v = float(arr.reshape(-1)[0])
    if not (math.isfinite(v) and v > 0):
        raise SignalsIOError(f"{where}: must be a sample rate > 0 Hz, got {v!r}")
    return v


def open_array(path: str | Path, name: str | int | None = None) -> Any:
    """One 1-D array of a file: ``.npy`` (memory-mapped), or ``name`` of a ``.npz``,
    ``.mat`` or ``.csv`` (a file holding exactly one array needs no name)."""
    path = Path(path)
    arrays = open_arrays(path, None if name is None else [str(name)])
    if name is None:
        if len(arrays) != 1 and path.suffix.lower() != ".csv":
            raise SignalsIOError(
                f"{path}: holds {len(arrays)} arrays ({', '.join(sorted(arrays))}); name one"
            )
        if path.suffix.lower() == ".csv" and len({id(v) for v in arrays.values()}) != 1:
            raise SignalsIOError(f"{path}: holds several columns; name one")
        key = next(iter(arrays))
    else:
        key = str(name)
        if key not in arrays:
            raise SignalsIOError(
                f"{path}: no array {key!r}; it holds: {', '.join(sorted(arrays)) or 'nothing'}"
            )
    return _vector(arrays[key], f"{path}: array {key!r}")


def read_chunk(x: Any, k0: int, m: int) -> np.ndarray:
    """Samples ``k0 .. k0+m-1`` of a 1-D array-like as a new float64 array."""
    return np.array(x[k0 : k0 + m], dtype=np.float64)


# ------------------------------------------------------------------ records


@dataclass
class SignalRecord:
    """Named 1-D arrays of one length (memory maps where possible), their sample rate (``None``
    if the source gives none) and where they came from (for messages)."""

    arrays: dict[str, Any]
    fs: float | None
    source: str
    origins: dict[str, str] = field(default_factory=dict)

    @property
    def length(self) -> int:
        return len(next(iter(self.arrays.values())))

    def where(self, name: str) -> str:
        return self.origins.get(name, f"{self.source}: array {name!r}")


def _check_lengths(rec: SignalRecord) -> None:
    lengths = {name: len(x) for name, x in rec.arrays.items()}
    first = next(iter(lengths))
    for name, n in lengths.items():
        if n != lengths[first]:
            raise SignalsIOError(
                f"{rec.where(name)} holds {n} samples but {rec.where(first)} holds "
                f"{lengths[first]}: every array of a record needs the same length"
            )
    if lengths[first] < 2:
        raise SignalsIOError(f"{rec.where(first)}: a record needs at least 2 samples")


def open_record(
    path: str | Path | None = None,
    *,
    paths: Mapping[str, str | Path] | None = None,
    names: Mapping[str, str | int] | None = None,
    fs: float | str | None = None,
    required: Sequence[str] = ("a", "d"),
    optional: Sequence[str] = ("vib", "rro", "nrro"),
) -> SignalRecord:
    """Open a record of signals, from one file or one file per signal.

    ``path``: a ``.npz``, ``.mat`` or ``.csv`` holding the signals; ``names`` maps a signal
    (``"a"``, ``"d"``, ...) to its array, variable or column name in it (default: the signal's
    own name). ``paths``: one file per signal (``.npy``, or a file with one array, or with
    ``names`` naming it), e.g. ``{"a": "acc.npy", "d": "pes.npy"}``; given with ``path``, they
    replace its arrays. ``fs``: the sample rate in Hz, or the name of the scalar holding it in
    ``path`` (default: ``"fs"`` if present). ``required`` signals must be there; ``optional``
    ones are taken when present. All arrays must have one length.
    """
    names = dict(names or {})
    arrays: dict[str, Any] = {}
    origins: dict[str, str] = {}
    rate: float | None = None
    if path is None and not paths:
        raise SignalsIOError("give a signal file (path) or one file per signal (a_path, d_path)")
    source = str(path) if path is not None else ", ".join(str(p) for p in (paths or {}).values())
    if path is not None:
        path = Path(path)
        wanted = [str(names.get(s, s)) for s in (*required, *optional)]
        fs_name = fs if isinstance(fs, str) else "fs"
        content = open_arrays(path, [*wanted, fs_name])
        for s in (*required, *optional):
            if paths and s in paths:
                continue
            key = str(names.get(s, s))
            if key in content:
                arrays[s] = _vector(content[key], f"{path}: array {key!r}")
                origins[s] = f"{path}: array {key!r}"
            elif s in required:
                raise SignalsIOError(
                    f"{path}: no array {key!r} (signal {s!r}); it holds: "
                    f"{', '.join(sorted(content)) or 'nothing'}"
                    + ("" if s in names else f' (name it with {s} = "...")')
                )
            elif s in names:
                raise SignalsIOError(f"{path}: no array {key!r} (signal {s!r})")
        if fs_name in content:
            rate = _scalar(content[fs_name], f"{path}: {fs_name!r}")
        elif isinstance(fs, str):
            raise SignalsIOError(f"{path}: no sample-rate scalar {fs!r}")
    if path is None and isinstance(fs, str):
        raise SignalsIOError(
            f"{source}: fs = {fs!r} names a scalar in a signal file, but no path is given; "
            "give the sample rate as a number"
        )
    for s, p in (paths or {}).items():
        if s not in (*required, *optional):
            raise SignalsIOError(
                f"{p}: unknown signal {s!r}; signals are {', '.join((*required, *optional))}"
            )
        key = names.get(s)
        arrays[s] = open_array(p, key)
        origins[s] = f"{p}" if key is None else f"{p}: array {key!r}"
    for s in required:
        if s not in arrays:
            raise SignalsIOError(f"{source}: signal {s!r} is missing (give {s}_path or a file)")
    if fs is not None and not isinstance(fs, str):
        given = _scalar(fs, f"{source}: fs")
        if rate is not None and abs(rate - given) > 1e-9 * given:
            raise SignalsIOError(f"{source}: holds fs = {rate:g} Hz but fs = {given:g} Hz is given")
        rate = given
    rec = SignalRecord({s: arrays[s] for s in (*required, *optional) if s in arrays}, rate, source)
    rec.origins = origins
    _check_lengths(rec)
    return rec


def record_from_arrays(
    signals: Mapping[str, Any], *, fs: float | None = None, source: str = "signals"
) -> SignalRecord:
    """A :class:`SignalRecord` of in-memory arrays (or array-likes) ``{"a": ..., "d": ...}``."""
    arrays = {name: _vector(x, f"{source}: {name!r}") for name, x in signals.items()}
    rec = SignalRecord(arrays, None if fs is None else _scalar(fs, f"{source}: fs"), source)
    _check_lengths(rec)
    return rec


# ------------------------------------------------------------------ writing


class NpzWriter:
    """Write float64 arrays of known lengths chunk by chunk into one ``.npz`` (memory flat).

    ``NpzWriter(path, {"a": n, "e": n})``; ``write(name, chunk)`` appends to an array;
    ``scalar(name, value)`` stores a 0-d array; ``close()`` checks every array is complete and
    zips the parts (stored) into ``path`` atomically; ``abort()`` removes the parts. The parts
    live in a temporary folder beside ``path`` until then. Usable as a context manager (an
    exception aborts).
    """

    def __init__(self, path: str | Path, lengths: Mapping[str, int]) -> None:
        self.path = Path(path)
        if self.path.suffix != ".npz":
            raise SignalsIOError(f"{self.path}: the signals file must end in .npz")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._dir = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        self._lengths = {k: int(v) for k, v in lengths.items()}
        self._written = dict.fromkeys(self._lengths, 0)
        self._files = {}
        self._scalars: dict[str, np.ndarray] = {}
        try:
            for name, n in self._lengths.items():
                f = open(self._dir / f"{name}.npy", "wb")  # noqa: SIM115 - closed in close()
                header = {"descr": "<f8", "fortran_order": False, "shape": (n,)}
                npy_format.write_array_header_1_0(f, header)
                self._files[name] = f
        except BaseException:
            self.abort()
            raise

    def write(self, name: str, chunk: Any) -> None:
        x = np.ascontiguousarray(chunk, dtype="<f8").reshape(-1)
        if self._written[name] + x.size > self._lengths[name]:
            raise SignalsIOError(
                f"{self.path}: more than {self._lengths[name]} samples written to {name!r}"
            )
        self._files[name].write(x.tobytes())
        self._written[name] += x.size

    def scalar(self, name: str, value: Any) -> None:
        self._scalars[name] = np.asarray(value)

    def close(self) -> Path:
        for name, n in self._lengths.items():
            if self._written[name] != n:
                self.abort()
                raise SignalsIOError(
                    f"{self.path}: {name!r} got {self._written[name]} of its {n} samples"
                )
        for f in self._files.values():
            f.close()
        tmp = self._dir / "signals.npz"
        try:
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
                for name in self._lengths:
                    zf.write(self._dir / f"{name}.npy", arcname=f"{name}.npy")
                for name, value in self._scalars.items():
                    buf = io.BytesIO()
                    np.save(buf, value, allow_pickle=False)
                    zf.writestr(f"{name}.npy", buf.getvalue())
            os.replace(tmp, self.path)
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        for f in self._files.values():
            f.close()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> NpzWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()
