"""Diagram: named blocks and port-level connections (the data structure of a graph).

A connection endpoint is ``"name"`` for a block's only port or ``"name.port"``. A :class:`Graph`
can itself be added to another graph as a block (a subgraph): declare its boundary with
:meth:`Graph.expose_input` / :meth:`Graph.expose_output`; it is flattened at compile time, its
blocks named ``"outer/inner"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from ..blocks.base import Block, Port, positive_float
from .errors import GraphError


@dataclass(frozen=True)
class Connection:
    """A wire from ``src.src_port`` to ``dst.dst_port``."""

    src: str
    src_port: str
    dst: str
    dst_port: str

    def __str__(self) -> str:
        return f"{self.src}.{self.src_port} -> {self.dst}.{self.dst_port}"


class Diagram:
    """A block diagram at one sample rate ``fs`` (Hz); :class:`~freqsep.graphs.Graph` adds
    validation and compilation."""

    def __init__(self, fs: float, name: str = "graph") -> None:
        try:
            self.fs = positive_float("Graph", "fs", fs)
        except ValueError as exc:
            raise GraphError(str(exc)) from None
        self.name = name
        self.blocks: dict[str, Block | Diagram] = {}
        self.connections: list[Connection] = []
        self._exposed_inputs: dict[str, list[tuple[str, str]]] = {}
        self._exposed_outputs: dict[str, tuple[str, str]] = {}

    # -- building ------------------------------------------------------------------------
    def add(self, name: str, block: Block | Diagram) -> Block | Diagram:
        """Add ``block`` (or a subgraph) under ``name``; returns the block."""
        if not isinstance(name, str) or not name or "." in name or "/" in name:
            raise GraphError(f"block name {name!r} must be a non-empty string without '.' or '/'")
        if name in self.blocks:
            raise GraphError(f"a block named '{name}' is already in the graph")
        if not isinstance(block, (Block, Diagram)):
            raise GraphError(
                f"'{name}': expected a freqsep block or Graph, got {type(block).__name__}"
            )
        self.blocks[name] = block
        return block

    def connect(self, src: str, dst: str) -> Connection:
        """Wire output ``src`` ("name" or "name.port") to input ``dst``."""
        s_blk, s_port = self._resolve(src, "output")
        d_blk, d_port = self._resolve(dst, "input")
        for c in self.connections:
            if c.dst == d_blk and c.dst_port == d_port:
                raise GraphError(
                    f"input '{d_blk}.{d_port}' is driven twice: by '{c.src}.{c.src_port}' "
                    f"and by '{s_blk}.{s_port}'"
                )
        sw = _port(self.blocks[s_blk], s_port, "output").width
        dw = _port(self.blocks[d_blk], d_port, "input").width
        if dw is not None and sw != dw:
            raise GraphError(
                f"width mismatch: '{s_blk}.{s_port}' has width {sw} but '{d_blk}.{d_port}' "
                f"expects width {dw}"
            )
        c = Connection(s_blk, s_port, d_blk, d_port)
        self.connections.append(c)
        return c

    def chain(self, *names: str) -> None:
        """Connect ``names[0] -> names[1] -> ...`` (each a block's only ports)."""
        for a, b in zip(names, names[1:], strict=False):
            self.connect(a, b)

    def expose_input(self, name: str, *targets: str) -> None:
        """Make ``name`` an input of this graph used as a block, driving ``targets``."""
        resolved = [self._resolve(t, "input") for t in targets]
        if not resolved:
            raise GraphError(f"expose_input('{name}'): give at least one 'block.port' target")
        self._exposed_inputs[name] = resolved

    def expose_output(self, name: str, source: str) -> None:
        """Make ``name`` an output of this graph used as a block, driven by ``source``."""
        self._exposed_outputs[name] = self._resolve(source, "output")

    # -- the Block-like face of a subgraph ------------------------------------------------
    @property
    def inputs(self) -> tuple[Port, ...]:
        ports = []
        for name, targets in self._exposed_inputs.items():
            b, p = targets[0]
            ports.append(Port(name, _port(self.blocks[b], p, "input").width))
        return tuple(ports)

    @property
    def outputs(self) -> tuple[Port, ...]:
        return tuple(
            Port(name, _port(self.blocks[b], p, "output").width)
            for name, (b, p) in self._exposed_outputs.items()
        )

    def input(self, name: str) -> Port | None:
        return next((p for p in self.inputs if p.name == name), None)

    def output(self, name: str) -> Port | None:
        return next((p for p in self.outputs if p.name == name), None)

    # -- views -------------------------------------------------------------------------------
    def to_networkx(self) -> nx.MultiDiGraph:
        """The diagram as a networkx MultiDiGraph (nodes: blocks; edges: connections)."""
        g = nx.MultiDiGraph(fs=self.fs, name=self.name)
        for name, blk in self.blocks.items():
            g.add_node(name, block=blk, kind=type(blk).__name__)
        for c in self.connections:
            g.add_edge(c.src, c.dst, src_port=c.src_port, dst_port=c.dst_port)
        return g

    def flatten(self, prefix: str = "") -> tuple[dict[str, Block], list[Connection]]:
        """Blocks and connections with every subgraph expanded (names ``outer/inner``)."""
        return flatten(self, prefix)

    # -- helpers ---------------------------------------------------------------------------
    def _resolve(self, ref: str, direction: str) -> tuple[str, str]:
        if not isinstance(ref, str):
            raise GraphError(f"a port reference must be 'name' or 'name.port', got {ref!r}")
        blk, _, port = ref.partition(".")
        if blk not in self.blocks:
            known = ", ".join(sorted(self.blocks)) or "none"
            raise GraphError(f"unknown block '{blk}' in '{ref}' (blocks: {known})")
        ports = getattr(self.blocks[blk], f"{direction}s")
        names = [p.name for p in ports]
        if not port:
            if len(names) != 1:
                listed = ", ".join(f"'{blk}.{n}'" for n in names) or "none"
                raise GraphError(
                    f"'{blk}' has {len(names)} {direction} ports; name one of: {listed}"
                )
            port = names[0]
        elif port not in names:
            listed = ", ".join(names) or "none"
            raise GraphError(
                f"unknown {direction} port '{port}' of block '{blk}' "
                f"({type(self.blocks[blk]).__name__}; {direction}s: {listed})"
            )
        return blk, port

    def __repr__(self) -> str:
        return f"Graph(fs={self.fs:g}, blocks={len(self.blocks)}, wires={len(self.connections)})"


def _port(block: Block | Diagram, name: str, direction: str) -> Port:
    port = block.input(name) if direction == "input" else block.output(name)
    assert port is not None
    return port


def flatten(graph: Diagram, prefix: str = "") -> tuple[dict[str, Block], list[Connection]]:
    """Expand subgraphs: blocks ``outer/inner`` and the wires between them."""
    blocks: dict[str, Block] = {}
    wires: list[Connection] = []
    sub_in: dict[tuple[str, str], list[tuple[str, str]]] = {}
    sub_out: dict[tuple[str, str], tuple[str, str]] = {}
    for name, blk in graph.blocks.items():
        full = prefix + name
        if isinstance(blk, Diagram):
            if not np.isclose(blk.fs, graph.fs, rtol=1e-9):
                raise GraphError(
                    f"sample-rate mismatch: subgraph '{full}' runs at {blk.fs:g} Hz but its "
                    f"parent '{graph.name}' at {graph.fs:g} Hz"
                )
            inner_blocks, inner_wires = flatten(blk, full + "/")
            blocks.update(inner_blocks)
            wires.extend(inner_wires)
            for port, targets in blk._exposed_inputs.items():
                sub_in[(name, port)] = [(f"{full}/{b}", p) for b, p in targets]
            for port, (b, p) in blk._exposed_outputs.items():
                sub_out[(name, port)] = (f"{full}/{b}", p)
        else:
            blocks[full] = blk

    def source(b: str, p: str) -> tuple[str, str]:
        return sub_out.get((b, p), (prefix + b, p))

    def targets(b: str, p: str) -> list[tuple[str, str]]:
        return sub_in.get((b, p), [(prefix + b, p)])

    for c in graph.connections:
        sb, sp = source(c.src, c.src_port)
        for db, dp in targets(c.dst, c.dst_port):
            wires.append(Connection(sb, sp, db, dp))
    return blocks, wires
