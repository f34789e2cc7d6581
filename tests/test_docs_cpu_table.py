"""docs/cpu.md's CPU table is the output of `python benchmarks/cpu_table.py --per-cpu` on the
committed CSVs, never numbers typed by hand."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_docs_cpu_table_is_generated_from_the_committed_csvs():
    readme = (ROOT / "docs/cpu.md").read_text()
    begin, end = "<!-- cpu-table:begin -->\n", "<!-- cpu-table:end -->"
    block = readme[readme.index(begin) + len(begin):readme.index(end)]
    out = subprocess.run([sys.executable, "benchmarks/cpu_table.py", "--per-cpu"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=True).stdout
    assert block.strip() == out.strip(), (
        "docs/cpu.md's CPU table is stale: paste the output of `python benchmarks/cpu_table.py --per-cpu`")


def test_ppo_sweep_table_and_csv_are_generated_from_the_sweep_runs():
    """docs/cpu.md's ppo-sweep block and results/bench/ppo_cpu_batch_sweep.csv are what
    `python benchmarks/ppo_cpu_batch_sweep.py summarize --write docs/cpu.md` makes of the
    committed sweep run folders (results/bench/ppo_batch_sweep/) and cpu runs."""
    import pandas as pd

    check = subprocess.run([sys.executable, "benchmarks/ppo_cpu_batch_sweep.py", "summarize",
                            "--check", "docs/cpu.md"], cwd=ROOT, capture_output=True, text=True,
                           timeout=120)
    assert check.returncode == 0, check.stderr[-2000:]
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import ppo_cpu_batch_sweep as sweep
    finally:
        sys.path.pop(0)
    committed = pd.read_csv(sweep.CSV)
    rebuilt = sweep.rows()
    assert len(rebuilt) == len(committed) > 0
    pd.testing.assert_frame_equal(rebuilt.reset_index(drop=True), committed, check_dtype=False)


def test_the_cpu3_ppo_sweep_block_is_generated_from_the_sweep_csv():
    """docs/cpu.md's ppo-cpu3-sweep block is what `python benchmarks/ppo_issue42_summary.py
    table` makes of results/bench/ppo_cpu3_sweep.csv; the CSV has a row per sweep folder."""
    check = subprocess.run([sys.executable, "benchmarks/ppo_issue42_summary.py", "table", "--check",
                            "docs/cpu.md"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stderr[-2000:]
    import csv

    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from ppo_issue42_summary import variant_of
    finally:
        sys.path.pop(0)
    with open(ROOT / "results/bench/ppo_cpu3_sweep.csv", newline="") as f:
        variants = {r["variant"] for r in csv.DictReader(f)}
    folders = {variant_of(p.name) for p in (ROOT / "results/bench/ppo_cpu3_sweep").iterdir() if p.is_dir()}
    assert variant_of("e1280_u40_m4_x2_seed3") == variant_of("e1280_u40_m4_x2") == "e1280_u40_m4_x2"
    assert folders and folders <= variants, sorted(folders - variants)


def test_the_authors_ppo_side_by_side_is_generated_from_the_runs(tmp_path):
    """results/bench/ppo_authors_side_by_side.csv and docs/agents_reference.md's table are what
    benchmarks/ppo_authors_side_by_side.py makes of the authors' per-iteration CSV and our
    run folders: 8 iterations of each of the three."""
    out = tmp_path / "side.csv"
    made = subprocess.run([sys.executable, "benchmarks/ppo_authors_side_by_side.py", "--out", str(out),
                           "--markdown"], cwd=ROOT, capture_output=True, text=True, timeout=120, check=True)
    assert out.read_text() == (ROOT / "results/bench/ppo_authors_side_by_side.csv").read_text()
    rows = [line for line in made.stdout.splitlines() if line.startswith("| ")]
    reference = (ROOT / "docs/agents_reference.md").read_text()
    assert len(rows) == 2 + 8 and all(row in reference for row in rows)
    assert all(" - " not in row for row in rows[2:]), "an iteration is missing on one side"
