"""Graph semantics against closed-form references: exact loop timing, chunking, streaming."""

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs

FS = 41_760.0


def feedback_graph(x, b, a, gain, *, delay=0):
    """s = w - gain * y_fb ; y = H s ; y_fb = y (through z^-delay when delay > 0)."""
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(x))
    g.add("s", blocks.Sum("+-"))
    g.add("H", blocks.IIR.from_tf(b, a))
    g.add("k", blocks.Gain(gain))
    g.add("y", blocks.Probe())
    g.connect("w", "s.in0")
    g.connect("s", "H")
    if delay:
        g.add("z", blocks.Delay(delay))
        g.chain("H", "z", "k")
    else:
        g.connect("H", "k")
    g.connect("k", "s.in1")
    g.connect("H", "y")
    return g


def closed_loop_reference(x, b, a, gain, delay):
    # y = H (w - g z^-d y)  =>  y = B / (A + g z^-d B) w
    B = np.asarray(b, float)
    A = np.asarray(a, float)
    n = max(len(A), len(B) + delay)
    den = np.zeros(n)
    den[: len(A)] += A
    den[delay : delay + len(B)] += gain * B
    return signal.lfilter(B, den, x)


@pytest.fixture(scope="module")
def noise():
    return np.random.default_rng(7).standard_normal(20_000)


def test_loop_through_one_sample_delay_is_exact(noise):
    b, a = [0.3, 0.2, 0.1], [1.0, -1.1, 0.4]  # b0 != 0: the Delay is what breaks the loop
    y = feedback_graph(noise, b, a, 0.7, delay=1).compile().run(len(noise))["y"]
    ref = closed_loop_reference(noise, b, a, 0.7, 1)
    assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))
    # an extra or a missing sample of delay would be far off
    wrong = closed_loop_reference(noise, b, a, 0.7, 2)
    assert np.max(np.abs(y - wrong)) > 1e-2


def test_loop_through_strictly_proper_iir_is_exact(noise):
    b, a = [0.0, 0.5, 0.2], [1.0, -1.2, 0.5]
    y = feedback_graph(noise, b, a, 0.5).compile().run(len(noise))["y"]
    ref = closed_loop_reference(noise, b, a, 0.5, 0)
    assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert y[0] == 0.0 and y[1] == pytest.approx(0.5 * noise[0])


def test_chunked_runs_equal_one_run_bit_for_bit(noise):
    sim = feedback_graph(noise, [0.0, 0.5, 0.2], [1.0, -1.2, 0.5], 0.5).compile(chunk=1000)
    whole = sim.run(len(noise))["y"]
    sim.reset()
    parts = [sim.run(m)["y"] for m in (1, 999, 4321, 7000, len(noise) - 12321)]
    assert np.array_equal(np.concatenate(parts), whole)


def test_reset_restores_initial_state(noise):
    sim = feedback_graph(noise, [0.0, 0.5, 0.2], [1.0, -1.2, 0.5], 0.5).compile()
    first = sim.run(5000)["y"]
    sim.run(100)
    sim.reset()
    assert sim.samples == 0
    assert np.array_equal(sim.run(5000)["y"], first)


def test_streaming_array_source_in_chunks_equals_one_run(noise):
    g = feedback_graph(np.zeros(0), [0.0, 0.5, 0.2], [1.0, -1.2, 0.5], 0.5)
    sim = g.compile()
    parts = [sim.run(len(c), inputs={"w": c})["y"] for c in np.array_split(noise, 7)]
    ref = feedback_graph(noise, [0.0, 0.5, 0.2], [1.0, -1.2, 0.5], 0.5).compile()
    assert np.array_equal(np.concatenate(parts), ref.run(len(noise))["y"])


def test_running_past_the_end_of_an_array_source_names_it(noise):
    sim = feedback_graph(noise[:100], [0.0, 0.5], [1.0, -0.5], 0.5).compile()
    with pytest.raises(ValueError, match="'w'.*100 samples left.*150"):
        sim.run(150)


def test_debug_mode_equals_jit(noise):
    g = feedback_graph(noise[:3000], [0.3, 0.2, 0.1], [1.0, -1.1, 0.4], 0.7, delay=2)
    jit = g.compile().run(3000)["y"]
    dbg = g.compile(debug=True).run(3000)["y"]
    assert np.max(np.abs(jit - dbg)) <= 1e-12


def test_probe_decimation_keeps_every_nth_sample_across_runs(noise):
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(noise))
    g.add("all", blocks.Probe())
    g.add("dec", blocks.Probe(decimation=7))
    g.connect("w", "all")
    g.connect("w", "dec")
    sim = g.compile()
    r1 = sim.run(10)
    r2 = sim.run(30)
    assert np.array_equal(np.concatenate([r1["all"], r2["all"]]), noise[:40])
    assert np.array_equal(np.concatenate([r1["dec"], r2["dec"]]), noise[:40:7])


def test_probe_records_a_vector_port(noise):
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(noise[:50]))
    g.add("taps", blocks.TappedDelay(3))
    g.add("p", blocks.Probe())
    g.chain("w", "taps", "p")
    rec = g.compile().run(50)["p"]
    assert rec.shape == (50, 3)
    assert np.array_equal(rec[10], noise[10:7:-1])


def test_non_finite_output_stops_the_run_naming_block_port_and_sample():
    x = np.ones(200)
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(x))
    g.add("grow", blocks.IIR.from_tf([1.0], [1.0, -1e10]))  # unstable: overflows to inf
    g.add("k", blocks.Gain(2.0))
    g.add("y", blocks.Probe())
    g.chain("w", "grow", "k", "y")
    sim = g.compile()
    with pytest.raises(graphs.NonFiniteError, match=r"block 'grow' \(IIR\).*'out' at sample 31"):
        sim.run(200)
    ref = signal.lfilter([1.0], [1.0, -1e10], x)
    assert not np.isfinite(ref[31]) and np.isfinite(ref[30])


def test_after_a_non_finite_stop_the_sample_counter_is_the_stop_sample():
    x = np.ones(200)
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(x))
    g.add("grow", blocks.IIR.from_tf([1.0], [1.0, -1e10]))
    g.add("y", blocks.Probe())
    g.chain("w", "grow", "y")
    sim = g.compile(chunk=64)
    sim.run(20)  # a first, finite run: the stop is located inside the second
    with pytest.raises(graphs.NonFiniteError, match="at sample 31"):
        sim.run(180)
    assert sim.samples == 31


def test_large_finite_values_do_not_stop_the_run():
    """Two outputs of 1e308 overflow their sum; no output is non-finite, so the run goes on."""
    g = graphs.Graph(fs=FS)
    g.add("a", blocks.Constant(1e308))
    g.add("b", blocks.Constant(1e308))
    g.add("ya", blocks.Probe())
    g.add("yb", blocks.Probe())
    g.connect("a", "ya")
    g.connect("b", "yb")
    sim = g.compile()
    rec = sim.run(100)
    assert sim.samples == 100
    assert np.all(rec["ya"] == 1e308) and np.all(rec["yb"] == 1e308)


def test_subgraph_is_flattened_and_behaves_as_a_block(noise):
    region = graphs.Graph(fs=FS, name="region")
    region.add("H", blocks.IIR.from_tf([0.0, 0.5, 0.2], [1.0, -1.2, 0.5]))
    region.add("k", blocks.Gain(0.5))
    region.connect("H", "k")
    region.expose_input("in", "H.in")
    region.expose_output("fb", "k.out")
    region.expose_output("y", "H.out")

    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(noise))
    g.add("s", blocks.Sum("+-"))
    g.add("loop", region)
    g.add("y", blocks.Probe())
    g.connect("w", "s.in0")
    g.connect("s", "loop.in")
    g.connect("loop.fb", "s.in1")
    g.connect("loop.y", "y")
    sim = g.compile()
    assert "loop/H" in sim.blocks and "loop/k" in sim.blocks
    ref = closed_loop_reference(noise, [0.0, 0.5, 0.2], [1.0, -1.2, 0.5], 0.5, 0)
    assert np.max(np.abs(sim.run(len(noise))["y"] - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_second_compile_of_the_same_structure_reuses_the_cached_source(noise):
    s1 = feedback_graph(noise, [0.0, 0.5, 0.2], [1.0, -1.2, 0.5], 0.5).compile()
    s2 = feedback_graph(noise * 2, [0.0, 0.1, 0.2], [1.0, -0.2, 0.5], 0.9).compile()
    assert s1._compiled.path == s2._compiled.path
    assert s1._compiled.path.exists()


def test_non_finite_vector_output_is_located():
    g2 = graphs.Graph(fs=FS)
    g2.add("v", blocks.Constant([1.0, 2.0]))
    g2.add("k", blocks.Gain(np.array([[1e308, 1e308], [0.0, 1.0]])))
    g2.add("p", blocks.Probe())
    g2.chain("v", "k", "p")
    with pytest.raises(graphs.NonFiniteError, match=r"block 'k' \(Gain\).*'out' at sample 0"):
        g2.compile().run(10)


@pytest.mark.parametrize("decimation", [1, 3])
def test_a_nan_in_a_recorded_vector_is_located_at_its_sample(decimation):
    # vector outputs are not in the per-sample sum: the probe's record catches this one after
    # the chunk, and the locating pass names the sample
    x = np.ones((300, 3))
    x[123, 1] = 1e10  # times 1e300: Inf at sample 123 only
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(x))
    g.add("k", blocks.Gain(1e300 * np.eye(3)))
    g.add("p", blocks.Probe(decimation=decimation))
    g.chain("w", "k", "p")
    with pytest.raises(graphs.NonFiniteError, match=r"block 'k' \(Gain\).*'out' at sample 123"):
        g.compile(chunk=64).run(300)


@blocks.kernel
def _poison_update(k, p, s, u):
    s.acc[0] += u
    if k == 150:
        s.hidden[0] = np.nan  # reaches no output


class _Poisoned(blocks.Block):
    update_kernel = _poison_update

    def __init__(self):
        super().__init__(
            inputs=[blocks.Port("in", 1, feedthrough=False)],
            state={"acc": np.zeros(1), "hidden": np.zeros(1)},
        )


def test_a_nan_held_only_in_a_state_stops_the_run_naming_block_and_state():
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(np.ones(400)))
    g.add("sink", _Poisoned())
    g.connect("w", "sink")
    sim = g.compile(chunk=100)
    with pytest.raises(graphs.NonFiniteError, match=r"block 'sink'.*state 'hidden'.*100\.\.199"):
        sim.run(400)
    assert sim.samples == 200


def test_a_finite_run_with_vector_outputs_is_not_stopped():
    x = np.random.default_rng(4).standard_normal((500, 4))
    g = graphs.Graph(fs=FS)
    g.add("w", blocks.ArraySource(x))
    g.add("p", blocks.Probe())
    g.connect("w", "p")
    np.testing.assert_array_equal(g.compile(chunk=77).run(500)["p"], x)


def test_run_zero_compiles_without_advancing():
    sim = feedback_graph(np.ones(10), [0.0, 0.5], [1.0, -0.5], 0.5).compile()
    assert sim.run(0)["y"].shape == (0,)
    assert sim.samples == 0
    assert sim._compiled.run.signatures, "run(0) should have compiled the graph loop"
