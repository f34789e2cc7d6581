"""The numbers of docs/cpu.md's `cpu` and `cpu3` sections, read from the committed runs.

Per positive control (`experiments.FIGURES["cpu_controls"]`) and seed: the untrained easy
success (the evaluation before training), and the final success and easy success (the last
evaluation); per experiment of the cpu scale's figures: the decisions trained, the wall
time of its run (one vmapped seed group) and its compile time; and the elapsed time from
the first run's start to the last run's end; and the verdicts of the scale's analogue
claims from its claims.csv. For the cpu3 scale (Figure 1's 3-cube PD-5 task), per run:
the final success, easy success and reward, the peak reward and whether the last reward is
within 20% of it, the wall time, device and commit; and its claims' verdicts. Everything
comes from run.json and metrics.csv of complete runs (through paper_checks for the verdicts), so the page never holds a number no run
produced:

    python -m repro.docgen.cpu_summary                    # print the block
    python -m repro.docgen.cpu_summary --check docs/cpu.md  # exit 1 when the page's block differs
    python -m repro.docgen.cpu_summary --write docs/cpu.md  # replace the page's block
    python -m repro.docgen.cpu_summary readme --write README.md  # the README's cpu3 line
"""

from __future__ import annotations

import csv
import datetime
import os
import sys
from pathlib import Path

from repro import contracts, generated
from repro.runs import done_rule
from repro.registry import experiments
from repro.pipeline import run_plan

BLOCK = generated.Block("cpu-summary")
SCALE = "cpu"
BLOCK3 = generated.Block("cpu3-summary")
SCALE3 = "cpu3"


def _complete(scale: str, root) -> dict[tuple[str, int], done_rule.RunStatus]:
    statuses = run_plan.survey(experiments.figures_for(scale), scale, root=root)
    return {key: status for key, status in statuses.items() if status.state == "complete"}


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min"


def block(root: str | os.PathLike = contracts.RESULTS, scale: str = SCALE) -> str:
    """The markdown block (without the markers)."""
    done = _complete(scale, root)
    if not done:
        return f"No complete run of the {scale} scale yet."
    lines = ["Positive controls (1 cube, PD-5): easy success before training and success / "
             "easy success at the last evaluation, per seed.", "",
             "| experiment | seed | decisions | untrained easy success | final success | "
             "final easy success |", "|---|---:|---:|---:|---:|---:|"]
    for name in experiments.FIGURES["cpu_controls"]:
        for seed in experiments.seeds_for(name, scale):
            status = done.get((name, seed))
            if status is None:
                lines.append(f"| {name} | {seed} | not run | | | |")
                continue
            first, last = status.metrics.rows[0], status.metrics.rows[-1]
            lines.append(f"| {name} | {seed} | {last['env_steps']:,} | {first['easy_success']:.3f} "
                         f"| {last['success']:.3f} | {last['easy_success']:.3f} |")
    lines += ["", "Training wall time per experiment (3 seeds as one vmapped program when "
              "run.json names a group; compile included):", "",
              "| figure | experiment | seeds | decisions per seed | wall | compile | device |",
              "|---|---|---:|---:|---:|---:|---|"]
    spans = []
    for figure in experiments.figures_for(scale):
        for name in experiments.experiments_for(figure):
            statuses = [done[(name, s)] for s in experiments.seeds_for(name, scale) if (name, s) in done]
            if not statuses:
                lines.append(f"| {figure} | {name} | 0 | | not run | | |")
                continue
            groups = {}  # a seed group's folders share `started`; each records its own wall_s
            for status in statuses:
                record = status.record
                start = datetime.datetime.fromisoformat(record["started"])
                kept = groups.get(record["started"])
                if kept is None or record["wall_s"] > kept[1]["wall_s"]:
                    groups[record["started"]] = (start, record)
            wall = sum(r["wall_s"] for _, r in groups.values())
            compile_s = sum(r.get("compile_s") or 0.0 for _, r in groups.values())
            for start, record in groups.values():
                spans.append((start, start + datetime.timedelta(seconds=record["wall_s"])))
            record = statuses[0].record
            device = record.get("device", {})
            where = f"{device.get('platform', '?')} ({device.get('host', '?')})"
            lines.append(f"| {figure} | {name} | {len(statuses)} | "
                         f"{statuses[0].metrics.rows[-1]['env_steps']:,} | {_minutes(wall)} | "
                         f"{_minutes(compile_s)} | {where} |")
    if spans:
        first, last = min(s for s, _ in spans), max(e for _, e in spans)
        busy = sum((e - s).total_seconds() for s, e in spans)
        commits = sorted({s.record.get("git", {}).get("commit", "?")[:12] for s in done.values()})
        lines += ["", f"Elapsed from the first run's start to the last run's end: "
                  f"{_minutes((last - first).total_seconds())} ({first:%Y-%m-%d %H:%M} to "
                  f"{last:%H:%M} UTC); the runs' wall times add up to {_minutes(busy)}. "
                  f"Commit(s): {', '.join(commits)}."]
    lines += _verdicts(root, scale)
    return "\n".join(lines)


def block3(root: str | os.PathLike = contracts.RESULTS, scale: str = SCALE3) -> str:
    """The cpu3 block (without the markers): one row per planned run, then the verdicts."""
    done = _complete(scale, root)
    lines = ["Per run (the last evaluation; peak = the best evaluation reward; holds = the last "
             f"reward within {experiments.PEAK_TOLERANCE:.0%} of the peak):", "",
             "| experiment | seed | decisions | success | easy success | reward | peak reward "
             "| holds | wall | device | commit |", "|---|---:|---:|---:|---:|---:|---:|---|---:|---|---|"]
    # each planned run once, though an arm may be in several of the scale's figures
    for name, seed in run_plan.planned_runs(experiments.figures_for(scale), scale):
        status = done.get((name, seed))
        if status is None:
            lines.append(f"| {name} | {seed} | not complete | | | | | | | | |")
            continue
        rows, record = status.metrics.rows, status.record
        last, peak = rows[-1], max(r["reward"] for r in rows)
        holds = experiments.holds_peak(last["reward"], peak)
        device = record.get("device", {})
        lines.append(
            f"| {name} | {seed} | {last['env_steps']:,} | {last['success']:.3f} | "
            f"{last['easy_success']:.3f} | {last['reward']:.1f} | {peak:.1f} | "
            f"{'yes' if holds else 'no'} | {_minutes(record['wall_s'])} | "
            f"{device.get('platform', '?')} ({device.get('host', '?')}) | "
            f"{record.get('git', {}).get('commit', '?')[:12]} |")
    return "\n".join(lines + _verdicts(root, scale))


def _verdicts(root, scale: str) -> list[str]:
    """The analogue claims' verdicts from the scale's claims.csv (paper_checks), if written."""
    path = Path(contracts.claims_csv(scale, root))
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["claim"].startswith(f"{scale}_")]
    if not rows:
        return []
    out = ["", f"Analogue claims (`{path.as_posix()}`; `claims.md` beside it has the reasons):", "",
           "| claim | verdict | compared |", "|---|---|---|"]
    out += [f"| {r['summary']} | {r['verdict']} | {r['compared']} |" for r in rows]
    return out


README_BLOCK = generated.Block("cpu3-verdicts")


HEADLINE_CLAIMS = {
    "cpu3_fig3_crl_pd5_easy_success_gt_raw": "PD-5 beats raw actions (CRL, easy success)",
    "cpu3_fig3_crl_pd5_reward_gt_raw": "PD-5 beats raw actions (CRL, reward)",
    "cpu3_fig6_r12_gt_r2": "r = 12 beats r = 2",
}
"""The claims the README names by verdict (the design card's two); claims.md has them all."""


def readme_line(root: str | os.PathLike = contracts.RESULTS, scale: str = SCALE3) -> str:
    """The README's line on the cpu3 scale: runs complete, the verdicts counted, and the
    headline claims' verdicts."""
    planned = run_plan.planned_runs(experiments.figures_for(scale), scale)
    done = _complete(scale, root)
    path = Path(contracts.claims_csv(scale, root))
    rows = []
    if path.is_file():
        with path.open(newline="") as f:
            rows = [r for r in csv.DictReader(f) if r["claim"].startswith(f"{scale}_")]
    head = (f"`{scale}` (the paper's 3-cube task, {experiments.budget_label(scale)}): "
            f"{len(done)} of {len(planned)} runs complete")
    if not rows:
        return head + "; no claims judged yet."
    counts = {}
    for r in rows:
        counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
    by_id = {r["claim"]: r["verdict"] for r in rows}
    named = [f"{words}: **{by_id[c]}**" for c, words in HEADLINE_CLAIMS.items() if c in by_id]
    tally = ", ".join(f"{n} {v}" for v, n in sorted(counts.items()))
    return (f"{head}; {len(rows)} claims: {tally}" + "".join(f"; {n}" for n in named)
            + f". Every verdict: [{path.as_posix()[:-4]}.md]({path.as_posix()[:-4]}.md).")


def blocks(root: str | os.PathLike = contracts.RESULTS) -> tuple[str, str]:
    return block(root), block3(root)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["readme"]:
        return generated.main(README_BLOCK, readme_line, "python -m repro.docgen.cpu_summary readme",
                              "the README's line on the cpu3 scale", contracts.RESULTS, argv[1:])
    return generated.main((BLOCK, BLOCK3), blocks, "python -m repro.docgen.cpu_summary",
                          __doc__.splitlines()[0], contracts.RESULTS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
