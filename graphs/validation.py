"""Graph validation: flattening, unconnected inputs, sample rates, algebraic loops, order.

A loop is *algebraic* only if every edge on it ends at an input port with direct feedthrough;
feedthrough is declared per input port, so a loop through a block's non-feedthrough input (a
``Delay``, an IIR with b0 = 0, a state-space block with D = 0) is fine.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from ..blocks.base import Block, Port
from .diagram import Connection, Diagram, flatten
from .errors import GraphError


@dataclass
class Plan:
    """The flat, validated graph: what the compiler turns into code."""

    fs: float
    blocks: dict[str, Block]
    connections: list[Connection]
    order: list[str]
    driver: dict[tuple[str, str], tuple[str, str]] = field(default_factory=dict)


def validate(graph: Diagram) -> Plan:
    """Flatten and check ``graph``; raise :class:`GraphError` naming what is wrong."""
    blocks, wires = flatten(graph)
    if not blocks:
        raise GraphError(f"graph '{graph.name}' has no blocks")
    for name, blk in blocks.items():
        if blk.fs is not None and not np.isclose(blk.fs, graph.fs, rtol=1e-9):
            raise GraphError(
                f"sample-rate mismatch: block '{name}' ({blk.kind}) was made for "
                f"fs = {blk.fs:g} Hz but the graph runs at fs = {graph.fs:g} Hz"
            )

    driver: dict[tuple[str, str], tuple[str, str]] = {}
    for c in wires:
        key = (c.dst, c.dst_port)
        if key in driver:
            a, b = driver[key]
            raise GraphError(
                f"input '{c.dst}.{c.dst_port}' is driven twice: by '{a}.{b}' "
                f"and by '{c.src}.{c.src_port}'"
            )
        driver[key] = (c.src, c.src_port)

    for name, blk in blocks.items():
        widths: dict[str, int] = {}
        for port in blk.inputs:
            if (name, port.name) not in driver:
                raise GraphError(
                    f"input '{name}.{port.name}' ({blk.kind}) is not connected; connect an "
                    f"output to it, e.g. g.connect('<block>', '{name}.{port.name}')"
                )
            sb, sp = driver[(name, port.name)]
            sw = _out_port(blocks[sb], sp).width
            if port.width is not None and port.width != sw:
                raise GraphError(
                    f"width mismatch: '{sb}.{sp}' has width {sw} but '{name}.{port.name}' "
                    f"expects width {port.width}"
                )
            widths[port.name] = sw
        blk.bind_widths(widths)

    order = _execution_order(blocks, wires)
    return Plan(graph.fs, blocks, wires, order, driver)


def _out_port(block: Block, name: str) -> Port:
    port = block.output(name)
    if port is None:  # pragma: no cover - excluded by Graph.connect
        raise GraphError(f"unknown output port '{name}' of {block.kind}")
    return port


def _execution_order(blocks: dict[str, Block], wires: list[Connection]) -> list[str]:
    ft = nx.DiGraph()
    index = {name: i for i, name in enumerate(blocks)}
    ft.add_nodes_from(blocks)
    for c in wires:
        port = blocks[c.dst].input(c.dst_port)
        if port is not None and port.feedthrough:
            ft.add_edge(c.src, c.dst, src_port=c.src_port, dst_port=c.dst_port)
    for comp in nx.strongly_connected_components(ft):
        node = next(iter(comp))
        if len(comp) > 1 or ft.has_edge(node, node):
            raise GraphError(_loop_message(ft.subgraph(comp), blocks))
    return list(nx.lexicographical_topological_sort(ft, key=index.__getitem__))


def _loop_message(sub: nx.DiGraph, blocks: dict[str, Block]) -> str:
    cycle = nx.find_cycle(sub)
    hops = []
    for u, v in cycle:
        d = sub.edges[u, v]
        hops.append(f"{u}.{d['src_port']} -> {v}.{d['dst_port']}")
    u, v = cycle[-1]
    d = sub.edges[u, v]
    return (
        "algebraic loop (every edge feeds through): "
        + " ; ".join(hops)
        + f". Break it with a Delay, e.g. between '{u}.{d['src_port']}' and "
        f"'{v}.{d['dst_port']}': g.add('z1', blocks.Delay(1)); g.connect('{u}.{d['src_port']}',"
        f" 'z1'); g.connect('z1', '{v}.{d['dst_port']}')"
    )
