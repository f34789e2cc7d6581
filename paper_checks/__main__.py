"""python -m paper_checks --scale SCALE --results-dir results --out results/SCALE/claims.csv

Judges every claim of the paper on the results of one scale, writes claims.csv and
claims.md (beside it: the verdicts first, then every judged claim, the NOT TESTABLE ones in
an appendix) atomically, and prints claims.md. Exits 0 whatever the verdicts
(a CONTRADICTED claim is a finding for the report, not a broken pipeline) unless
--strict is given, which exits 1 on any CONTRADICTED claim.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from repro import contracts
from repro.pipeline import run_plan
from repro.registry.experiments import SCALES

from . import tables
from .claims import judge_all
from .stats import CONTRADICTED, RULE


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_checks",
                                     description=__doc__.split("\n\n", 1)[1].strip(),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scale", required=True, choices=sorted(SCALES))
    parser.add_argument("--results-dir", default=contracts.RESULTS, type=Path)
    parser.add_argument("--out", type=Path, help="claims.csv path (default RESULTS_DIR/SCALE/claims.csv)")
    parser.add_argument("--bench", type=Path, help="throughput table (default RESULTS_DIR/bench/sps.csv)")
    parser.add_argument("--strict", action="store_true", help=f"exit 1 if any claim is {CONTRADICTED}")
    parser.add_argument("--seeds", type=int, help="seeds per experiment, as the pipeline's `seeds` "
                        f"(1-{run_plan.MAX_SEEDS}; default: the scale's plan); seeds beyond them are not read")
    args = parser.parse_args(argv)
    if args.seeds is not None and not 1 <= args.seeds <= run_plan.MAX_SEEDS:
        parser.error(f"--seeds must be 1 <= seeds <= {run_plan.MAX_SEEDS}, got {args.seeds}")

    out = args.out or Path(contracts.claims_csv(args.scale, args.results_dir))
    verdicts = judge_all(args.results_dir, args.scale, RULE, bench=args.bench, seeds=args.seeds)
    md = tables.write(verdicts, out, args.scale, RULE)
    print(tables.to_markdown(verdicts, args.scale, RULE))
    print(f"wrote {out} and {md}", file=sys.stderr)
    if args.strict and any(v.verdict == CONTRADICTED for v in verdicts):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
