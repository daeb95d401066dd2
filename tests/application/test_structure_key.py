"""Compile once per topology: numeric parameters and widths do not change the generated loop.

Issue 8's contract: changing ``lambda_q``, ``p0_*``, ``n_a``, ``n_b``, ``n_q``, tap counts or
excitation levels must reuse the compiled loop, so the loop's source (its cache key) may not
depend on them; changing the topology (the region count) must give another loop.
"""

from __future__ import annotations

import pytest

from freqsep.application.builder import frequency_separation
from freqsep.application.config import default_config
from freqsep.graphs.compiler import generate
from freqsep.graphs.validation import validate


def _key(overrides: dict, inline: bool = True) -> str:
    return frequency_separation(default_config(overrides).spec).graph.structure_key(inline)


@pytest.mark.parametrize(
    "overrides",
    [
        {"regions.n_q": 6, "regions.lambda_q": 0.9999},
        {"regions.n_a": 3, "regions.n_b": 7},
        {"regions.p0_s": 10.0, "regions.p0_q": 5.0, "regions.lambda_s": 0.9995},
        {"bank.taps": 33},
    ],
)
@pytest.mark.parametrize("inline", [True, False])
def test_numbers_and_widths_keep_the_compiled_loop(overrides, inline):
    assert _key(overrides, inline) == _key({}, inline)


def test_another_topology_gets_another_loop():
    assert _key({"regions.count": 3, "regions.actuator": ["vcm", "vcm", "ma"]}) != _key({})


class _Graph:
    def __init__(self, cached: bool):
        self.cached = cached

    def compiled_in_cache(self, inline: bool) -> bool:
        return self.cached and inline


def test_automatic_compile_mode(monkeypatch):
    from freqsep.application.experiment import AUTO_INLINE_SAMPLES, choose_inline
    from freqsep.graphs.compiler import INLINE_ENV

    monkeypatch.delenv(INLINE_ENV, raising=False)
    short, long = AUTO_INLINE_SAMPLES - 1, AUTO_INLINE_SAMPLES
    assert choose_inline(_Graph(False), short) is False  # a cold short run: called kernels
    assert choose_inline(_Graph(False), long) is True  # long enough to pay for inlining
    assert choose_inline(_Graph(True), 1000) is True  # inlined loop cached: always use it
    assert choose_inline(_Graph(True), long, False) is False  # the caller decides
    assert choose_inline(_Graph(False), short, True) is True
    monkeypatch.setenv(INLINE_ENV, "1")
    assert choose_inline(_Graph(False), short) is True  # so does FREQSEP_INLINE
    monkeypatch.setenv(INLINE_ENV, "0")
    assert choose_inline(_Graph(True), long) is False


def _loops():
    """The generated loops (kernels inlined) of the built-in run, ``examples/paper.toml``, the
    delayless controller on both and the full-band baselines."""
    from pathlib import Path

    import numpy as np

    from freqsep.application.baselines import fullband_graph
    from freqsep.application.config import load_config
    from freqsep.application.delayless import delayless_spec

    paper = Path(__file__).resolve().parents[2] / "examples" / "paper.toml"
    specs = {"built-in": default_config().spec, "paper.toml": load_config(paper).spec}
    specs.update({f"delayless on {k}": delayless_spec(s) for k, s in list(specs.items())})
    graphs = {name: frequency_separation(spec).graph for name, spec in specs.items()}
    zeros = np.zeros(1_000)
    for algorithm in ("fxlms", "fxrls", "fxrls_oracle"):
        acts = specs["paper.toml"].actuators
        graphs[algorithm] = fullband_graph(acts, zeros, zeros, algorithm=algorithm).graph
    for name, graph in graphs.items():
        yield name, generate(validate(graph), True)[0]


def test_the_shipped_graphs_call_no_kernel_at_every_sample():
    """Every update kernel of the shipped graphs stays under the compiler's inlining threshold
    (``CALL_ABOVE``): one kernel called instead of inlined (a supervised delayless part's
    update grown past it) made the delayless loop about 25 % slower."""
    for name, source in _loops():
        assert ".called" not in source, name
