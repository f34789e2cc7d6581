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
