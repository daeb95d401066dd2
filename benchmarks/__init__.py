"""Benchmarks of freqsep (``freqsep bench``): graphs against hand-fused Numba kernels timed in
the same process (medians), compile and cache times, and peer tools when installed."""

from __future__ import annotations


def run_all(quick: bool = False, peers: bool = True) -> list[dict]:
    """Run every benchmark and print one line each; return the rows."""
    from . import compile_time, core, paper_loop
    from . import peers as peer_bench

    rows = []
    scale = 4 if quick else 1
    for fn, kw in (
        (core.bench_loop, {"n": 2_000_000 // scale}),
        (core.bench_bank_rls, {"n": 200_000 // scale}),
        (paper_loop.bench_paper_loop, {"n": 400_000 // scale}),
    ):
        row = fn(**kw)
        rows.append(row)
        print(core.format_row(row), flush=True)
    paper = rows[-1]
    print(
        f"paper loop: graph {paper['graph_samples_per_s'] / 1e6:.2f} M samples/s, "
        f"hand-fused {paper['fused_samples_per_s'] / 1e6:.2f} M samples/s",
        flush=True,
    )
    if not quick:
        rb = paper_loop.bench_robust_loop()
        rows.append(rb)
        print(
            f"robust   default / Algorithm 1 graph: {rb['robust_us']:.3f} / "
            f"{rb['algorithm1_us']:.3f} us/sample, ratio {rb['ratio']:.2f} (median of the "
            f"repeats' ratios; of the medians {rb['ratio_of_medians']:.2f}; "
            f"{100 * rb['joint_share']:.0f} % of the samples in the joint phase)",
            flush=True,
        )
    ct = compile_time.bench_compile_20_blocks()
    rows.append(ct)
    print(
        f"compile  20-block graph: first compile {ct['first_compile_s']:.2f} s, "
        f"second process to first sample {ct['second_process_first_sample_s']:.2f} s",
        flush=True,
    )
    if peers:
        for row in peer_bench.bench_peers(n=20_000 // scale):
            rows.append(row)
            print(peer_bench.format_peer_row(row), flush=True)
    return rows
