"""Graph compiler: one generated Numba function per graph.

The generated loop, for each sample ``k``: every block's output kernel in execution order
(values of width-1 ports stay in local variables), a finiteness accumulator, the probe writes,
then every block's update kernel. A second, *locating* variant checks each output right after it
is computed and returns (sample, block, port) of the first non-finite value; it is used only
after the fast loop reported one. The fast loop is compiled twice, lazily: with its array
arguments marked ``noalias`` (the one that runs), and without, for arrays that share memory
(:mod:`freqsep.graphs.noalias`).

The source is written to the per-user cache folder under a name that hashes it (block kernels,
wiring, widths, probe decimations) and the kernel modules' contents, and loaded from there, so
Numba's on-disk cache serves a second process (:mod:`freqsep.graphs.cache`: folder checks,
atomic writes, hash check on load; in memory when the folder is not usable).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .cache import entry_compiled, load_graph_module, module_in_memory
from .validation import Plan

_KERNEL_HEADER = "import numpy as np\nfrom numba import njit\nfrom importlib import import_module\n"


@dataclass
class CompiledGraph:
    """The generated functions and the argument layout they expect.

    ``run`` is compiled with every array argument ``noalias`` (:mod:`freqsep.graphs.noalias`);
    ``run_aliased`` is the same loop without that promise, for arrays that share memory."""

    run: Any
    run_aliased: Any
    locate: Any
    source: str
    block_names: list[str]
    port_names: list[tuple[str, str]]
    path: Path | None


def _kernel_ref(fn) -> tuple[str, str]:
    py = getattr(fn, "py_func", fn)
    return py.__module__, py.__qualname__


CALL_ABOVE = 500
"""Update kernels with at least this many bytes of Python bytecode are called as separately
compiled functions (``kernel.called``), compiled once per signature and cached on disk across
graphs, instead of being inlined into the graph loop. Calling costs time per sample: with the
identifier and controller updates (about 450 bytes) called, the paper graph's first compile
fell from 36 s to 22 s but its loop slowed from 1.09 to 1.28 us/sample, so the threshold keeps
every current kernel inlined (their heavy parts, ``rls_step`` and the scheduler's update, are
``@kernel(inline=False)`` already) and applies to larger user kernels."""


def packed_layout(plan: Plan) -> tuple[dict[str, int], np.ndarray]:
    """Offsets of packed outputs that are not all scalars, as runtime data.

    Returns ``{block: first slot}`` and the int64 array ``LAYOUT`` the generated loop reads:
    output j of the block spans ``pk[LAYOUT[slot + j] : LAYOUT[slot + j + 1]]``. The widths
    stay out of the source, so a change of width (a tap count, a model order) does not change
    the generated code and its cache entry.
    """
    slots: dict[str, int] = {}
    layout: list[int] = []
    for n in plan.order:
        b = plan.blocks[n]
        if b.output_kernel is None or not b.packed_outputs:
            continue
        if all(p.width == 1 for p in b.outputs):
            continue
        slots[n] = len(layout)
        off = 0
        for p in b.outputs:
            layout.append(off)
            off += p.width
        layout.append(off)
    return slots, np.array(layout or [0], dtype=np.int64)


INLINE_ENV = "FREQSEP_INLINE"
"""Environment variable giving :func:`compile_plan`'s default ``inline``: ``0`` (or ``no``,
``false``, ``off``) calls every kernel; anything else, or unset, inlines them."""


def default_inline() -> bool:
    """``inline`` when the caller gives none: from :data:`INLINE_ENV`, else ``True``."""
    return os.environ.get(INLINE_ENV, "1").strip().lower() not in ("0", "no", "false", "off")


def generate(plan: Plan, inline: bool = True) -> tuple[str, list[str], list[tuple[str, str]]]:
    """Python source of the graph loop; also the block order and the port order.

    ``inline=False`` calls every kernel as its separately compiled callee (``kernel.called``),
    see :func:`compile_plan`."""
    blocks = plan.blocks
    names = list(plan.order)
    bidx = {n: i for i, n in enumerate(names)}
    imports: dict[tuple[str, str], str] = {}

    def ref(fn, attr: str = "") -> str:
        key = (*_kernel_ref(fn), attr)
        if key not in imports:
            imports[key] = f"K{len(imports)}"
        return imports[key]

    def callee(fn, call: bool) -> str:
        """The name the loop calls ``fn`` by: its separately compiled twin when ``call``."""
        return ref(fn, ".called" if call and hasattr(fn, "called") else "")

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
        m = blocks[n].packed_head(len(vals))
        if m:
            return ["(" + "".join(v + ", " for v in vals[:m]) + ")", *vals[m:]]
        return vals

    layout_slots, _ = packed_layout(plan)
    out_lines: list[tuple[str, list[str]]] = []
    for n in names:
        b = blocks[n]
        if b.output_kernel is None:
            continue
        i = bidx[n]
        args = ", ".join([f"k, P{i}, S{i}"] + inputs_of(n, True))
        outs = [var[(n, p.name)] for p in b.outputs]
        kern = callee(b.output_kernel, not inline)
        lines = []
        if b.packed_outputs:
            lines.append(f"pk{i}, = {kern}({args})")
            slots = layout_slots.get(n)
            for j, (p, v) in enumerate(zip(b.outputs, outs, strict=True)):
                if slots is None:  # all outputs scalar: their index is the port's position
                    lines.append(f"{v} = pk{i}[{j}]")
                elif p.width == 1:
                    lines.append(f"{v} = pk{i}[LAYOUT[{slots + j}]]")
                else:
                    lines.append(f"{v} = pk{i}[LAYOUT[{slots + j}]:LAYOUT[{slots + j + 1}]]")
        elif outs:
            lines.append(f"{', '.join(outs)}, = {kern}({args})")
        else:
            lines.append(f"{kern}({args})")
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
        fn = blocks[n].update_kernel
        big = len(getattr(fn, "py_func", fn).__code__.co_code) >= CALL_ABOVE
        upd_lines.append(f"{callee(fn, big or not inline)}({args})")

    # One cheap test per sample: the sum of the scalar outputs times 0.0 is NaN if any of them
    # is NaN or Inf, added as a balanced tree (a short dependency chain). Vector outputs are not
    # in it: any loop over them in the sample loop cost the paper's loop 10-12 % (inline loops
    # over their runtime length; unrolled sums would put the widths into the source). Where
    # they matter -- in a state, a record or a scalar output -- Simulation checks them after
    # each chunk (Block.non_finite), and the locating pass checks every output at every sample.
    # A sum of large finite values can also overflow; the locating pass then finds no
    # non-finite output and the run goes on (Simulation._raise_non_finite).
    terms = [v for v, w in widths.items() if w == 1]
    chk = [f"chk += {_tree_sum(terms)} * 0.0"] if terms else []

    sig = ", ".join(["n", "k0", "LAYOUT"] + [f"P{i}, S{i}" for i in range(len(names))])

    def body(name: str) -> list[str]:
        locate = name == "locate_graph"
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
                        src.append(f"        for q in range({v}.shape[0]):")
                        src.append(f"            if not np.isfinite({v}[q]):")
                        src.append(f"                return i, {bidx[n]}, {j}")
        if not locate:
            src += ["        " + s for s in chk]
        src += ["        " + s for s in upd_lines]
        src.append("    return -1, -1, -1" if locate else "    return chk")
        return src

    head = [
        f"{alias} = getattr(import_module({mod!r}), {qual!r}){attr}"
        for (mod, qual, attr), alias in imports.items()
    ]
    lines = head
    # the plain loop is a function of its own, not a second dispatcher of run_graph: Numba's disk
    # cache is keyed by the function's name, and the two must not share an entry
    for deco, name in (
        ("GRAPH_JIT_NOALIAS", "run_graph"),
        ("GRAPH_JIT", "run_graph_aliased"),
        ("GRAPH_JIT", "locate_graph"),
    ):
        lines += ["", "", f"@{deco}"] + body(name)
    return "\n".join(lines) + "\n", names, ports


def _tree_sum(terms: list[str]) -> str:
    """``terms`` summed pairwise: ``((a + b) + (c + d))``."""
    while len(terms) > 1:
        terms = [
            f"({terms[j]} + {terms[j + 1]})" if j + 1 < len(terms) else terms[j]
            for j in range(0, len(terms), 2)
        ]
    return terms[0]


def structure_key(plan: Plan, inline: bool | None = None) -> str:
    """Digest of the loop :func:`compile_plan` compiles for ``plan``: plans with the same key
    share one compiled loop (they differ only in parameter values and vector widths)."""
    import hashlib

    source = generate(plan, default_inline() if inline is None else inline)[0]
    return hashlib.sha256(source.encode()).hexdigest()[:16]


def _module_text(source: str, on_disk: bool) -> str:
    """The graph module: the kernel header, the two decorators, then ``source``."""
    return (
        _KERNEL_HEADER
        + f"from {__package__}.noalias import NoAliasCompiler\n"
        + f"GRAPH_JIT = njit(cache={on_disk}, _nrt=False, no_cfunc_wrapper=True)\n"
        + f"GRAPH_JIT_NOALIAS = njit(cache={on_disk}, _nrt=False, no_cfunc_wrapper=True, "
        + "pipeline_class=NoAliasCompiler)\n\n"
        + source
    )


def compiled_in_cache(plan: Plan, inline: bool) -> bool:
    """True when the loop :func:`compile_plan` would build for ``plan`` (in mode ``inline``)
    has already been compiled into the per-user cache, so it loads in about a second."""
    source = generate(plan, inline)[0]
    return entry_compiled(lambda on_disk: _module_text(source, on_disk))


def compile_plan(
    plan: Plan, *, debug: bool = False, cache: bool = True, inline: bool | None = None
) -> CompiledGraph:
    """Generate and compile (or load) the graph loop for ``plan``.

    ``inline`` (default :func:`default_inline`): ``True`` inlines the kernels into the loop
    at Numba IR level (the fastest loop; every new graph structure compiles all its kernels
    again: 80-95 s cold for the built-in FREQ_SEPA graph on the 2-core machine). ``False``
    calls each kernel as its own compiled function, compiled once per signature and cached
    on disk across graphs: a new structure then compiles in 15-41 s once its kernels are
    cached (33 s for the built-in graph from an empty cache), but the loop is about 2x
    slower. The results are the same, bit for bit (``tests/system/test_inline_modes.py``).
    """
    if inline is None:
        inline = default_inline()
    source, names, ports = generate(plan, inline)
    if debug:
        ns: dict[str, Any] = {"GRAPH_JIT": lambda f: f, "GRAPH_JIT_NOALIAS": lambda f: f}
        exec(compile(_KERNEL_HEADER + source, "<freqsep-graph-debug>", "exec"), ns)  # noqa: S102
        for key, val in list(ns.items()):
            if key.startswith("K") and hasattr(val, "py_func"):
                ns[key] = val.py_func
        return CompiledGraph(
            ns["run_graph"], ns["run_graph_aliased"], ns["locate_graph"], source, names, ports, None
        )

    def text(on_disk: bool) -> str:
        return _module_text(source, on_disk)

    if cache:  # the per-user cache folder, or in memory if it is not usable (see graphs.cache)
        module, path = load_graph_module(text)
    else:
        module, path = module_in_memory(text(False)), None
    return CompiledGraph(
        module.run_graph, module.run_graph_aliased, module.locate_graph, source, names, ports, path
    )
