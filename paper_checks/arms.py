"""Each arm's final performance at a scale, as the claims read it: per figure experiment, the
mean and sample sd over its complete seeds of the final-window mean (`stats.final_window`),
and n. The same numbers every verdict compares (`data.Results.arm`), in one table.

    python -m paper_checks.arms                        # the cpu3 table (easy success, success, reward)
    python -m paper_checks.arms --check docs/cpu.md    # exit 1 when docs/cpu.md's block differs
    python -m paper_checks.arms --write docs/cpu.md    # replace docs/cpu.md's cpu3-arms block
"""

from __future__ import annotations

import sys
from pathlib import Path

from repro import contracts, generated
from repro.registry.experiments import experiments_for, figures_for, get_scale

from .data import Results
from .stats import fmt

BLOCK = generated.Block("cpu3-arms")
DOC_METRICS = ("easy_success", "success", "reward")


def table(scale: str, metrics=DOC_METRICS, results_dir: str | Path = contracts.RESULTS) -> str:
    """A markdown table: one row per experiment of the scale's figures, one column per metric
    ("mean ± sd (n)", or the reason there is no value)."""
    results = Results(Path(results_dir), get_scale(scale))
    names = list(dict.fromkeys(e for f in figures_for(scale) for e in experiments_for(f)))
    lines = [f"Final window (the last evaluations the claims average), mean ± sd over seeds (n), "
             f"from the complete runs of `results/{scale}/runs/` (`python -m paper_checks.arms`):", "",
             "| experiment | " + " | ".join(metrics) + " |",
             "|---|" + "---:|" * len(metrics)]
    for name in names:
        cells = []
        for metric in metrics:
            found = results.arm(name, metric)
            arm = found.arm
            if arm is None:
                cells.append("no complete run")
            elif arm.log:
                cells.append(f"{fmt(arm.level)} (geometric, n={arm.n})")
            else:
                cells.append(f"{fmt(arm.mean)} ± {fmt(arm.std)} ({arm.n})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """The cpu3 table: print it, or --check / --write a page's cpu3-arms block
    (`repro.generated.main`)."""
    return generated.main(BLOCK, lambda root: table("cpu3", results_dir=root),
                          "python -m paper_checks.arms", __doc__.splitlines()[0],
                          contracts.RESULTS, argv)


if __name__ == "__main__":
    sys.exit(main())
