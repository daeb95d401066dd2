"""Core benchmarks: graph loops against hand-fused Numba loops, timed in the same process.

(a) white noise -> Sum -> 2nd-order IIR (b0 = 0) -> Gain -> back into the Sum;
(b) a 4-band 65-tap FIRBank feeding 4 RLS blocks of 16 parameters (each on a tapped delay line
    of its band), target an independent noise.
Each case reports the median microseconds per sample of the graph and of the fused loop, and the
ratio graph / fused.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np

from .. import blocks, graphs
from . import handfused_loops

FS = 41_760.0
SOS_B0_ZERO = np.array([0.0, 0.5, 0.2, 1.0, -1.2, 0.5])


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def loop_graph(x: np.ndarray) -> graphs.Graph:
    g = graphs.Graph(fs=FS, name="bench-loop")
    g.add("w", blocks.ArraySource(x))
    g.add("s", blocks.Sum("+-"))
    g.add("H", blocks.IIR.from_sos(SOS_B0_ZERO))
    g.add("k", blocks.Gain(0.5))
    g.add("y", blocks.Probe())
    g.chain("w", "s.in0")
    g.chain("s", "H", "k", "s.in1")
    g.connect("H", "y")
    return g


def bank_rls_graph(x: np.ndarray, d: np.ndarray, H: np.ndarray, n_params: int) -> graphs.Graph:
    g = graphs.Graph(fs=FS, name="bench-bank-rls")
    g.add("x", blocks.ArraySource(x))
    g.add("d", blocks.ArraySource(d))
    g.add("bank", blocks.FIRBank(H))
    g.connect("x", "bank")
    for m in range(H.shape[0]):
        g.add(f"taps{m}", blocks.TappedDelay(n_params))
        g.add(f"rls{m}", blocks.RLS(n_params, lam=0.999, p0=100.0))
        g.connect(f"bank.out{m}", f"taps{m}")
        g.connect(f"taps{m}", f"rls{m}.phi")
        g.connect("d", f"rls{m}.target")
        g.add(f"theta{m}", blocks.Probe(decimation=len(x)))
        g.connect(f"rls{m}.theta", f"theta{m}")
    return g


def bench_loop(n: int = 2_000_000, repeats: int = 5) -> dict:
    x = np.random.default_rng(1).standard_normal(n)
    sim = loop_graph(x).compile()

    def run_graph():
        sim.reset()
        return sim.run(n)["y"]

    def run_fused():
        out = np.empty(n)  # both sides return a new array
        handfused_loops.feedback_loop(x, SOS_B0_ZERO, 0.5, out)
        return out

    y = run_graph()
    out = run_fused()
    err = float(np.max(np.abs(y - out)))
    tg = _median_time(run_graph, repeats)
    tf = _median_time(run_fused, repeats)
    return {
        "case": "loop",
        "n": n,
        "graph_us": tg / n * 1e6,
        "fused_us": tf / n * 1e6,
        "ratio": tg / tf,
        "max_abs_diff": err,
    }


def bench_bank_rls(n: int = 200_000, repeats: int = 5, n_params: int = 16) -> dict:
    rng = np.random.default_rng(2)
    x, d = rng.standard_normal(n), rng.standard_normal(n)
    from ..library.filterbank import cosine_modulated_bank

    H = cosine_modulated_bank(4, 65)
    sim = bank_rls_graph(x, d, H, n_params).compile()
    theta = np.empty((H.shape[0], n_params))

    def run_graph():
        sim.reset()
        return sim.run(n)

    def run_fused():
        handfused_loops.bank_rls(x, d, H, 0.999, 100.0, n_params, theta)

    run_graph()
    run_fused()
    final = np.array([sim.state(f"rls{m}")["theta"] for m in range(H.shape[0])])
    err = float(np.max(np.abs(final - theta)))
    tg = _median_time(run_graph, repeats)
    tf = _median_time(run_fused, repeats)
    return {
        "case": "bank_rls",
        "n": n,
        "graph_us": tg / n * 1e6,
        "fused_us": tf / n * 1e6,
        "ratio": tg / tf,
        "max_abs_diff": err,
    }


def format_row(r: dict) -> str:
    return (
        f"{r['case']:<10} n={r['n']:>9,}  graph {r['graph_us']:8.4f} us/sample  "
        f"fused {r['fused_us']:8.4f} us/sample  ratio {r['ratio']:5.2f}  "
        f"max|diff| {r['max_abs_diff']:.1e}"
    )


if __name__ == "__main__":
    for row in (bench_loop(), bench_bank_rls()):
        print(format_row(row))
