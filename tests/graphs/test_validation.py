"""Every validation error is a GraphError (a ValueError) that names the blocks and ports."""

import numpy as np
import pytest

from freqsep import blocks, graphs

FS = 41_760.0


def base_graph():
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(np.zeros(10)))
    g.add("s", blocks.Sum("+-"))
    g.add("y", blocks.Probe())
    return g


def test_graph_error_is_a_value_error():
    assert issubclass(graphs.GraphError, ValueError)


def test_unknown_block():
    g = base_graph()
    with pytest.raises(graphs.GraphError, match="unknown block 'nope'.*blocks: s, w, y"):
        g.connect("nope", "s.in0")


def test_unknown_port_lists_the_ports():
    g = base_graph()
    with pytest.raises(graphs.GraphError, match="unknown input port 'in7' of block 's'.*in0, in1"):
        g.connect("w", "s.in7")


def test_ambiguous_port_asks_for_one():
    g = base_graph()
    with pytest.raises(graphs.GraphError, match="'s' has 2 input ports; name one of: 's.in0'"):
        g.connect("w", "s")


def test_input_driven_twice():
    g = base_graph()
    g.add("c", blocks.Constant(1.0))
    g.connect("w", "s.in0")
    with pytest.raises(
        graphs.GraphError, match="'s.in0' is driven twice: by 'w.out' and by 'c.out'"
    ):
        g.connect("c", "s.in0")


def test_unconnected_input():
    g = base_graph()
    g.connect("w", "s.in0")
    g.connect("s", "y")
    with pytest.raises(graphs.GraphError, match=r"input 's.in1' \(Sum\) is not connected"):
        g.compile()


def test_width_mismatch():
    g = base_graph()
    g.add("v", blocks.Constant([1.0, 2.0, 3.0]))
    with pytest.raises(graphs.GraphError, match="'v.out' has width 3 but 's.in0' expects width 1"):
        g.connect("v", "s.in0")


def test_sample_rate_mismatch_names_block_and_rates():
    g = base_graph()
    g.add("H", blocks.IIR.from_tf([1.0], [1.0, -0.5], fs=50_400.0))
    g.connect("w", "H")
    g.connect("H", "y")
    g.connect("w", "s.in0")
    g.connect("w", "s.in1")
    with pytest.raises(graphs.GraphError, match="block 'H' .*50400 Hz.*41760 Hz"):
        g.compile()


def test_subgraph_sample_rate_mismatch():
    sub = graphs.Graph(fs=50_400.0, name="inner")
    sub.add("k", blocks.Gain(1.0))
    sub.expose_input("in", "k.in")
    sub.expose_output("out", "k.out")
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(np.zeros(10)))
    g.add("sub", sub)
    g.add("y", blocks.Probe())
    g.chain("w", "sub", "y")
    with pytest.raises(graphs.GraphError, match="subgraph 'sub' runs at 50400 Hz"):
        g.compile()


def test_algebraic_loop_lists_the_path_and_suggests_a_delay():
    g = base_graph()
    g.add("k", blocks.Gain(0.5))
    g.add("H", blocks.IIR.from_tf([1.0, 0.2], [1.0, -0.5]))  # b0 != 0: feeds through
    g.connect("w", "s.in0")
    g.chain("s", "H", "k", "s.in1")
    g.connect("H", "y")
    with pytest.raises(graphs.GraphError) as info:
        g.compile()
    msg = str(info.value)
    assert "algebraic loop" in msg
    for hop in ("s.out -> H.in", "H.out -> k.in", "k.out -> s.in1"):
        assert hop in msg
    assert "Delay" in msg


def test_loop_through_a_non_feedthrough_port_is_not_algebraic():
    g = base_graph()
    g.add("k", blocks.Gain(0.5))
    g.add("H", blocks.IIR.from_tf([0.0, 1.0], [1.0, -0.5]))  # b0 = 0: no feedthrough
    g.connect("w", "s.in0")
    g.chain("s", "H", "k", "s.in1")
    g.connect("H", "y")
    sim = g.compile()
    assert sim.order.index("H") < sim.order.index("k") < sim.order.index("s")


def test_bad_names_and_objects():
    g = base_graph()
    with pytest.raises(graphs.GraphError, match="already in the graph"):
        g.add("w", blocks.Gain(1.0))
    with pytest.raises(graphs.GraphError, match="without '.' or '/'"):
        g.add("a.b", blocks.Gain(1.0))
    with pytest.raises(graphs.GraphError, match="expected a freqsep block or Graph, got int"):
        g.add("x", 3)
    with pytest.raises(graphs.GraphError, match="'fs' must be a positive"):
        graphs.Graph(fs=-1.0)


def test_networkx_view_has_blocks_and_port_edges():
    g = base_graph()
    g.connect("w", "s.in0")
    g.connect("w", "s.in1")
    nxg = g.to_networkx()
    assert set(nxg.nodes) == {"w", "s", "y"}
    ports = sorted(d["dst_port"] for _, _, d in nxg.edges(data=True))
    assert ports == ["in0", "in1"]
