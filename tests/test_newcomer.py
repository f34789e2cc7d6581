"""The newcomer's first hour (issue 40), as a test: in a fresh clone, install as the README
says and type the README's commands in their order, each of which must succeed and leave
`git status --porcelain` empty.

The commands are the README's own: the lines of its shell blocks between
`<!-- newcomer:begin -->` and `<!-- newcomer:end -->` (comments dropped), run one after
another in one shell (so `. .venv/bin/activate` holds for the rest). Two changes only:
the fast tier's `pytest` stops at its first failure (`-x`; this test is slow, so the fast
tier leaves it out) and runs the tests that read the committed tree (`TREE_TESTS`; all of
it with REPRO_NEWCOMER_FULL_TIER=1), and a command with a scale placeholder
(`scale=<scale>` or `scale=SCALE`) runs once per committed scale. Every committed scale (one whose run folders
git tracks) is then rebuilt with `train=false` if the README did not already do so.

    pytest -q -m slow tests/test_newcomer.py      # 208 s on the loaded 2-core machine (install 73 s)
(the reading of the block is a fast test; the fresh clone is slow)
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- newcomer:begin -->", "<!-- newcomer:end -->"
PLACEHOLDER = re.compile(r"scale=(<scale>|SCALE|<s>)")
TREE_TESTS = "committed or readme or docs or generated or current or gitignore or status"
"""The fast tier's tests the newcomer test runs by default (`pytest -k`): those that compare
committed files with what they are generated from, or read the work tree (the kind the
main command broke: issue 40's item 3). The whole fast tier takes 10-20 minutes on 2 cores,
more than this test's budget; REPRO_NEWCOMER_FULL_TIER=1 runs all of it."""

FULL_TIER = os.environ.get("REPRO_NEWCOMER_FULL_TIER") == "1"

STEP_TIMEOUT_S = 1800
"""The most one command may take (the install is the longest: about 2 minutes)."""


def readme_commands(text: str) -> list[str]:
    """The commands of the README's newcomer block, in order: each line of its fenced shell
    blocks (or of the block, without fences), blank lines and comments dropped, a trailing
    `  # comment` cut."""
    if BEGIN not in text or END not in text:
        raise AssertionError(f"README.md has no newcomer block ({BEGIN} ... {END}): the commands a "
                             "newcomer types, in order")
    block = text.split(BEGIN, 1)[1].split(END, 1)[0]
    lines = block.splitlines()
    if any(line.strip().startswith("```") for line in lines):
        inside, kept = False, []
        for line in lines:
            if line.strip().startswith("```"):
                inside = not inside
                continue
            if inside:
                kept.append(line)
        lines = kept
    out = []
    for line in lines:
        line = re.sub(r"\s{2,}#.*$", "", line).strip()
        if line and not line.startswith("#"):
            out.append(line)
    return out


def committed_scales(root: Path) -> list[str]:
    """Scales whose run folders git tracks (results/<scale>/runs/...), in registry order."""
    from repro.registry.experiments import SCALES

    listed = subprocess.run(["git", "-C", str(root), "ls-files", "results"], capture_output=True,
                            text=True, check=True).stdout.split()
    found = {Path(p).parts[1] for p in listed if len(Path(p).parts) > 3 and Path(p).parts[2] == "runs"}
    return [s for s in SCALES if s in found]


def plan(commands: list[str], scales: list[str], full_tier: bool = FULL_TIER) -> list[str]:
    """The steps the test runs: the README's commands (a scale placeholder expanded per
    committed scale; pytest stops at its first failure, `-x`, and runs `TREE_TESTS` unless
    `full_tier`), then a train=false rebuild of each committed scale the README did not
    rebuild."""
    steps = []
    for command in commands:
        if PLACEHOLDER.search(command):
            steps += [PLACEHOLDER.sub(f"scale={s}", command) for s in scales]
            continue
        words = shlex.split(command)
        if words and (words[0] == "pytest" or words[:3] == ["python", "-m", "pytest"]):
            command += " -x" + ("" if full_tier else f" -k {shlex.quote(TREE_TESTS)}")
        steps.append(command)
    rebuilt = {m.group(1) for c in steps if "train=false" in c for m in [re.search(r"scale=(\w+)", c)] if m}
    steps += [f"snakemake --cores 2 --config scale={s} train=false" for s in scales if s not in rebuilt]
    return steps


def test_readme_commands_are_read_in_order():
    text = f"intro\n{BEGIN}\n```bash\npython3 -m venv .venv   # make it\n# a comment\n\nsnakemake x\n```\n{END}\n"
    assert readme_commands(text) == ["python3 -m venv .venv", "snakemake x"]
    assert plan(["pytest -q -m \"not slow\""], ["cpu"], full_tier=False)[0] == (
        f"pytest -q -m \"not slow\" -x -k '{TREE_TESTS}'")
    assert plan(["pytest -q -m \"not slow\"", "snakemake --cores 2 --config scale=<scale> train=false"],
                ["cpu", "gpu"], full_tier=True) == ["pytest -q -m \"not slow\" -x",
                                    "snakemake --cores 2 --config scale=cpu train=false",
                                    "snakemake --cores 2 --config scale=gpu train=false"]
    assert plan(["snakemake --cores 2 --config scale=cpu train=false"], ["cpu", "gpu"])[-1] == \
        "snakemake --cores 2 --config scale=gpu train=false"
    with pytest.raises(AssertionError, match="no newcomer block"):
        readme_commands("no block")


def _newcomer_env() -> dict[str, str]:
    """This environment less the test's own virtual environment: the newcomer's shell."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTEST_XDIST_WORKER", "PYTEST_CURRENT_TEST")
           and not k.startswith("PYTEST_")}
    venv = os.environ.get("VIRTUAL_ENV")
    if venv:
        env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                      if not p.startswith(venv))
    return env


@pytest.mark.slow
def test_a_newcomer_follows_the_readme_in_a_fresh_clone(tmp_path):
    commands = readme_commands((ROOT / "README.md").read_text())
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    steps = plan(commands, committed_scales(clone))
    assert any(s.startswith("snakemake") for s in steps), steps
    env = _newcomer_env()
    # One shell for every step, so that `. .venv/bin/activate` holds for the later ones.
    script = ["cd " + shlex.quote(str(clone))]
    for i, step in enumerate(steps):
        # A step that activates the environment runs in this shell, so the rest see it.
        run = step if "activate" in step else f"timeout {STEP_TIMEOUT_S} bash -c {shlex.quote(step)}"
        script += [f"echo '@@ step {i}: '{shlex.quote(step)}; start=$SECONDS",
                   f"{run} 2>&1",
                   "rc=$?",
                   "echo \"@@ rc $rc ($((SECONDS - start)) s)\"; git status --porcelain | sed 's/^/@@ dirty /'",
                   "[ $rc -eq 0 ] || exit $rc",
                   "[ -z \"$(git status --porcelain)\" ] || exit 3"]  # the first dirty step ends it
    done = subprocess.run(["bash", "-c", "\n".join(script)], env=env, capture_output=True, text=True,
                          timeout=STEP_TIMEOUT_S * (len(steps) + 1))
    log = done.stdout + done.stderr
    (tmp_path / "newcomer.log").write_text(log)
    current = None
    for line in log.splitlines():
        if line.startswith("@@ step "):
            current = line
        elif line.startswith("@@ rc "):
            assert line.startswith("@@ rc 0 "), f"{current} failed:\n{log[-6000:]}"
        elif line.startswith("@@ dirty "):
            raise AssertionError(f"{current} left the tree dirty: {line[9:]}\n(log: {tmp_path / 'newcomer.log'})")
    assert done.returncode == 0, log[-6000:]
    assert log.count("@@ rc 0 ") == len(steps), log[-6000:]
