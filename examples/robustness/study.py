"""The robustness study: FREQ_SEPA on vibration it was not tuned on (see
``freqsep.application.robustness``), on the authors' models and the built-in drive, 5 seeds.

    python examples/robustness/study.py                     # the whole study, one table
    python examples/robustness/study.py --cases fan drift --seeds 0 --drives paper
    python examples/robustness/study.py --algorithm1        # mode = "sequential"
    python examples/robustness/study.py --held-out          # spectra nothing was tuned on

Every run uses the robust default (``schedule.mode = "tracking"``, ``regions.excitation =
"auto"``, a 20,000-sample listening phase, the supervisors), on the drive's own regions and
models; ``--algorithm1`` runs the paper's sequential schedule instead (still supervised).

Run from the project root (the authors' models are read from ../shared/data/aafc/Model.mat).
Writes the table and ``robustness.json`` (every figure of every run) to ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
import tomllib
from pathlib import Path

from freqsep.application import robustness as rb


def _value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=None, choices=[*rb.CASES, *rb.HELD_OUT])
    ap.add_argument(
        "--held-out",
        action="store_true",
        help="the held-out cases (rb.HELD_OUT: spectra nothing was tuned on), seeds 5 and 6",
    )
    ap.add_argument("--drives", nargs="+", default=list(rb.DRIVES), choices=list(rb.DRIVES))
    ap.add_argument("--seeds", nargs="+", type=int, default=None)
    ap.add_argument(
        "--samples", type=int, default=None, help="samples per run (default: the drive's)"
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config override for every run, e.g. schedule.mode=sequential",
    )
    ap.add_argument(
        "--algorithm1",
        action="store_true",
        help='schedule.mode = "sequential" (the paper\'s Algorithm 1)',
    )
    ap.add_argument("--out", default="runs/robustness")
    ap.add_argument("--root", default=".", help="the project root (default: the current folder)")
    args = ap.parse_args(argv)
    if args.cases is None:
        args.cases = list(rb.HELD_OUT if args.held_out else rb.CASES)
    if args.seeds is None:
        args.seeds = [5, 6] if args.held_out else list(range(5))
    overrides = dict(rb.ROBUST_DEFAULT)
    if args.algorithm1:
        overrides["schedule.mode"] = "sequential"
    for item in args.set:
        key, _, text = item.partition("=")
        overrides[key.strip()] = _value(text.strip())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(rb.HEADER, flush=True)
    t0 = time.perf_counter()
    results = rb.study(
        args.cases,
        args.drives,
        args.seeds,
        root=args.root,
        samples=args.samples,
        overrides=overrides,
        report=lambda r: print(rb.row(r), flush=True),
    )
    table = "\n".join([rb.HEADER, *map(rb.row, results), rb.summary(results)])
    print(rb.summary(results), f"({time.perf_counter() - t0:.0f} s)")
    (out / "table.txt").write_text(table + "\n")
    (out / "robustness.json").write_text(
        json.dumps(
            {
                "overrides": overrides,
                "runs": [dataclasses.asdict(r) | {"failures": r.failures()} for r in results],
            },
            indent=1,
        )
    )
    return 0 if all(not r.failures() for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
