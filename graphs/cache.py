"""The per-user compile cache: generated graph modules on disk, and the folder Numba caches in.

Folder: ``$FREQSEP_CACHE_DIR``, else ``$XDG_CACHE_HOME/freqsep``, else ``~/.cache/freqsep``, with
``graphs/`` (the generated modules) and ``numba/`` (``NUMBA_CACHE_DIR``, which the ``freqsep``
package sets at import). Missing folders are created with mode 0700. The folder is used only if
it and both subfolders are real directories (not symlinks), owned by the current user, not
writable by group or others, and writable: the cache holds code that is imported and run, so a
folder someone else can write into is never used. Otherwise one warning line goes to stderr
(once per process) and graphs compile in memory, with no file anywhere; there is no shared
fallback folder.

An entry is ``graphs/fsgraph_<h>.py``, ``<h>`` the start of the SHA-256 of the file's content.
The content ends with a comment naming the Numba version and a digest of the kernels' package
sources, so a change of either gives a new entry. Entries are written atomically (a temporary
file in the same folder, then :func:`os.replace`), so processes compiling the same graph at the
same time only ever see no file or the whole one. On load the hash is recomputed and the checked
bytes are what is executed; an entry with a wrong hash, or one that is unreadable or fails to
compile or import, is reported in one line, deleted and rebuilt.

This module uses only the standard library: ``freqsep/__init__.py`` loads it before Numba is
imported (Numba reads ``NUMBA_CACHE_DIR`` when it is imported and kernels are decorated).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import stat
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from types import CodeType, ModuleType

SUBFOLDERS = ("graphs", "numba")
_HASH_CHARS = 20
_lock = threading.Lock()
_verdicts: dict[str, str | None] = {}  # root -> why it is not usable (None: usable)
_warned = False


def cache_root() -> Path:
    """The configured cache folder (whether or not it is usable)."""
    root = os.environ.get("FREQSEP_CACHE_DIR")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "freqsep")
    return Path(os.path.abspath(root))


def usable_root() -> Path | None:
    """The cache folder if it is safe to use (created if missing), else ``None``.

    Checked once per process and folder; an unusable folder is reported once on stderr.
    """
    root = cache_root()
    with _lock:
        if str(root) not in _verdicts:
            reason = None
            for path in (root, *(root / s for s in SUBFOLDERS)):
                reason = _problem(path)
                if reason:
                    _refuse(path, reason)
                    break
            _verdicts[str(root)] = reason
        return None if _verdicts[str(root)] else root


def cache_dir() -> Path | None:
    """Folder of the generated graph modules, or ``None`` (compile in memory)."""
    root = usable_root()
    return None if root is None else root / "graphs"


def numba_cache_dir() -> Path | None:
    """Folder for Numba's cache (``NUMBA_CACHE_DIR``), or ``None``: leave Numba its default.

    One folder per version of the kernel sources (:func:`kernel_sources_digest`): Numba checks
    a cached function against its own file only, so a kernel that calls a helper from another
    module would otherwise keep machine code compiled from the helper's old source.
    """
    root = usable_root()
    return None if root is None else root / "numba" / kernel_sources_digest()[:16]


def kernel_sources_digest() -> str:
    """SHA-256 of every module of the packages kernels come from (blocks, graphs, library)."""
    h = hashlib.sha256()
    package = __name__.rsplit(".", 2)[0]
    for sub in ("blocks", "graphs", "library"):
        try:
            spec = importlib.util.find_spec(f"{package}.{sub}")
        except (ImportError, ValueError):
            spec = None
        for folder in getattr(spec, "submodule_search_locations", None) or ():
            for f in sorted(Path(folder).rglob("*.py")):
                h.update(f.relative_to(folder).as_posix().encode())
                h.update(f.read_bytes())
    return h.hexdigest()


def load_graph_module(text: Callable[[bool], str]) -> tuple[ModuleType, Path | None]:
    """The module of ``text(on_disk)``: from the cache folder, else compiled in memory.

    ``text(True)`` is the source for a cached module (Numba ``cache=True``), ``text(False)``
    the same for a module without a file (``cache=False``).
    """
    folder = cache_dir()
    if folder is not None:
        try:
            return _load_entry(folder, entry_source(text(True)))
        except OSError as exc:  # e.g. the disk is full: the folder is not usable after all
            with _lock:
                _verdicts[str(cache_root())] = str(exc)
                _refuse(folder, exc.strerror or str(exc))
    return module_in_memory(text(False)), None


def module_in_memory(source: str, name: str = "fsgraph_nocache") -> ModuleType:
    """Execute ``source`` into a new module that has no file (Numba cannot cache it)."""
    module = ModuleType(name)
    code = compile(source, "<freqsep-graph>", "exec", dont_inherit=True)
    exec(code, module.__dict__)  # noqa: S102
    return module


def entry_source(source: str) -> str:
    """``source`` with the trailing comment that ties it to Numba and the kernel sources.

    Kernels inline helpers from other modules of their packages: every module of the kernels'
    packages is hashed, so that a change anywhere there gives the graph a new cache entry.
    """
    h = hashlib.sha256()
    folders = set()
    for line in source.splitlines():
        if "import_module(" in line and "getattr" in line:
            name = line.split("import_module(")[1].split(")")[0].strip("'\"")
            f = getattr(sys.modules.get(name), "__file__", None)
            if f:
                folders.add(Path(f).parent)
    for folder in sorted(folders):
        for f in sorted(folder.glob("*.py")):
            h.update(f.name.encode())
            h.update(f.read_bytes())
    numba = sys.modules.get("numba")
    version = getattr(numba, "__version__", "?")
    return source + f"\n# freqsep graph cache entry: numba {version}, kernels {h.hexdigest()}\n"


COMPILED_SUFFIX = ".compiled"
"""An entry ``fsgraph_<hash>.py`` whose loop has run once (Numba compiled it into its cache)
has an empty ``fsgraph_<hash>.compiled`` beside it: a hint for callers choosing a compile mode,
never read as code."""


def entry_compiled(text: Callable[[bool], str]) -> bool:
    """True when the entry of ``text(True)`` is in the cache folder and its loop has run."""
    folder = cache_dir()
    if folder is None:
        return False
    name = entry_name(entry_source(text(True)))
    return (folder / f"{name}{COMPILED_SUFFIX}").is_file()


def mark_compiled(path: Path | None) -> None:
    """Record that the loop of the entry at ``path`` has run (see :data:`COMPILED_SUFFIX`)."""
    if path is None:
        return
    marker = path.with_suffix(COMPILED_SUFFIX)
    if not marker.exists():
        with contextlib.suppress(OSError):  # only a hint: a read-only folder loses nothing
            _write_atomic(marker, b"")


def entry_name(content: str | bytes) -> str:
    """Module name (and file stem) of the entry with this content."""
    data = content.encode() if isinstance(content, str) else content
    return "fsgraph_" + hashlib.sha256(data).hexdigest()[:_HASH_CHARS]


# -- internals -------------------------------------------------------------------------------
def _problem(path: Path) -> str | None:
    """Why ``path`` may not hold the cache (creating it, mode 0700, if missing), or ``None``."""
    try:
        _make_dirs(path)
        st = os.lstat(path)
    except OSError as exc:
        return f"cannot create it: {exc.strerror or exc}"
    if stat.S_ISLNK(st.st_mode):
        return "it is a symbolic link"
    if not stat.S_ISDIR(st.st_mode):
        return "it is not a directory"
    if hasattr(os, "geteuid"):  # POSIX ownership and permission bits
        if st.st_uid != os.geteuid():
            return f"owned by uid {st.st_uid}, not by this user (uid {os.geteuid()})"
        if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            return f"writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    try:
        fd, probe = tempfile.mkstemp(dir=path, prefix=".probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        return f"not writable: {exc.strerror or exc}"
    return None


def _make_dirs(path: Path) -> None:
    missing = []
    p = path
    while not os.path.lexists(p) and p != p.parent:
        missing.append(p)
        p = p.parent
    for p in reversed(missing):
        with contextlib.suppress(FileExistsError):  # another process made it: checked after
            os.mkdir(p, 0o700)


def _refuse(path: Path, reason: str) -> None:
    global _warned
    if not _warned:
        _warned = True
        print(
            f"freqsep: warning: cache directory {path} is not usable ({reason}); "
            "compiling in memory",
            file=sys.stderr,
        )


def _load_entry(folder: Path, content: str) -> tuple[ModuleType, Path]:
    name = entry_name(content)
    path = folder / f"{name}.py"
    if name in sys.modules:
        return sys.modules[name], path
    for attempt in range(2):
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            _write_atomic(path, content.encode())
            data = content.encode()
        except OSError:  # unreadable (or a folder): rebuilt below
            data = b""
        if entry_name(data) == name:  # the bytes are what their name says
            try:
                code = compile(data, str(path), "exec", dont_inherit=True)
            except (SyntaxError, ValueError):
                code = None
            if code is not None:
                try:
                    return _exec_entry(name, path, code), path
                except ImportError:
                    if attempt:
                        raise
        _rebuild(path)
    raise OSError(f"{path} was corrupted again right after it was rebuilt")


def _rebuild(path: Path) -> None:
    print(f"freqsep: notice: rebuilt corrupted cache entry {path}", file=sys.stderr)
    try:
        path.unlink()
    except FileNotFoundError:
        pass
    except IsADirectoryError:
        raise OSError(f"{path} is a directory") from None


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _exec_entry(name: str, path: Path, code: CodeType) -> ModuleType:
    """Execute ``code``, compiled from the checked bytes of ``path``, as module ``name``.

    ``path`` is the functions' source file (Numba's cache is keyed by it and its content); it is
    not read again, and no ``.pyc`` is written.
    """
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        exec(code, module.__dict__)  # noqa: S102
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module
