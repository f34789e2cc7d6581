"""docs/statistics.md's episodes per evaluation are the registry's (issue 40: it said 128 per
evaluation where the CPU scales evaluate 64)."""

from pathlib import Path

from paper_checks import tables
from repro.registry.experiments import SCALES

DOC = Path(__file__).resolve().parents[1] / "docs" / "statistics.md"


def test_the_episode_floor_table_is_generated():
    assert tables.doc_block(DOC.read_text(), "episode-floor") == tables.episode_floor_table(), (
        "regenerate: python -m paper_checks.power --docs docs/statistics.md")


def test_every_scale_has_its_own_episodes():
    block = tables.episode_floor_table()
    for scale in SCALES.values():
        row = next(line for line in block.splitlines() if line.startswith(f"| `{scale.name}` |"))
        assert row.split(" | ")[1] == str(scale.eval_episodes)
    assert "128 per evaluation x" not in DOC.read_text()


def test_write_docs_keeps_the_block(tmp_path):
    copy = tmp_path / "statistics.md"
    copy.write_text(DOC.read_text().replace(tables.episode_floor_table(), "stale\n"))
    tables.write_docs(copy)
    assert tables.doc_block(copy.read_text(), "episode-floor") == tables.episode_floor_table()
