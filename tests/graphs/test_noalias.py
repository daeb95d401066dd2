"""The loop is compiled with its arrays ``noalias``, and runs without that promise when two of its
arrays share memory (freqsep.graphs.noalias)."""

import re

import numpy as np
from scipy import signal

from freqsep import blocks, graphs
from freqsep.blocks import Block, Port, kernel
from freqsep.graphs.noalias import overlapping

FS = 41_760.0


def test_overlap_of_arrays_and_views():
    buf = np.zeros(10)
    a, b = np.zeros(3), np.zeros((2, 2))
    assert not overlapping([a, b, np.zeros(0)])
    assert overlapping([a, (b, (a,))])  # the same array twice, at any depth
    assert not overlapping([buf[:5], buf[5:]])  # two halves of one buffer
    assert overlapping([buf[:6], buf[5:]])
    assert overlapping([buf[::-1][:3], buf[8:9]])  # a reversed view reaches the buffer's end
    assert not overlapping([buf[::-1][:3], buf[:7]])
    assert overlapping([buf[:0], buf[:0], buf[2:3], buf.reshape(2, 5)[:, 2]])
    assert not overlapping([buf.reshape(2, 5)[1, :2], buf[:5]])


def _two_sources():
    """y = H (w1 + w2): two sources, one filter, one probe."""
    g = graphs.Graph(fs=FS)
    g.add("w1", blocks.ArraySource(np.zeros(0)))
    g.add("w2", blocks.ArraySource(np.zeros(0)))
    g.add("s", blocks.Sum("++"))
    g.add("H", blocks.IIR.from_tf([0.2, 0.1], [1.0, -0.5, 0.1]))
    g.add("y", blocks.Probe())
    g.connect("w1", "s.in0")
    g.connect("w2", "s.in1")
    g.chain("s", "H", "y")
    return g


@kernel
def _leaky_output(k, p, s):
    return (s.mirror[0],)


@kernel
def _leaky_update(k, p, s, u):
    s.acc[0] = 0.5 * s.acc[0] + u
    s.mirror[0] = s.mirror[0] + s.acc[0]


class SharedState(Block):
    """``acc(k+1) = acc/2 + u``, ``mirror(k+1) = mirror + acc(k+1)``, ``y = mirror``; with
    ``shared``, ``prepare`` makes ``mirror`` the same array as ``acc`` (the equations then read
    and write one memory cell, in the kernel's order)."""

    output_kernel = _leaky_output
    update_kernel = _leaky_update

    def __init__(self, shared: bool) -> None:
        self.shared = shared
        super().__init__(
            inputs=[Port("in", 1, feedthrough=False)],
            outputs=[Port("out", 1)],
            state={"acc": np.zeros(1), "mirror": np.zeros(1)},
        )

    def prepare(self, n, k0, params, state, runtime) -> None:
        if self.shared:
            state["mirror"] = state["acc"]


def _shared_state_graph(x, shared: bool):
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(x))
    g.add("m", SharedState(shared))
    g.add("y", blocks.Probe())
    g.chain("w", "m", "y")
    return g


def test_arrays_sharing_memory_run_the_loop_without_noalias_with_the_equations_meaning():
    x = np.random.default_rng(3).standard_normal(3000)
    for shared in (False, True):
        sim = _shared_state_graph(x, shared).compile(cache=False)
        y = sim.run(x.size)["y"]
        used, unused = sim._compiled.run_aliased, sim._compiled.run
        if not shared:
            used, unused = unused, used
        assert used.signatures and not unused.signatures
        # the kernels in plain Python, on the same (shared or separate) arrays
        y_py = _shared_state_graph(x, shared).compile(debug=True).run(x.size)["y"]
        np.testing.assert_array_equal(y, y_py)
    assert not np.array_equal(y, _shared_state_graph(x, False).compile().run(x.size)["y"])


def test_separate_sources_run_the_noalias_loop_and_match_lfilter():
    x = np.random.default_rng(4).standard_normal(5000)
    sim = _two_sources().compile(cache=False)
    y = sim.run(x.size, inputs={"w1": x, "w2": x})["y"]  # each source keeps its own copy
    assert sim._compiled.run.signatures and not sim._compiled.run_aliased.signatures
    ref = signal.lfilter([0.2, 0.1], [1.0, -0.5, 0.1], 2 * x)
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12)


def test_the_fast_loop_marks_its_array_arguments_noalias():
    x = np.ones(100)
    sim = _two_sources().compile(cache=False)
    sim.run(x.size, inputs={"w1": x, "w2": x})
    (sig,) = sim._compiled.run.signatures
    ir = sim._compiled.run.inspect_llvm(sig)
    head = re.search(r"define [^\n]*run_graph[^\n]*", ir).group(0)
    assert head.count("noalias") > 10  # every data pointer, not only retptr and excinfo
    sim._compiled.run_aliased(0, 0, *sim._arguments())
    (sig,) = sim._compiled.run_aliased.signatures
    ir = sim._compiled.run_aliased.inspect_llvm(sig)
    head = re.search(r"define [^\n]*run_graph_aliased[^\n]*", ir).group(0)
    assert head.count("noalias") == 2  # retptr and excinfo only
