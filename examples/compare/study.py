"""The comparison study of the README: FREQ_SEPA, the full-band baselines and the delayless
subband controller on identical signals, 5 seeds per case (``freqsep compare`` per run).

    python examples/compare/study.py                          # every case, 5 seeds
    python examples/compare/study.py --cases paper --seeds 0 1 --algorithms freqsep,delayless

Cases: ``paper`` (examples/paper.toml: the authors' models, the paper scenario, Algorithm 1
as the paper has it), ``broadband`` and ``boundary`` (the authors' models and regions with the
robustness study's vibrations and the robust default: tracking, automatic excitation), and
``builtin`` (the built-in run). Run from the project root; the authors' models are read from
../shared/data/aafc/Model.mat. Writes ``study.json`` (every row of every run) and
``table.txt`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from freqsep.application import robustness as rb
from freqsep.application.builder import region_filters
from freqsep.application.compare import compare, draw_signals
from freqsep.application.config import default_config, from_table, load_config
from freqsep.application.delayless import mapped_bound_db
from freqsep.library.evaluation import evaluation_window

CASES = {
    "paper": "paper scenario (examples/paper.toml)",
    "broadband": "broadband 0.5-8 kHz, the authors' models",
    "boundary": "peaks on the region boundaries, the authors' models",
    "builtin": "the built-in run (benchmark drive, case 2)",
}
ALGORITHMS = "freqsep,fxlms,fxrls,delayless"


def config(case: str, seed: int, root: Path):
    if case == "paper":
        return load_config(root / "examples" / "paper.toml", {"seed": seed})
    if case == "builtin":
        return default_config({"seed": seed})
    table = rb.case_table(case, "paper", seed, root=root, overrides=rb.ROBUST_DEFAULT)
    return from_table(table, base=root, source=f"<{case}>")


def mapped_bound(cfg) -> float:
    """The delayless structure's own least-squares bound on the run's signals and window
    (each region's part in its band basis, on its actuator only: the mapping's ceiling)."""
    spec = cfg.spec
    a, d = draw_signals(cfg)
    start = evaluation_window(a.size, -1, cfg.evaluation).start
    acts = [spec.actuators[x] for x in spec.actuator_names]
    H = region_filters(spec)[0]
    return mapped_bound_db(a, d, acts, H, spec.region_actuator_index(), start=start, fs=spec.fs)


def _span(values, fmt: str) -> str:
    lo, hi = format(min(values), fmt), format(max(values), fmt)
    return lo if lo == hi else f"{lo} to {hi}"


def summary(runs: list[dict]) -> str:
    """The study's table (Markdown): per case the bounds, then per algorithm the spread over
    the seeds."""
    lines = [
        "| case | algorithm | total dB (5 seeds) | % of 64-tap bound | runs worse than no "
        "control | worst band dB (any share) | ns/sample (median) | adapted parameters | "
        "converged at (median samples) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    cases = list(dict.fromkeys(r["case"] for r in runs))
    for case in cases:
        mine = [r for r in runs if r["case"] == case]
        b = [r["bounds_db"] for r in mine]

        def span(key, rows=b):
            v = [x[key] for x in rows if key in x]
            return _span(v, ".2f") if v else "-"

        lines.append(
            f"| {case} | bounds: structure / 16 / 64 taps / delayless mapped | "
            f"{span('structure')} / {span('fullband_causal_16')} / "
            f"{span('fullband_causal_64')} / {span('delayless_mapped_64')} | | | | | | |"
        )
        for alg in dict.fromkeys(r["algorithm"] for r in mine):
            rows = [r for r in mine if r["algorithm"] == alg]
            tot = [r["attenuation_db"]["total"] for r in rows]
            frac = [
                100 * r["attenuation_db"]["total"] / r["bounds_db"]["fullband_causal_64"]
                for r in rows
            ]
            worst = min(min(r["attenuation_db"]["per_band"]) for r in rows)
            of_mapped = [
                100 * r["attenuation_db"]["total"] / r["bounds_db"]["delayless_mapped_64"]
                for r in rows
                if "delayless_mapped_64" in r["bounds_db"]
            ]
            mapped_txt = f" ({_span(of_mapped, '.0f')} of mapped)" if of_mapped else ""
            lines.append(
                f"| | {alg} | {_span(tot, '+.2f')} | {_span(frac, '.0f')}{mapped_txt} | "
                f"{sum(t < 0 for t in tot)} of {len(tot)} | {worst:+.2f} | "
                f"{np.median([r['ns_per_sample'] for r in rows]):,.0f} | "
                f"{rows[0]['adapted_parameters']} | "
                f"{np.median([r['converge_samples'] for r in rows]):,.0f} |"
            )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--seeds", nargs="+", type=int, default=list(range(5)))
    ap.add_argument("--algorithms", default=ALGORITHMS)
    ap.add_argument("--out", default="runs/compare_study")
    ap.add_argument("--root", default=".")
    ap.add_argument(
        "--mapped-only",
        action="store_true",
        help="compute only the delayless structure's own bound (mapped.json), run nothing",
    )
    ap.add_argument(
        "--merge",
        nargs="+",
        metavar="JSON",
        help="print the table of these study.json / mapped.json files instead of running",
    )
    args = ap.parse_args(argv)
    if args.merge:
        runs, bounds = [], {}
        for path in args.merge:
            data = json.loads(Path(path).read_text())
            runs += data.get("runs", [])
            for b in data.get("bounds", []):
                bounds[(b["case"], b["seed"])] = b["delayless_mapped_64"]
        for r in runs:
            if (r["case"], r["seed"]) in bounds:
                r["bounds_db"]["delayless_mapped_64"] = bounds[(r["case"], r["seed"])]
        print(summary(runs))
        return 0
    root = Path(args.root).resolve()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs: list[dict] = []
    mapped: list[dict] = []
    t0 = time.perf_counter()
    for case in args.cases:
        for seed in args.seeds:
            cfg = config(case, seed, root)
            if args.mapped_only:
                bound = mapped_bound(cfg)
                mapped.append({"case": case, "seed": seed, "delayless_mapped_64": bound})
                print(f"{case:<10} seed {seed}  delayless mapped bound {bound:+.2f} dB", flush=True)
                (out / "mapped.json").write_text(json.dumps({"bounds": mapped}, indent=1))
                continue
            res = compare(cfg, args.algorithms)
            for alg, row in res["algorithms"].items():
                runs.append({"case": case, "seed": seed, "algorithm": alg, **row})
                print(
                    f"{case:<10} seed {seed}  {alg:<10} {row['attenuation_db']['total']:+6.2f} dB"
                    f"  (64-tap bound {row['bounds_db']['fullband_causal_64']:+.2f})  "
                    f"bands {' '.join(f'{x:+.2f}' for x in row['attenuation_db']['per_band'])}"
                    f"  converged {row['converge_samples']:,}",
                    flush=True,
                )
            (out / "study.json").write_text(json.dumps({"runs": runs}, indent=1))
    if args.mapped_only:
        return 0
    table = summary(runs)
    (out / "table.txt").write_text(table + "\n")
    print(table)
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
