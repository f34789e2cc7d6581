"""repro.pipeline.status: the README's status table, counted from run folders of known states, and
its --check / --write round trip; the committed README's table is the generated one."""

import math
from pathlib import Path

import pytest

from helpers import write_smoke_run as write
from repro import contracts
from repro.pipeline import status
from repro.registry.experiments import FIGURES, SCALES, figures_for

ROOT = Path(__file__).resolve().parents[1]
BUDGET = SCALES["smoke"].env_steps


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    write(root, "crl_4c_pd5", 0)                          # complete
    write(root, "crl_4c_pd5", 1, reward_last=math.nan)    # complete, diverged
    write(root, "crl_4c_raw", 0, steps=(0, BUDGET // 2))  # incomplete: short of the budget
    write(root, "crl_4c_pd1", 1, named_seed=0)            # invalid: run.json of another seed
    write(root, "ppo_1c_pd5", 0)                          # complete, in cpu_controls only
    write(root, "crl_4c_pd5", 7)                          # a seed no figure plans
    return root


def parse(markdown: str) -> dict[tuple[str, str], dict[str, str]]:
    lines = [line for line in markdown.splitlines() if line.startswith("| ")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    out = {}
    for line in lines[1:]:
        cells = dict(zip(header, (c.strip() for c in line.strip("|").split("|"))))
        out[(cells["scale"], cells["figure"])] = cells
    return out


def counts(cells, *names):
    return tuple(cells[n] for n in names)


NAMES = ("experiments", "seeds", "planned", "complete", "incomplete", "invalid", "absent", "diverged")


def test_rows_count_each_state(world):
    table = parse(status.table(world))
    assert {scale for scale, _ in table} == {"smoke"}  # gpu and paper have no run folders
    built = [f for f in figures_for("smoke") if f in FIGURES]  # not the cpu scales' figures
    assert "cpu_controls" not in built and "fig6" in built
    assert [fig for _, fig in table] == [*built, status.ALL, status.NOT_PLANNED]
    assert counts(table["smoke", "fig4"], *NAMES) == ("3", "2", "6", "2", "1", "1", "2", "1")
    assert counts(table["smoke", "fig7"], *NAMES) == ("4", "2", "8", "2", "0", "0", "6", "1")
    assert counts(table["smoke", "fig1"], *NAMES) == ("18", "2", "36", "2", "1", "0", "33", "1")
    assert counts(table["smoke", "fig8"], *NAMES) == ("12", "2", "24", "0", "0", "0", "24", "0")
    experiments = {e for f in built for e in FIGURES[f]}
    assert counts(table["smoke", status.ALL], *NAMES) == (
        str(len(experiments)), "2", str(2 * len(experiments)), "2", "1", "1",
        str(2 * len(experiments) - 4), "1")
    # ppo_1c_pd5 is a cpu_controls run, which the smoke scale does not build: not planned,
    # like the seed no figure plans
    assert counts(table["smoke", status.NOT_PLANNED], *NAMES) == ("2", "", "", "2", "0", "0", "", "0")


def test_no_runs_says_so(tmp_path):
    assert status.rows(tmp_path) == []
    assert status.table(tmp_path).endswith("No run folders yet.")


def test_check_and_write_round_trip(world, tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(f"# Title\n\nbefore\n\n{status.BLOCK.begin}\nold table\n{status.BLOCK.end}\n\nafter\n")
    args = ["--root", str(world)]
    assert status.main([*args, "--check", str(readme)]) == 1
    assert "--write" in capsys.readouterr().err
    assert status.main([*args, "--write", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith("# Title\n\nbefore\n\n") and text.endswith("\n\nafter\n")
    assert status.BLOCK.of(text) == status.table(world)
    assert status.main([*args, "--check", str(readme)]) == 0
    assert status.main(["--root", str(tmp_path / "empty"), "--check", str(readme)]) == 1


@pytest.mark.parametrize("text", ["no markers\n", f"{status.BLOCK.end}\n{status.BLOCK.begin}\n",
                                  f"{status.BLOCK.begin}\n{status.BLOCK.begin}\n{status.BLOCK.end}\n"])
def test_check_refuses_a_file_without_one_block(tmp_path, text, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(text)
    for flag in ("--check", "--write"):
        with pytest.raises(SystemExit) as exit_:
            status.main(["--root", str(tmp_path), flag, str(readme)])
        assert exit_.value.code == 2
        assert status.BLOCK.begin in capsys.readouterr().err
    assert readme.read_text() == text


def test_committed_readme_table_is_generated():
    text = (ROOT / "README.md").read_text()
    assert status.BLOCK.of(text) == status.table(ROOT / contracts.RESULTS), (
        "README.md's status table is stale: run `python -m repro.pipeline.status --write README.md`")


def test_in_a_git_tree_only_tracked_run_folders_count(tmp_path):
    """The fast tier failed after the README's main command: the table read the user's
    untracked results/smoke/ ("README.md's status table is stale")."""
    import subprocess

    repo = tmp_path / "repo"
    root = repo / contracts.RESULTS
    write(root, "crl_4c_pd5", 0)
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "committed run"], check=True)
    committed = status.table(root)
    write(root, "crl_4c_pd5", 1)  # the user's own run: untracked
    write(root, "ppo_1c_pd5", 0)
    assert status.table(root) == committed
    assert parse(committed)["smoke", "fig6"]["complete"] == "1"
    everything = {(r.scale, r.figure): r for r in status.rows(root, tracked=False)}
    assert everything["smoke", "fig6"].complete == 2
