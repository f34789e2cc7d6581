"""docs/interfaces.md states signatures, fields and columns only in its generated section
(`python -m repro.docgen.interface_docs`), so a change of the code that the page does not follow
fails here."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from repro import contracts, generated
from repro.docgen import interface_docs

DOC = Path(__file__).resolve().parents[1] / "docs" / "interfaces.md"


def test_the_generated_section_is_current():
    done = subprocess.run([sys.executable, "-m", "repro.docgen.interface_docs", "--check", str(DOC)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]


def test_the_section_states_what_the_code_has():
    text = generated.Block("interfaces").of(DOC.read_text())
    assert "make_agent(cfg: PPOConfig, env: Env | None = None) -> Agent" in text
    assert "repro.stacking.make(task: Task | int | None = None, *fields" in text
    figure_row = next(line for line in text.splitlines() if line.startswith("| figure CSV"))
    assert all(f"`{c}`" in figure_row for c in contracts.FIGURE_COLUMNS) and "`diverged`" in figure_row
    assert "| `auto_reset` |" in text and "| `raw_steps_per_chunk` |" in text


def test_a_stale_section_fails_the_check(tmp_path):
    stale = tmp_path / "interfaces.md"
    stale.write_text(DOC.read_text().replace("`diverged`", "`divergence`", 1))
    done = subprocess.run([sys.executable, "-m", "repro.docgen.interface_docs", "--check", str(stale)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 1 and "--write" in done.stderr


def test_signatures_show_annotations_and_defaults():
    def example(a: int, *rest, key: str = "x", flag=False, **more) -> None:
        pass

    assert interface_docs.signature(example, "f") == (
        "f(a: int, *rest, key: str = 'x', flag=False, **more) -> None")
