"""python -m paper_checks.power [--worlds 4000] [--world-draws 200] [--seed 0] [--out power.csv]

How often the rule of `paper_checks` reads SUPPORTED / CONTRADICTED in synthetic worlds
with realistic seed-to-seed spread, at the paper's and the gpu scale's seed counts.

Two kinds of rows:

- single comparisons ("beats", "above"): each world draws every seed's final success as
  mean x (1 + spread x N(0, 1)), kept in [0, 1], judged with the floor of 384 evaluation
  episodes (3 evaluations of 128);
- whole worlds: every claim of `claims.CLAIMS` judged at once, as `judge_all` judges run
  folders (the same functions: `claims.test_claim`, `claims.learned`,
  `claims.family_rule`), in the paper's world (`PAPER_WORLD`), in a null world where no
  arm differs (`NULL_WORLD`) and at the gpu scale's 2 seeds. There a seed's success is
  binomial over its evaluation episodes around its own rate.

The spread (a coefficient of variation) runs over 25-50% (docs/statistics.md says why);
StableCRL-Scaled, whose "higher variance" the paper reports, has `SCALED_SPREAD`. The
table is what docs/statistics.md quotes; the tests assert its key rows and that the
printed table equals the docs'.
"""

from __future__ import annotations

import argparse
import io
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from repro.registry.experiments import FIGURES, get_experiment, get_scale, seeds_for

from . import stats
from .claims import Summary, claims_for, family_rule, learned, speedup_outcome, test_claim
from .stats import CONTRADICTED, NOT_SHOWN, NOT_TESTABLE, RULE, SUPPORTED, Rule, decide, one_sample, welch

SPREADS = (0.25, 0.3, 0.4, 0.5)
HEADLINE = (0.6, 0.01)
"""StableCRL's success against CRL's "near zero" (Figure 1): the paper's headline effect."""
EPISODES = 128 * 3
"""Evaluation episodes behind one seed's final success at the paper scale (3 x 128)."""
SCALED_SPREAD = 0.6
"""Relative seed spread of StableCRL-Scaled in the synthetic worlds (Figure 8: "higher
variance"; some of its 10 seeds fail where others succeed)."""
EXPERIMENTS = sorted({e for exps in FIGURES.values() for e in exps})


def draw(rng: np.random.Generator, mean: float, spread: float, n: int, worlds: int) -> np.ndarray:
    """(worlds, n) final values: mean x (1 + spread x N(0, 1)), clipped to [0, 1]."""
    return np.clip(mean * (1.0 + spread * rng.standard_normal((worlds, n))), 0.0, 1.0)


def _rate(x: np.ndarray, episodes: int = EPISODES) -> Summary:
    mean, sd = stats.safe_mean_std(x)
    return Summary(mean, sd, x.shape[-1], stats.floor_sd("success", mean, episodes, 1))


def beats(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rule's per-claim outcome of "a beats b" in each world (rows), with the floor."""
    sa, sb = _rate(a), _rate(b)
    e = welch(sa.mean, sa.sd, sa.n, sb.mean, sb.sd, sb.n, sa.floor, sb.floor)
    return decide(e, lo=0.0).outcome


def above(a: np.ndarray, bound: float) -> np.ndarray:
    """The rule's per-claim outcome of "mean(a) > bound" in each world, with the floor."""
    sa = _rate(a)
    return decide(one_sample(sa.mean, sa.sd, sa.n, sa.floor), lo=bound).outcome


# -- whole worlds -------------------------------------------------------------------------


def _base(name: str, **values) -> dict[str, float]:
    out = {"reward": 0.5, "success": 0.0, "easy_success": 0.0}
    if get_experiment(name).agent == "crl":
        out.update(critic_accuracy=0.5, shortcut_accuracy=0.5, distance_ratio=5.0)
    out.update(values)
    return out


def paper_world() -> dict[str, dict[str, float]]:
    """Final value of every experiment and metric, in a world where the paper is right."""
    settings = {
        "ppo_4c_raw": dict(reward=0.2),
        "ppo_4c_pd1": dict(reward=0.4, easy_success=0.1),
        "ppo_4c_pd5": dict(reward=0.6, easy_success=0.5, success=0.3),
        "ppo_3c_raw": dict(success=0.3),
        "crl_4c_raw": dict(reward=0.2, distance_ratio=150.0, shortcut_accuracy=0.99, critic_accuracy=0.95),
        "crl_4c_pd1": dict(reward=0.4, easy_success=0.05, distance_ratio=9.0, shortcut_accuracy=0.6,
                           critic_accuracy=0.7),
        "crl_4c_pd5": dict(reward=0.6, easy_success=0.1, distance_ratio=2.0, shortcut_accuracy=0.3,
                           critic_accuracy=0.5),
        "crl_4c_pd5_res16x256": dict(reward=0.55),
        "crl_4c_pd5_res32x1024": dict(reward=0.55),
        "crl_4c_pd5_r2": dict(easy_success=0.12),
        "crl_4c_pd5_r6": dict(easy_success=0.4),
        "crl_4c_pd5_r12": dict(easy_success=0.6),
        "crl_4c_pd5_r48": dict(easy_success=0.6),
        "crl_4c_pd5_ent001": dict(easy_success=0.15),
        "stablecrl_4c_pd5": dict(easy_success=0.8, success=0.6),
        "stablecrl_3c_pd5": dict(success=0.9),
        "ppo_3c_pd5": dict(success=0.4),
        "stablecrl_5c_pd5": dict(success=0.5),
        "ppo_5c_pd5": dict(success=0.5),
        "stablecrl_3c_raw": dict(success=0.5),
        "stablecrl_4c_raw": dict(success=0.5),
        "stablecrl_scaled_5c_raw": dict(success=0.1),
        "stablecrl_scaled_6c_pd5": dict(success=0.2),
        "stablecrl_6c_pd5": dict(success=0.02),
        "stablecrl_scaled_4c_pd5": dict(success=0.4),
        "stablecrl_scaled_4c_raw": dict(success=0.3),
        "stablecrl_scaled_5c_pd5": dict(success=0.3),
        "stablecrl_5c_raw": dict(success=0.0),
    }
    return {name: _base(name, **settings.get(name, {})) for name in EXPERIMENTS}


def null_world() -> dict[str, dict[str, float]]:
    """Every arm the same (and learning: its reward rises from 0): no directional claim holds."""
    return {name: _base(name, success=0.4, easy_success=0.4) for name in EXPERIMENTS}


def nothing_learns_world() -> dict[str, dict[str, float]]:
    """Every agent stuck at its untrained start: no success, chance-level critics."""
    return {name: _base(name, reward=0.3, critic_accuracy=0.01, shortcut_accuracy=0.5,
                        distance_ratio=1.0) for name in EXPERIMENTS}


def spreads(base: float, scaled: float = SCALED_SPREAD) -> dict[str, float]:
    """Relative seed spread per experiment: `base`, and `scaled` for StableCRL-Scaled."""
    return {e: (scaled if e.startswith("stablecrl_scaled") else base) for e in EXPERIMENTS}


PAPER_RATIOS = {"fig2_ppo_3c_speedup": 16.0, "fig2_crl_8c_speedup": 8.7}
"""The paper's Figure 2 ratios: a paper world's benchmark."""


def draw_world(world, spread, scale: str, worlds: int, rng: np.random.Generator, evals: int,
               experiments=None) -> dict[tuple[str, str], np.ndarray]:
    """Per (experiment, metric) a (worlds, seeds) array of seeds' final values.

    Rates: each seed's own rate is mean x (1 + spread x N(0, 1)) in [0, 1], observed as a
    binomial count over its `evals` x eval_episodes episodes; accuracies the same without
    the binomial; ratios mean x exp(spread x N(0, 1)); reward mean x (1 + spread x N)."""
    episodes = get_scale(scale).eval_episodes * evals
    out = {}
    for name in experiments or world:
        n = len(seeds_for(name, scale))
        for metric, mean in world[name].items():
            z = rng.standard_normal((worlds, n))
            s = spread[name]
            if metric in stats.LOG_METRICS:
                x = mean * np.exp(s * z)
            elif metric in stats.RATE_METRICS:
                x = rng.binomial(episodes, np.clip(mean * (1 + s * z), 0.0, 1.0)) / episodes
            elif metric in stats.ACCURACY_METRICS:
                x = np.clip(mean * (1 + s * z), 0.0, 1.0)
            else:
                x = mean * (1 + s * z)
            out[name, metric] = x
    return out


def _summary(metric: str, x: np.ndarray, episodes: int, evals: int) -> Summary:
    mean, sd = stats.safe_mean_std(stats.on_scale(metric, x))
    return Summary(mean, sd, x.shape[-1], stats.floor_sd(metric, mean, episodes, evals))


def judge_draws(final, start, scale: str, evals: int, claims=None, rule: Rule = RULE,
                ratios=None) -> np.ndarray:
    """(worlds, claims) verdicts of `claims` (default: those of `scale`) on drawn worlds,
    by the functions `judge_all` uses; `start` holds the first evaluations (controls).
    Figure 2's claims read `ratios` (claim id -> mjx / host), NOT TESTABLE without."""
    claims = claims_for(scale) if claims is None else claims
    episodes = get_scale(scale).eval_episodes
    worlds = next(iter(final.values())).shape[0]
    summ = {}

    def s(table, exp, metric, ev):
        key = (id(table), exp, metric)
        if key not in summ:
            summ[key] = _summary(metric, table[exp, metric], episodes, ev)
        return summ[key]

    out = np.full((worlds, len(claims)), NOT_TESTABLE, dtype=object)
    p = np.full((worlds, len(claims)), np.nan)
    pc = np.full((worlds, len(claims)), np.nan)
    member = np.zeros((worlds, len(claims)), dtype=bool)
    for i, c in enumerate(claims):
        if c.kind == "speedup":
            if ratios and c.id in ratios:
                out[:, i] = speedup_outcome(c, ratios[c.id])[0]
            continue
        t = test_claim(c, s(final, c.a, c.metric, evals), s(final, c.b, c.metric, evals) if c.b else None, rule)
        ok = np.zeros(worlds, dtype=bool)
        for e in c.control.experiments:
            st = s(start, e, c.control.metric, 1) if c.control.above is None else None
            ok |= learned(c.control, s(final, e, c.control.metric, evals), st, rule).outcome == SUPPORTED
        out[:, i] = np.where(ok, t.outcome, NOT_SHOWN)
        p[:, i], pc[:, i] = t.p, t.p_contra
        member[:, i] = c.directional & ok & ~np.isnan(t.p)
    decided, _, _ = family_rule(out, p, pc, member, rule)
    return decided.astype(str)


def simulate(world, spread, scale: str = "paper", worlds: int = 1000, seed: int = 0, evals: int | None = None,
             flat: bool = False, rule: Rule = RULE, claims=None, ratios=None) -> np.ndarray:
    """(worlds, claims) verdicts in `worlds` draws of `world`; `flat`: nothing moves from
    its first evaluation (start = final), else every curve starts at 0."""
    rng = np.random.default_rng(seed)
    evals = evals or min(RULE.final_evals, _window(scale))
    final = draw_world(world, spread, scale, worlds, rng, evals)
    start = final if flat else {k: np.zeros_like(v) for k, v in final.items()}
    return judge_draws(final, start, scale, evals, claims, rule, ratios)


def _window(scale: str) -> int:
    """Evaluations in the final window of a scale's evenly spaced evaluations."""
    sc = get_scale(scale)
    steps = [sc.env_steps * i / (sc.num_evals - 1) for i in range(sc.num_evals)]
    return len(stats.final_window(steps, steps))


def world_rows(worlds: int, seed: int) -> list[dict]:
    """The whole-world rows of the table."""
    rows = []
    directional = np.array([c.directional for c in claims_for("paper")])
    m = len(directional)
    for k, spread in enumerate(SPREADS):
        v = simulate(paper_world(), spreads(spread), "paper", worlds, seed + k, ratios=PAPER_RATIOS)
        rows.append(dict(scenario=f"paper world, mean SUPPORTED of {m} claims", spread=spread, n_a=3, n_b=3,
                         supported=float(np.mean(np.sum(v == SUPPORTED, axis=1))),
                         contradicted=float(np.mean(np.any(v == CONTRADICTED, axis=1)))))
        v = simulate(paper_world(), spreads(spread), "gpu", worlds, seed + 10 + k, ratios=PAPER_RATIOS)
        rows.append(dict(scenario=f"paper world at the gpu scale, mean SUPPORTED of {m}", spread=spread,
                         n_a=2, n_b=2, supported=float(np.mean(np.sum(v == SUPPORTED, axis=1))),
                         contradicted=float(np.mean(np.any(v == CONTRADICTED, axis=1)))))
        for rule, name in ((RULE, "null world, any directional claim SUPPORTED"),
                           (replace(RULE, multiplicity="none"),
                            "null world, each claim at 5% (no family rule), any directional SUPPORTED")):
            v = simulate(null_world(), spreads(spread, spread), "paper", worlds, seed + 20 + k, rule=rule)
            rows.append(dict(scenario=name, spread=spread, n_a=3, n_b=3,
                             supported=float(np.mean(np.any(v[:, directional] == SUPPORTED, axis=1))),
                             contradicted=float(np.mean(np.any(v[:, directional] == CONTRADICTED, axis=1)))))
    return rows


WORLDS = 4000
"""Draws per row of single comparisons (Monte Carlo standard error <= 0.008)."""
WORLD_DRAWS = 200
"""Draws per row of whole worlds (each judges every claim; standard error of a mean count
about 0.3, of a rate about 0.015)."""


def table(worlds: int = WORLDS, seed: int = 0, world_draws: int = WORLD_DRAWS) -> pd.DataFrame:
    """The power table: single comparisons over `worlds` draws, whole worlds over
    `world_draws` draws."""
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
    rows += world_rows(world_draws, seed)
    return pd.DataFrame(rows)


def markdown(t: pd.DataFrame) -> str:
    """The table as docs/statistics.md shows it: a row per scenario and seed count, a
    column per spread (SUPPORTED rate, or mean count for whole worlds; CONTRADICTED where
    the scenario is about it)."""
    cols = sorted(set(t.spread))
    lines = ["| scenario | seeds | " + " | ".join(f"s = {c:.0%}" for c in cols) + " |",
             "| --- | --- | " + " | ".join("---" for _ in cols) + " |"]
    keys = list(dict.fromkeys(zip(t.scenario, t.n_a, t.n_b)))
    for scenario, na, nb in keys:
        rows = t[(t.scenario == scenario) & (t.n_a == na) & (t.n_b == nb)].set_index("spread")
        contra = scenario.startswith("reversed")
        seeds = f"{na} vs {nb}" if nb else str(na)
        cells = []
        for c in cols:
            r = rows.loc[c]
            if scenario.startswith("paper world"):
                cells.append(f"{r.supported:.1f} ({r.contradicted:.2f})")
            else:
                cells.append(f"{(r.contradicted if contra else r.supported):.3f}")
        what = "CONTRADICTED" if contra else ("SUPPORTED (any CONTRADICTED)" if scenario.startswith(
            "paper world") else "SUPPORTED")
        lines.append(f"| {scenario}: {what} | {seeds} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_checks.power", description=__doc__.splitlines()[2])
    parser.add_argument("--worlds", type=int, default=WORLDS)
    parser.add_argument("--world-draws", type=int, default=WORLD_DRAWS,
                        help=f"draws of whole worlds per row (default {WORLD_DRAWS})")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="also write the table as CSV")
    parser.add_argument("--docs", type=Path, help="also regenerate the generated tables of this "
                        "markdown file (docs/statistics.md: the power table and the claims table)")
    args = parser.parse_args(argv)
    if args.worlds < 100 or args.world_draws < 10:
        parser.error(f"--worlds must be at least 100 and --world-draws 10, got {args.worlds}, "
                     f"{args.world_draws}")
    t = table(args.worlds, args.seed, args.world_draws)
    text = markdown(t)
    print(text, end="")
    if args.docs:
        from .tables import write_docs

        write_docs(args.docs, text)
    if args.out:
        from repro.atomic import atomic_write_text

        buf = io.StringIO()
        t.to_csv(buf, index=False, float_format="%.4f")
        atomic_write_text(args.out, buf.getvalue())
    return 0


if __name__ == "__main__":
    sys.exit(main())
