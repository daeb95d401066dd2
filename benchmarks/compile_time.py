"""Compile time of a 20-block graph, and time to first sample in a second process (disk cache)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import textwrap
import time

SCRIPT = textwrap.dedent(
    """
    import time, sys
    t0 = time.perf_counter()
    import numpy as np
    from freqsep import blocks, graphs

    def build(tag):
        g = graphs.Graph(fs=41_760.0, name="bench20")
        g.add("w", blocks.WhiteNoise(1.0, seed=1))
        g.add("s", blocks.Sum("+-"))
        g.connect("w", "s.in0")
        prev = "s"
        for i in range(8):
            g.add(f"H{i}", blocks.IIR.from_tf([0.0, 0.5, 0.1 * (i + 1)], [1.0, -0.9, 0.2]))
            g.add(f"k{i}", blocks.Gain(0.9 + tag))
            g.chain(prev, f"H{i}", f"k{i}")
            prev = f"k{i}"
        g.add("fir", blocks.FIR([0.5, 0.25, 0.125]))
        g.chain(prev, "fir", "s.in1")
        g.add("y", blocks.Probe())
        g.connect("fir", "y")
        return g  # 20 blocks

    sim = build(0.0).compile()
    y = sim.run(1)["y"]
    print(time.perf_counter() - t0)
    """
)


def _run(env) -> float:
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def bench_compile_20_blocks() -> dict:
    """First compile with an empty cache, then a second process with the cache filled."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, FREQSEP_CACHE_DIR=tmp, NUMBA_CACHE_DIR=tmp)
        t0 = time.perf_counter()
        first = _run(env)
        second = _run(env)
        wall = time.perf_counter() - t0
    return {
        "case": "compile20",
        "first_compile_s": first,
        "second_process_first_sample_s": second,
        "wall_s": wall,
    }
