"""python -m paper_checks.power [--worlds 20000] [--seed 0] [--out power.csv]

How often the rule of `paper_checks.stats` reads SUPPORTED / CONTRADICTED in synthetic
worlds with realistic seed-to-seed spread, at the paper's and the gpu scale's seed counts.
Each world draws every seed's final success as mean x (1 + spread x N(0, 1)), kept in
[0, 1]; the spread (a coefficient of variation) runs over 30-50% (docs/statistics.md
says why). The table is what docs/statistics.md quotes; the tests assert its key rows.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from .stats import CONTRADICTED, SUPPORTED, decide, one_sample, welch

SPREADS = (0.3, 0.4, 0.5)
HEADLINE = (0.6, 0.01)
"""StableCRL's success against CRL's "near zero" (Figure 1): the paper's headline effect."""


def draw(rng: np.random.Generator, mean: float, spread: float, n: int, worlds: int) -> np.ndarray:
    """(worlds, n) final values: mean x (1 + spread x N(0, 1)), clipped to [0, 1]."""
    return np.clip(mean * (1.0 + spread * rng.standard_normal((worlds, n))), 0.0, 1.0)


def beats(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rule's outcome of "a beats b" in each world (rows)."""
    e = welch(a.mean(1), a.std(1, ddof=1), a.shape[1], b.mean(1), b.std(1, ddof=1), b.shape[1])
    return decide(e, lo=0.0).outcome


def above(a: np.ndarray, bound: float) -> np.ndarray:
    """The rule's outcome of "mean(a) > bound" in each world."""
    return decide(one_sample(a.mean(1), a.std(1, ddof=1), a.shape[1]), lo=bound).outcome


def table(worlds: int = 20000, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    scenarios = [
        ("StableCRL 0.6 > CRL 0.01 (headline)", HEADLINE, 3, 3),
        ("StableCRL 0.6 > CRL 0.01 (headline)", HEADLINE, 2, 2),
        ("0.6 > 0.2 (three times higher)", (0.6, 0.2), 3, 3),
        ("reversed headline: 0.01 > 0.6", HEADLINE[::-1], 3, 3),
        ("null: 0.4 > 0.4", (0.4, 0.4), 3, 3),
        ("null: 0.4 > 0.4", (0.4, 0.4), 10, 3),
        ("null: 0.4 > 0.4", (0.4, 0.4), 2, 2),
    ]
    for spread in SPREADS:
        for name, (ma, mb), na, nb in scenarios:
            out = beats(draw(rng, ma, spread, na, worlds), draw(rng, mb, spread, nb, worlds))
            rows.append(dict(scenario=name, spread=spread, n_a=na, n_b=nb,
                             supported=float(np.mean(out == SUPPORTED)),
                             contradicted=float(np.mean(out == CONTRADICTED))))
        for n in (10, 2):
            out = above(draw(rng, 0.1, spread, n, worlds), 0.02)
            rows.append(dict(scenario="StableCRL-Scaled 0.1 > 0.02 (progress)", spread=spread, n_a=n,
                             n_b=0, supported=float(np.mean(out == SUPPORTED)),
                             contradicted=float(np.mean(out == CONTRADICTED))))
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_checks.power", description=__doc__.splitlines()[2])
    parser.add_argument("--worlds", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="also write the table as CSV")
    args = parser.parse_args(argv)
    if args.worlds < 100:
        parser.error(f"--worlds must be at least 100, got {args.worlds}")
    t = table(args.worlds, args.seed)
    buf = io.StringIO()
    t.to_markdown(buf, index=False, floatfmt=".3f") if _has_tabulate() else t.to_string(buf, index=False)
    print(buf.getvalue())
    if args.out:
        from repro.atomic import atomic_write_text

        atomic_write_text(args.out, t.to_csv(index=False, float_format="%.4f"))
    return 0


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    sys.exit(main())
