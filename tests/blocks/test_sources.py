"""Source blocks: ArraySource, WhiteNoise, Sine, Constant against NumPy closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from freqsep import blocks, graphs

FS = 41_760.0


def _source_graph(src: blocks.Block, fs: float = FS) -> graphs.Graph:
    g = graphs.Graph(fs=fs)
    g.add("src", src)
    g.add("y", blocks.Probe())
    g.connect("src", "y")
    return g


# -- ArraySource -----------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(300,), (300, 3)])
def test_array_source_plays_back_its_array(shape):
    x = np.random.default_rng(0).standard_normal(shape)
    sim = _source_graph(blocks.ArraySource(x)).compile()
    y = np.concatenate([sim.run(100)["y"], sim.run(200)["y"]])
    assert np.array_equal(y, x)


def test_array_source_streams_new_data_and_refuses_to_run_past_its_end():
    x = np.arange(10.0)
    sim = _source_graph(blocks.ArraySource(x)).compile()
    assert np.array_equal(sim.run(4)["y"], x[:4])
    assert np.array_equal(sim.run(3, inputs={"src": [7.0, 8.0, 9.0]})["y"], [7.0, 8.0, 9.0])
    with pytest.raises(ValueError, match="ArraySource"):
        sim.run(1)
    with pytest.raises(blocks.BlockError, match=r"shape \(n,\)"):
        sim.run(2, inputs={"src": np.zeros((2, 2))})


# -- WhiteNoise ------------------------------------------------------------------------------


@pytest.mark.parametrize("width", [1, 2])
def test_white_noise_equals_numpy_generator_and_chunks_equal_one_run(width):
    n, seed, std, mean = 5000, 7, 0.3, -1.5
    shape = (n,) if width == 1 else (n, width)
    ref = np.random.default_rng(seed).standard_normal(shape) * std + mean
    sim = _source_graph(blocks.WhiteNoise(std, seed=seed, mean=mean, width=width)).compile()
    one = sim.run(n)["y"]
    assert np.array_equal(one, ref)
    sim.reset()
    chunks = np.concatenate([sim.run(m)["y"] for m in (1, 999, 3000, 1000)])
    assert np.array_equal(chunks, one)


def test_white_noise_seeds_differ():
    a = blocks.WhiteNoise(1.0, seed=1)
    b = blocks.WhiteNoise(1.0, seed=2)
    ya = _source_graph(a).compile().run(100)["y"]
    yb = _source_graph(b).compile().run(100)["y"]
    assert not np.array_equal(ya, yb)


# -- Sine ------------------------------------------------------------------------------------


@pytest.mark.parametrize("fs", [FS, 8000.0])
def test_sine_uses_the_graph_sample_rate(fs):
    amp, f, phase, offset, n = 1.7, 1234.5, 0.4, -0.25, 4000
    sim = _source_graph(blocks.Sine(amp, f, phase=phase, offset=offset), fs=fs).compile()
    k = np.arange(n)
    ref = amp * np.sin(2 * np.pi * f * k / fs + phase) + offset
    np.testing.assert_allclose(sim.run(n)["y"], ref, rtol=0, atol=1e-10)


def test_sine_with_its_own_fs_must_match_the_graph():
    sim = _source_graph(blocks.Sine(1.0, 100.0, fs=FS)).compile()
    k = np.arange(50)
    np.testing.assert_allclose(sim.run(50)["y"], np.sin(2 * np.pi * 100.0 * k / FS), atol=1e-13)
    g = _source_graph(blocks.Sine(1.0, 100.0, fs=FS / 2))
    with pytest.raises(graphs.GraphError, match="sample-rate mismatch"):
        g.compile()


# -- Constant --------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [2.5, [1.0, -2.0, 3.0]])
def test_constant(value):
    y = _source_graph(blocks.Constant(value)).compile().run(20)["y"]
    assert np.array_equal(y, np.broadcast_to(value, y.shape))
    assert y.shape == ((20,) if np.ndim(value) == 0 else (20, 3))


# -- contract --------------------------------------------------------------------------------

SOURCE_CASES = {
    "array1": lambda: blocks.ArraySource(np.random.default_rng(1).standard_normal(400)),
    "array3": lambda: blocks.ArraySource(np.random.default_rng(1).standard_normal((400, 3))),
    "noise": lambda: blocks.WhiteNoise(2.0, seed=3),
    "noise2": lambda: blocks.WhiteNoise(2.0, seed=3, width=2),
    "sine": lambda: blocks.Sine(1.0, 500.0, phase=0.1),
    "const": lambda: blocks.Constant(1.5),
    "const3": lambda: blocks.Constant([1.0, 2.0, 3.0]),
}


@pytest.mark.parametrize("case", sorted(SOURCE_CASES))
def test_source_contract(case, check_contract):
    check_contract(SOURCE_CASES[case], {})


# -- parameter validation --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "kind", "param"),
    [
        (lambda: blocks.ArraySource(np.zeros((2, 2, 2))), "ArraySource", "x"),
        (lambda: blocks.ArraySource([1.0, np.nan]), "ArraySource", "x"),
        (lambda: blocks.ArraySource(np.zeros((4, 2)), width=3), "ArraySource", "width"),
        (lambda: blocks.WhiteNoise(-1.0), "WhiteNoise", "std"),
        (lambda: blocks.WhiteNoise(1.0, seed=-3), "WhiteNoise", "seed"),
        (lambda: blocks.WhiteNoise(1.0, width=0), "WhiteNoise", "width"),
        (lambda: blocks.Sine(1.0, np.inf), "Sine", "freq_hz"),
        (lambda: blocks.Sine("a", 1.0), "Sine", "amplitude"),
        (lambda: blocks.Sine(1.0, 1.0, fs=-5.0), "Sine", "fs"),
        (lambda: blocks.Constant([[1.0, 2.0], [3.0, 4.0]]), "Constant", "value"),
    ],
)
def test_source_parameter_errors_name_block_and_parameter(make, kind, param):
    with pytest.raises(blocks.BlockError) as info:
        make()
    assert isinstance(info.value, ValueError)
    assert kind in str(info.value) and f"'{param}'" in str(info.value)
