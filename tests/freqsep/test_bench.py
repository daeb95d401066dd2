"""``freqsep bench --quick --no-peers`` as a user runs it: every row printed and parseable, graph
and hand-fused kernels equal (max|diff| 0), timings and ratios positive."""

import math
import re
import subprocess
import sys

ROW = re.compile(
    r"^(?P<case>\w+)\s+n=\s*(?P<n>[\d,]+)\s+graph\s+(?P<graph>[\d.]+) us/sample\s+"
    r"fused\s+(?P<fused>[\d.]+) us/sample\s+ratio\s+(?P<ratio>[\d.]+)\s+"
    r"max\|diff\| (?P<diff>\S+)$"
)
PAPER = re.compile(r"^paper loop: graph ([\d.]+) M samples/s, hand-fused ([\d.]+) M samples/s$")
COMPILE = re.compile(
    r"^compile\s+20-block graph: first compile ([\d.]+) s, "
    r"second process to first sample ([\d.]+) s$"
)


def test_bench_quick_output_is_complete_and_consistent():
    out = subprocess.run(
        [sys.executable, "-m", "freqsep", "bench", "--quick", "--no-peers"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    lines = [ln.strip() for ln in out.stdout.splitlines() if ln.strip()]
    rows = {m["case"]: m for m in map(ROW.match, lines) if m}
    assert sorted(rows) == ["bank_rls", "loop", "paper"], out.stdout
    # --quick divides the default lengths (2e6, 2e5, 4e5) by 4
    assert {c: int(m["n"].replace(",", "")) for c, m in rows.items()} == {
        "loop": 500_000,
        "bank_rls": 50_000,
        "paper": 100_000,
    }
    for case, m in rows.items():
        graph, fused, ratio = float(m["graph"]), float(m["fused"]), float(m["ratio"])
        assert graph > 0 and fused > 0 and ratio > 0, case
        # the printed ratio is graph / fused of the medians (rounded to 2 decimals; the times
        # to 4, which for loop (a) leaves about 1 % relative error)
        assert math.isclose(ratio, graph / fused, rel_tol=0.05), (case, ratio, graph / fused)
        assert float(m["diff"]) == 0.0, f"{case}: graph and hand-fused results differ"
    paper = [PAPER.match(ln) for ln in lines if ln.startswith("paper loop:")]
    assert len(paper) == 1 and paper[0], out.stdout
    g_sps, f_sps = map(float, paper[0].groups())
    assert g_sps > 0 and f_sps > 0
    # samples/s is the inverse of us/sample (rounded to 2 decimals of M samples/s)
    assert math.isclose(g_sps, 1 / float(rows["paper"]["graph"]), rel_tol=0.02, abs_tol=0.01)
    comp = [COMPILE.match(ln) for ln in lines if ln.startswith("compile")]
    assert len(comp) == 1 and comp[0], out.stdout
    assert all(float(x) > 0 for x in comp[0].groups())
    # nothing else was printed (no peer rows with --no-peers)
    assert len(lines) == 5, out.stdout
