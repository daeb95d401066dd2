"""Graph compiler: one generated Numba function per graph.

The generated loop, for each sample ``k``: every block's output kernel in execution order
(values of width-1 ports stay in local variables), a finiteness accumulator, the probe writes,
then every block's update kernel. A second, *locating* variant checks each output right after it
is computed and returns (sample, block, port) of the first non-finite value; it is used only
after the fast loop reported one.

The source is written to a cache folder under a name that hashes the structure (block kernels,
wiring, widths, probe decimations) and the kernel modules' contents, and imported from there, so
Numba's on-disk cache serves a second process.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numba

from .validation import Plan

_KERNEL_HEADER = "import numpy as np\nfrom numba import njit\nfrom importlib import import_module\n"


@dataclass
class CompiledGraph:
    """The generated functions and the argument layout they expect."""

    run: Any
    locate: Any
    source: str
    block_names: list[str]
    port_names: list[tuple[str, str]]
    path: Path | None


def _kernel_ref(fn) -> tuple[str, str]:
    py = getattr(fn, "py_func", fn)
    return py.__module__, py.__qualname__


def generate(plan: Plan) -> tuple[str, list[str], list[tuple[str, str]]]:
    """Python source of the graph loop; also the block order and the port order."""
    blocks = plan.blocks
    names = list(plan.order)
    bidx = {n: i for i, n in enumerate(names)}
    imports: dict[tuple[str, str], str] = {}

    def ref(fn) -> str:
        key = _kernel_ref(fn)
        if key not in imports:
            imports[key] = f"K{len(imports)}"
        return imports[key]

    var: dict[tuple[str, str], str] = {}
    ports: list[tuple[str, str]] = []
    widths: dict[str, int] = {}
    for n in names:
        for j, p in enumerate(blocks[n].outputs):
            v = f"v{bidx[n]}_{j}"
            var[(n, p.name)] = v
            widths[v] = p.width
            ports.append((n, p.name))

    def inputs_of(n: str, only_ft: bool) -> list[str]:
        vals = [
            var[plan.driver[(n, p.name)]] for p in blocks[n].inputs if p.feedthrough or not only_ft
        ]
        if blocks[n].packed_inputs and vals:
            return ["(" + "".join(v + ", " for v in vals) + ")"]
        return vals

    out_lines: list[tuple[str, list[str]]] = []
    for n in names:
        b = blocks[n]
        if b.output_kernel is None:
            continue
        i = bidx[n]
        args = ", ".join([f"k, P{i}, S{i}"] + inputs_of(n, True))
        outs = [var[(n, p.name)] for p in b.outputs]
        lines = []
        if b.packed_outputs:
            lines.append(f"pk{i}, = {ref(b.output_kernel)}({args})")
            off = 0
            for p, v in zip(b.outputs, outs, strict=True):
                if p.width == 1:
                    lines.append(f"{v} = pk{i}[{off}]")
                else:
                    lines.append(f"{v} = pk{i}[{off}:{off + p.width}]")
                off += p.width
        elif outs:
            lines.append(f"{', '.join(outs)}, = {ref(b.output_kernel)}({args})")
        else:
            lines.append(f"{ref(b.output_kernel)}({args})")
        out_lines.append((n, lines))

    # Update kernels are independent of each other (each writes its own state from values
    # already computed), so their order is free: sinks go first, so that their stores do not
    # fall between another block's state update and that state's next read, which would keep
    # the state out of registers across samples.
    upd_lines = []
    for n in sorted(names, key=lambda n: bool(blocks[n].outputs)):
        if blocks[n].update_kernel is None:
            continue
        i = bidx[n]
        args = ", ".join([f"k, P{i}, S{i}"] + inputs_of(n, False))
        upd_lines.append(f"{ref(blocks[n].update_kernel)}({args})")

    # One cheap test per sample: the sum of the outputs times 0.0 is NaN if any output is NaN or
    # Inf. A sum of large finite values can also overflow; the locating pass then finds no
    # non-finite output and the run goes on (Simulation._raise_non_finite).
    scalars = [v for v, w in widths.items() if w == 1]
    vectors = [v for v, w in widths.items() if w > 1]
    chk = []
    if scalars:
        chk.append("chk += (" + " + ".join(scalars) + ") * 0.0")
    for v in vectors:
        chk.append(f"chk += np.sum({v}) * 0.0")

    sig = ", ".join(["n", "k0"] + [f"P{i}, S{i}" for i in range(len(names))])

    def body(locate: bool) -> list[str]:
        name = "locate_graph" if locate else "run_graph"
        src = [
            f"def {name}({sig}):",
            "    chk = 0.0",
            "    for i in range(n):",
            "        k = k0 + i",
        ]
        for n, lines in out_lines:
            src += ["        " + s for s in lines]
            if locate:
                for j, p in enumerate(blocks[n].outputs):
                    v = var[(n, p.name)]
                    if p.width == 1:
                        src.append(f"        if not np.isfinite({v}):")
                        src.append(f"            return i, {bidx[n]}, {j}")
                    else:  # an element loop: np.all(np.isfinite(...)) would allocate
                        src.append(f"        for q in range({p.width}):")
                        src.append(f"            if not np.isfinite({v}[q]):")
                        src.append(f"                return i, {bidx[n]}, {j}")
        if not locate:
            src += ["        " + s for s in chk]
        src += ["        " + s for s in upd_lines]
        src.append("    return -1, -1, -1" if locate else "    return chk")
        return src

    head = [
        f"{alias} = getattr(import_module({mod!r}), {qual!r})"
        for (mod, qual), alias in imports.items()
    ]
    lines = head + ["", "", "@GRAPH_JIT"] + body(False) + ["", "", "@GRAPH_JIT"] + body(True)
    return "\n".join(lines) + "\n", names, ports


def _fingerprint(source: str) -> str:
    # Kernels inline helpers from other modules (values, lines, rls): hash every module of the
    # kernels' packages, so that a change anywhere there gives the graph a new cache file.
    h = hashlib.sha256(source.encode())
    h.update(numba.__version__.encode())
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
    return h.hexdigest()[:20]


def cache_dir() -> Path:
    """Folder of generated graph kernels: ``$FREQSEP_CACHE_DIR`` or ``~/.cache/freqsep``."""
    root = os.environ.get("FREQSEP_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "freqsep"
    )
    path = Path(root) / "graphs"
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError:
        path = Path(tempfile.gettempdir()) / "freqsep-graphs"
        path.mkdir(parents=True, exist_ok=True)
    return path


def compile_plan(plan: Plan, *, debug: bool = False, cache: bool = True) -> CompiledGraph:
    """Generate and compile (or load) the graph loop for ``plan``."""
    source, names, ports = generate(plan)
    if debug:
        ns: dict[str, Any] = {"GRAPH_JIT": lambda f: f}
        exec(compile(_KERNEL_HEADER + source, "<freqsep-graph-debug>", "exec"), ns)  # noqa: S102
        for key, val in list(ns.items()):
            if key.startswith("K") and hasattr(val, "py_func"):
                ns[key] = val.py_func
        return CompiledGraph(ns["run_graph"], ns["locate_graph"], source, names, ports, None)
    text = _KERNEL_HEADER + f"GRAPH_JIT = njit(cache={cache}, _nrt=False)\n\n" + source
    if cache:
        path = cache_dir() / f"fsgraph_{_fingerprint(text)}.py"
        if not path.exists():
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(text)
            os.replace(tmp, path)
        module = _import_file(path)
    else:
        module = ModuleType("fsgraph_nocache")
        exec(compile(text, "<freqsep-graph>", "exec"), module.__dict__)  # noqa: S102
        path = None
    return CompiledGraph(module.run_graph, module.locate_graph, source, names, ports, path)


def _import_file(path: Path) -> ModuleType:
    name = path.stem
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
