"""The README's "On a CPU in an hour" numbers, read from the committed cpu-scale runs.

Per positive control (`experiments.FIGURES["cpu_controls"]`) and seed: the untrained easy
success (the evaluation before training), and the final success and easy success (the last
evaluation); per experiment of the cpu scale's figures: the decisions trained, the wall
time of its run (one vmapped seed group) and its compile time; and the elapsed time from
the first run's start to the last run's end; and the verdicts of the scale's analogue
claims from its claims.csv. Everything comes from run.json and metrics.csv of complete
runs (through paper_checks for the verdicts), so the README never holds a number no run
produced:

    python -m repro.cpu_summary                    # print the block
    python -m repro.cpu_summary --check README.md  # exit 1 when the README's block differs
    python -m repro.cpu_summary --write README.md  # replace the README's block
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
from pathlib import Path

from repro import contracts, experiments, runs

BEGIN = "<!-- cpu-summary:begin -->"
END = "<!-- cpu-summary:end -->"
SCALE = "cpu"


def _complete(scale: str, root) -> dict[tuple[str, int], runs.RunStatus]:
    found = {}
    for figure in experiments.figures_for(scale):
        for name in experiments.experiments_for(figure):
            for seed in experiments.seeds_for(name, scale):
                status = runs.inspect(contracts.run_dir(scale, name, seed, root))
                if status.state == "complete":
                    found[(name, seed)] = status
    return found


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


def _verdicts(root, scale: str) -> list[str]:
    """The analogue claims' verdicts from the scale's claims.csv (paper_checks), if written."""
    path = Path(contracts.claims_csv(scale, root))
    if not path.is_file():
        return []
    import csv

    with path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["claim"].startswith(f"{scale}_")]
    if not rows:
        return []
    out = ["", f"Analogue claims (`{path.as_posix()}`; `claims.md` beside it has the reasons):", "",
           "| claim | verdict | compared |", "|---|---|---|"]
    out += [f"| {r['summary']} | {r['verdict']} | {r['compared']} |" for r in rows]
    return out


def _span(text: str, path: str) -> tuple[int, int]:
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise SystemExit(f"{path}: needs exactly one {BEGIN} ... {END} block")
    return text.index(BEGIN) + len(BEGIN), text.index(END)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m repro.cpu_summary",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=contracts.RESULTS, help="results root")
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--check", metavar="FILE", help="exit 1 when FILE's block differs")
    what.add_argument("--write", metavar="FILE", help="replace FILE's block")
    args = parser.parse_args(argv)
    text = block(args.root)
    if not (args.check or args.write):
        print(text)
        return 0
    path = Path(args.check or args.write)
    page = path.read_text()
    a, b = _span(page, str(path))
    if args.check:
        if page[a:b].strip() != text.strip():
            print(f"{path}: the {BEGIN} block is stale: run python -m repro.cpu_summary "
                  f"--write {path}", file=sys.stderr)
            return 1
        return 0
    path.write_text(page[:a] + "\n" + text + "\n" + page[b:])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
