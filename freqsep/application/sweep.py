"""``freqsep sweep``: many FREQ_SEPA runs over a grid of config keys, on Dask.

A sweep file (TOML)::

    base = "builtin"              # or a config path, relative to the sweep file
    figures = false               # per-point figures (default false)
    [set]                         # keys fixed for every point (optional)
    samples = 400000
    [grid]                        # every combination of these values
    "models.case" = [1, 2, 3]
    seed = [0, 1, 2]
    [zip]                         # keys that vary together (equal lengths; optional)
    "vibration.peaks_hz" = [[2000.0], [7000.0]]
    "vibration.peaks_q" = [[20.0], [20.0]]

The points are the product of the grid's values with the zip's rows. Each point is one
:func:`freqsep.run` of the base config with the point's keys set: a task carries only the
config's path and keys (plain data), the worker builds and runs the graph, whose compiled
loop it takes from the per-user cache (:mod:`freqsep.graphs.cache`: entries written
atomically, so workers compiling the same structure at once never see a partial file). A
worker compiles a structure at most once, and only if no worker has cached it yet.

Results go to ``DIR``:

* ``rows.jsonl``: one line per finished point, appended as each finishes (an interrupted
  sweep keeps them; ``--resume`` reads them and runs only the points not finished ``ok``);
* ``results.parquet`` (or ``results.csv`` when no Parquet engine is installed): the table,
  one row per point: its keys, every scalar of its ``metrics.json`` flattened
  (``attenuation_db.total``, ``attenuation_db.per_band.0``, ...), the wall time, the
  worker, ``status`` (``ok`` / ``failed``) and ``error``;
* ``runs/<point-id>/metrics.json`` (and figures when asked);
* ``sweep.json``: the sweep file's text, its points, the package version;
* ``attenuation.png``: per algorithm group, the total attenuation per point group (strip
  plot), and the attenuation against the structure bound.

A point's result does not depend on the worker or the order: it equals ``freqsep run`` of
the same config, bit for bit.

Kernels are *called* by default (:func:`freqsep.graphs.compiler.compile_plan` with
``inline=False``): each kernel is compiled once and cached on disk for every structure, so a
sweep's first structure compiles in 30-41 s and each further one in 15-41 s, against
60-110 s inlined, for a loop about 2x slower (the results are the same bit for bit). With
``inline=True`` (``--inline``, or ``FREQSEP_INLINE=1`` in the environment) the loop is the
fastest; that pays once a structure's points run more than about 4e7 samples in all
(some 20 points of the built-in 2e6), or when the inlined loop is already cached.
"""

from __future__ import annotations

import hashlib
import io
import itertools
import json
import logging
import math
import os
import socket
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config import ConfigError, default_config, load_config, read_toml
from .files import write_atomic

BUILTIN = "builtin"
SWEEP_KEYS = ("base", "figures", "set", "grid", "zip")
ROWS = "rows.jsonl"
OK, FAILED = "ok", "failed"
CONNECT_SECONDS = 15
"""How long to try reaching a ``--scheduler`` before giving up."""


class SweepError(ConfigError):
    """A sweep file is wrong; the message names the file and the key."""


@dataclass(frozen=True)
class Point:
    """One run of the sweep: the base config with ``keys`` set."""

    keys: dict[str, Any]
    id: str

    @staticmethod
    def of(keys: Mapping[str, Any]) -> Point:
        text = json.dumps(dict(sorted(keys.items())), sort_keys=True, default=str)
        return Point(dict(keys), hashlib.sha256(text.encode()).hexdigest()[:12])


@dataclass
class Sweep:
    """A parsed sweep file."""

    path: Path
    text: str
    base: str  # BUILTIN or an absolute config path
    figures: bool
    fixed: dict[str, Any]
    grid: dict[str, list]
    zipped: dict[str, list]
    points: list[Point] = field(default_factory=list)

    @property
    def varied(self) -> list[str]:
        """The keys that vary between points, grid first."""
        return list(self.grid) + [k for k in self.zipped if k not in self.grid]


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; every point's config is checked before anything runs."""
    path = Path(path)
    try:
        text, table = read_toml(path, "sweep file")
    except ConfigError as exc:
        raise SweepError(str(exc)) from None
    unknown = sorted(set(table) - set(SWEEP_KEYS))
    if unknown:
        raise SweepError(
            f"{path}: unknown key(s) {', '.join(unknown)}; a sweep file has "
            f"{', '.join(SWEEP_KEYS)} (config keys go in [set], [grid] or [zip])"
        )
    base = table.get("base", BUILTIN)
    if not isinstance(base, str):
        raise SweepError(f'{path}: base: must be "builtin" or a config path, got {base!r}')
    if base != BUILTIN:
        resolved = (path.parent / base).resolve()
        if not resolved.is_file():
            raise SweepError(f"{path}: base: no config file {resolved}")
        base = str(resolved)
    figures = table.get("figures", False)
    if not isinstance(figures, bool):
        raise SweepError(f"{path}: figures: must be true or false, got {figures!r}")
    fixed = _table(table, "set", path)
    grid = _lists(_table(table, "grid", path), "grid", path)
    zipped = _lists(_table(table, "zip", path), "zip", path)
    lengths = {len(v) for v in zipped.values()}
    if len(lengths) > 1:
        sizes = ", ".join(f"{k}: {len(v)}" for k, v in zipped.items())
        raise SweepError(f"{path}: [zip]: the lists must have equal lengths, got {sizes}")
    both = sorted((set(grid) | set(zipped)) & set(fixed)) + sorted(set(grid) & set(zipped))
    if both:
        raise SweepError(f"{path}: key(s) {', '.join(both)} given in more than one table")
    sweep = Sweep(path, text, base, figures, fixed, grid, zipped)
    rows = [dict(zip(zipped, vals, strict=True)) for vals in zip(*zipped.values(), strict=True)]
    for combo in itertools.product(*grid.values()):
        for row in rows or [{}]:
            sweep.points.append(Point.of({**dict(zip(grid, combo, strict=True)), **row}))
    ids = [p.id for p in sweep.points]
    if len(set(ids)) != len(ids):
        raise SweepError(f"{path}: some points repeat (a value listed twice in [grid])")
    for p in sweep.points:
        try:
            point_config(sweep.base, {**fixed, **p.keys})
        except ConfigError as exc:
            raise SweepError(f"{path}: point {_label(p.keys)}: {exc}") from None
    return sweep


def _table(table: Mapping, key: str, path: Path) -> dict[str, Any]:
    value = table.get(key, {})
    if not isinstance(value, dict):
        raise SweepError(f"{path}: [{key}] must be a table of config keys")
    return _flatten(value)


def _flatten(table: Mapping, prefix: str = "") -> dict[str, Any]:
    """``{"models": {"case": [1]}}`` and ``{"models.case": [1]}`` both give ``models.case``."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def _lists(values: dict[str, Any], where: str, path: Path) -> dict[str, list]:
    for k, v in values.items():
        if not isinstance(v, list) or not v:
            raise SweepError(f"{path}: [{where}] {k}: must be a non-empty list of values")
    return values


def _label(keys: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in keys.items()) or "(the base config)"


def point_config(base: str, keys: Mapping[str, Any]):
    """The :class:`~freqsep.application.config.RunConfig` of a point."""
    return default_config(keys) if base == BUILTIN else load_config(base, keys)


def sweep_inline(inline: bool | None = None) -> bool:
    """The compile mode of a sweep's points: ``inline``, else ``FREQSEP_INLINE`` if it is set,
    else ``False`` (kernels called, see the module)."""
    from ..graphs.compiler import INLINE_ENV, default_inline

    if inline is not None:
        return inline
    return default_inline() if os.environ.get(INLINE_ENV) else False


def structures(sweep: Sweep, inline: bool = False) -> dict[str, str]:
    """Point id -> the key of its compiled loop (:meth:`freqsep.graphs.Graph.structure_key`).

    Points that differ only in their seed share their structure: it is computed once."""
    from .builder import frequency_separation

    out: dict[str, str] = {}
    known: dict[str, str] = {}
    for p in sweep.points:
        keys = {**sweep.fixed, **p.keys}
        seedless = json.dumps({k: v for k, v in keys.items() if k != "seed"}, default=str)
        if seedless not in known:
            spec = point_config(sweep.base, keys).spec
            known[seedless] = frequency_separation(spec).graph.structure_key(inline)
        out[p.id] = known[seedless]
    return out


# -- the task (runs on a worker) ---------------------------------------------------------


def run_point(
    base: str,
    keys: dict[str, Any],
    point_id: str,
    out: str,
    figures: bool,
    inline: bool = False,
) -> dict:
    """Run one point (kernels inlined or called, see the module); write
    ``out/runs/<id>/metrics.json``; return its table row.

    Never raises for a failing run: the row has ``status = "failed"`` and the ``error``.
    """
    from .experiment import run_experiment
    from .notes import strict_metrics

    t0 = time.perf_counter()
    row = point_cells(point_id, keys)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    folder = Path(out) / "runs" / point_id
    try:
        cfg = point_config(base, keys)
        res = run_experiment(cfg, inline=inline)
        folder.mkdir(parents=True, exist_ok=True)
        if figures:
            from .plots import save_all

            save_all(res, folder)
        m = strict_metrics(res.metrics)
        write_atomic(folder / "metrics.json", json.dumps(m, indent=2, allow_nan=False) + "\n")
        row.update(flatten_metrics(m))
        row["status"], row["error"] = OK, ""
    except Exception as exc:  # noqa: BLE001 - a failed point is recorded, the sweep goes on
        row["status"], row["error"] = FAILED, f"{type(exc).__name__}: {exc}"
    row["wall_seconds"] = time.perf_counter() - t0
    return row


def point_cells(point_id: str, keys: Mapping[str, Any]) -> dict[str, Any]:
    """The start of a point's row: its id and its keys (``key.<name>``)."""
    return {"point": point_id, **{f"key.{k}": _cell(v) for k, v in keys.items()}}


def _cell(value: Any) -> Any:
    """A table cell: numbers and text as they are, lists as JSON text."""
    return value if isinstance(value, (int, float, str, bool)) else json.dumps(value)


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every scalar of ``metrics`` under its dotted path (list items by index)."""
    out: dict[str, Any] = {}
    items = metrics.items() if isinstance(metrics, Mapping) else enumerate(metrics)
    for k, v in items:
        name = f"{prefix}{k}"
        if isinstance(v, (Mapping, list, tuple)):
            out.update(flatten_metrics(v, name + "."))
        elif v is None or isinstance(v, (int, float, str, bool)):
            out[name] = v
    return out


# -- the driver ----------------------------------------------------------------------------


@dataclass
class SweepResult:
    """What :func:`run_sweep` did."""

    rows: list[dict[str, Any]]
    table: Path
    ran: int
    skipped: int
    wall_seconds: float
    compile_share: float  # compile seconds / task seconds, over the points run now


def finished_rows(out: Path) -> dict[str, dict[str, Any]]:
    """The rows in ``out/rows.jsonl``, by point id (the last line of a point wins; a torn
    last line, from a sweep killed while writing, is ignored)."""
    rows: dict[str, dict[str, Any]] = {}
    path = out / ROWS
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        rows[row["point"]] = row
    return rows


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    inline: bool | None = None,
    progress: Callable[[dict[str, int], float], None] | None = None,
) -> SweepResult:
    """Run ``sweep``'s points on Dask; write the results to ``out`` (see the module).

    ``scheduler``: the address of a running Dask scheduler (``tcp://host:8786``); ``None``
    starts a :class:`dask.distributed.LocalCluster` of ``workers`` processes (default: the
    machine's cores), one thread each. ``resume``: keep the points already finished ``ok``
    in ``out/rows.jsonl`` and run only the others; without it, ``out`` must not hold an
    earlier sweep's rows. ``inline``: the compile mode (:func:`sweep_inline`).
    """
    from importlib.metadata import PackageNotFoundError, version

    from dask.distributed import Client, LocalCluster, as_completed

    try:
        __version__ = version("freqsep")
    except PackageNotFoundError:  # run from a source tree that was never installed
        __version__ = "unknown"

    inline = sweep_inline(inline)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    done = finished_rows(out)
    if done and not resume:
        raise SweepError(
            f"{out}: holds the rows of an earlier sweep ({out / ROWS}); give --resume to "
            "finish it, or another --out"
        )
    ids = {p.id for p in sweep.points}
    kept = {i: r for i, r in done.items() if i in ids and r.get("status") == OK}
    todo = [p for p in sweep.points if p.id not in kept]
    write_atomic(
        out / "sweep.json",
        json.dumps(
            {
                "sweep_file": str(sweep.path),
                "sweep_text": sweep.text,
                "base": sweep.base,
                "freqsep_version": __version__,
                "kernels": "inlined" if inline else "called",
                "points": [{"id": p.id, "keys": p.keys} for p in sweep.points],
            },
            indent=2,
            default=str,
        )
        + "\n",
    )
    t0 = time.perf_counter()
    rows = dict(kept)
    compile_s = task_s = 0.0
    if todo:
        cluster = None
        if scheduler is None:
            n = workers or default_workers()
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,  # its shutdown warnings are not the user's business
            )
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=CONNECT_SECONDS)
            except (OSError, TimeoutError, ValueError) as exc:
                raise SweepError(
                    f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({exc}); "
                    "give its address as tcp://host:port, or leave --scheduler out for a "
                    "local cluster"
                ) from None
        try:
            futures: dict[Any, Point] = {}

            def submit(points: list[Point]) -> list:
                new = [
                    client.submit(
                        run_point,
                        sweep.base,
                        {**sweep.fixed, **p.keys},
                        p.id,
                        str(out.resolve()),
                        sweep.figures,
                        inline,
                        key=f"freqsep-point-{p.id}",
                        pure=False,
                    )
                    for p in points
                ]
                futures.update(zip(new, points, strict=True))
                return new

            # one point per compiled structure first; the others once it is done, so that
            # they load the structure from the cache instead of all compiling it at once
            kind = structures(sweep, inline)
            waiting: dict[str, list[Point]] = {}
            for p in todo:
                waiting.setdefault(kind[p.id], []).append(p)
            first = {waiting[k].pop(0).id: k for k in waiting}
            queue = as_completed(submit([p for p in todo if p.id in first]))
            counts = {"done": 0, "failed": 0, "running": 0, "total": len(todo)}
            with (out / ROWS).open("a") as log:
                for fut in queue:
                    p = futures[fut]
                    if p.id in first:
                        queue.update(submit(waiting.pop(first[p.id])))
                    try:
                        row = fut.result()
                    except Exception as exc:  # noqa: BLE001 - a lost task (workers died)
                        row = point_cells(p.id, {**sweep.fixed, **p.keys})
                        row.update(status=FAILED, error=f"{type(exc).__name__}: {exc}")
                    rows[p.id] = row
                    log.write(json.dumps(row, allow_nan=False, default=str) + "\n")
                    log.flush()
                    os.fsync(log.fileno())
                    counts["done" if row["status"] == OK else "failed"] += 1
                    compile_s += row.get("compile_seconds") or 0.0
                    task_s += row.get("wall_seconds") or 0.0
                    if progress is not None:
                        counts["running"] = _running(client, len(todo), counts)
                        progress(counts, time.perf_counter() - t0)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    ordered = [rows[p.id] for p in sweep.points if p.id in rows]
    table = write_table(ordered, out)
    try:
        aggregate_figure(ordered, sweep, out / "attenuation.png")
    except Exception as exc:  # noqa: BLE001 - the table is what matters; say why no figure
        print(f"freqsep sweep: no figure ({exc})", file=sys.stderr)
    return SweepResult(
        ordered,
        table,
        ran=len(todo),
        skipped=len(kept),
        wall_seconds=time.perf_counter() - t0,
        compile_share=compile_s / task_s if task_s > 0 else 0.0,
    )


def default_workers() -> int:
    """Local workers when none are asked for: the cores this process may use (CPU affinity
    and a cgroup quota, ``dask.system.CPU_COUNT``)."""
    from dask.system import CPU_COUNT

    return max(1, CPU_COUNT)


def _running(client, total: int, counts: Mapping[str, int]) -> int:
    try:
        busy = sum(min(len(v), n) for v, n in _per_worker(client))
    except Exception:  # noqa: BLE001 - only for the progress line
        busy = 0
    return min(busy, total - counts["done"] - counts["failed"])


def _per_worker(client) -> list[tuple[list, int]]:
    """(tasks assigned, threads) of each worker."""
    threads = client.nthreads()
    return [(keys, threads.get(w, 1)) for w, keys in client.processing().items()]


def progress_line(counts: Mapping[str, int], elapsed: float) -> str:
    """``12/27 done, 0 failed, 2 running, 1 m 40 s left`` (time left from the mean so far)."""
    finished = counts["done"] + counts["failed"]
    left = counts["total"] - finished
    eta = elapsed / finished * left if finished else math.nan
    when = "?" if math.isnan(eta) else f"{int(eta // 60)} m {int(eta % 60):02d} s"
    return (
        f"{finished}/{counts['total']} points: {counts['done']} done, {counts['failed']} failed, "
        f"{counts['running']} running, {when} left"
    )


def write_table(rows: list[dict[str, Any]], out: Path) -> Path:
    """``out/results.parquet`` if pyarrow is installed, else ``out/results.csv``; written
    atomically (a new file, then a rename). Returns the path."""
    columns: dict[str, None] = {}
    for r in rows:
        columns.update(dict.fromkeys(r))
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        import csv

        path, text = out / "results.csv", io.StringIO()
        writer = csv.DictWriter(text, fieldnames=list(columns))
        writer.writeheader()
        writer.writerows(rows)  # floats as repr: they read back exactly
        write_atomic(path, text.getvalue())
    else:
        path, buffer = out / "results.parquet", pa.BufferOutputStream()
        full = [{c: r.get(c) for c in columns} for r in rows]
        pq.write_table(pa.Table.from_pylist(full), buffer)
        write_atomic(path, buffer.getvalue().to_pybytes())
    return path


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """The results table as rows (numbers as floats or ints, empty cells as ``None``)."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    import csv

    with path.open(newline="") as f:
        return [{k: _number_or_text(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _number_or_text(text: str) -> Any:
    if text == "":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(text, text)


def aggregate_figure(rows: list[dict[str, Any]], sweep: Sweep, path: Path) -> None:
    """Strip plot of the total attenuation per group of points, one colour per algorithm,
    beside the attenuation against the structure bound."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == OK]
    if not ok:
        return
    algo = next((k for k in sweep.varied if k.split(".")[-1] == "algorithm"), None)
    group_key = next((k for k in sweep.varied if k not in (algo, "seed")), None)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    algos = sorted({str(r.get(f"key.{algo}")) for r in ok}) if algo else ["FREQ_SEPA"]
    groups = sorted({str(r.get(f"key.{group_key}")) for r in ok}) if group_key else ["all"]
    width = 0.7 / len(algos)
    for a_i, name in enumerate(algos):
        mine = [r for r in ok if not algo or str(r.get(f"key.{algo}")) == name]
        xs, ys = [], []
        for r in mine:
            g = groups.index(str(r.get(f"key.{group_key}"))) if group_key else 0
            xs.append(g + (a_i - (len(algos) - 1) / 2) * width)
            ys.append(r.get("attenuation_db.total"))
        ax1.plot(xs, ys, "o", alpha=0.75, label=name)
        ax2.plot([r.get("bounds_db.structure") for r in mine], ys, "o", alpha=0.75, label=name)
    ax1.set_xticks(range(len(groups)), groups)
    ax1.set_xlabel(group_key or "")
    ax1.set_ylabel("total PES attenuation [dB]")
    values = [r.get("attenuation_db.total") for r in ok] + [
        r.get("bounds_db.structure") for r in ok
    ]
    values = [v for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
    lo, hi = (min(values), max(values)) if values else (0.0, 1.0)
    if lo < 0.0 < hi:
        ax1.axhline(0.0, color="k", lw=0.6)
    ax1.grid(alpha=0.3)
    pad = 0.05 * (hi - lo or 1.0)
    ax2.plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k--", lw=0.8, label="= bound")
    ax2.set_xlabel("structure bound [dB]")
    ax2.set_ylabel("total PES attenuation [dB]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    fig.suptitle(f"{sweep.path.name}: {len(ok)} points")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
