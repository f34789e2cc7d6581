"""How the tests drive the package from outside: `repro`'s command line in-process,
Snakemake in a temporary copy of the workflow files (so that no test sees, locks or writes
the repository's own results/), and run folders of known states at the smoke scale
(`write_smoke_run`). Imported as a module (`import helpers`): pytest puts tests/ on sys.path.
"""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
WORKFLOW_FILES = ["Snakefile", "rules", "config", "report", "envs", "slurm", "profiles", "paper_checks"]
"""What a workflow copy holds: the package itself is installed."""
SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))


def run_cli(capsys, *argv) -> tuple[int, str]:
    """(exit status, stderr) of `repro ARGV` run in this process; a usage error's
    SystemExit counts as its status."""
    from repro import cli  # here: the Snakemake tests need not import the command line

    try:
        code = cli.main(list(argv))
    except SystemExit as exit_:
        code = exit_.code
    return code, capsys.readouterr().err


def write_smoke_run(root, experiment, seed, steps=None, reward_last=0.5, named_seed=None) -> str:
    """A run folder of the smoke scale under the results root `root`, published by
    `repro.runs.folder.RunFolder.write_run`: its evaluations at `steps` (default: 0, half the
    budget and the budget, a complete run; stopping short, an incomplete one); `named_seed`
    makes run.json name another seed (invalid)."""
    from repro import contracts  # here: the Snakemake tests need not import the package
    from repro.registry.experiments import SCALES
    from repro.runs.folder import RunFolder

    if steps is None:
        budget = SCALES["smoke"].env_steps
        steps = (0, budget // 2, budget)

    rows = [{"env_steps": s, "raw_steps": 5 * s, "reward": reward_last if i == len(steps) - 1 else 0.1,
             "success": 0.0, "easy_success": 0.0, "sps": None if i == 0 else 100.0}
            for i, s in enumerate(steps)]
    folder = contracts.run_dir("smoke", experiment, seed, root)
    identity = contracts.Identity("smoke", experiment, seed if named_seed is None else named_seed)
    RunFolder(folder, identity).write_run(rows)
    return folder


def kill_once_written(command: list[str], env: dict, path: Path, timeout_s: float = 1800) -> tuple[int, str]:
    """Start `command`, SIGKILL it as soon as `path` exists (a run's first checkpoint: what a
    preemption does); (its exit status, its stderr). A run that ends first is not killed."""
    import signal
    import time

    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout_s
    while not path.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
    _, stderr = proc.communicate()
    return proc.returncode, stderr


def copy_workflow(dest: Path) -> Path:
    """A copy of the workflow files in `dest` whose .jax_cache/ is a link to the
    repository's, so that its train jobs load the programs the suite compiled already (the
    folder conftest.py points every process of the suite at)."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in WORKFLOW_FILES:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
        elif src.exists():
            shutil.copy2(src, dest / name)
    cache = REPO / ".jax_cache"
    cache.mkdir(exist_ok=True)
    (dest / ".jax_cache").symlink_to(cache)
    return dest


@functools.cache
def _no_scontrol() -> str:
    """A folder whose `scontrol` fails at once. The SLURM executor plugin runs `scontrol show
    config` whenever Snakemake starts (snakemake_executor_plugin_slurm.job_status_query:
    only to word a help text), and with the SLURM client installed but no controller up
    (this dev machine between CI runs) that call waits 9 s for its connect retries, in every
    Snakemake process of every test. These tests never submit to SLURM (test_slurm.py, which
    does, starts Snakemake itself)."""
    folder = Path(tempfile.mkdtemp(prefix="no_scontrol_"))
    atexit.register(shutil.rmtree, folder, True)
    stub = folder / "scontrol"
    stub.write_text("#!/bin/sh\necho 'scontrol stubbed out by tests/helpers.py' >&2\nexit 1\n")
    stub.chmod(0o755)
    return str(folder)


def snakemake(workdir: Path, *args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    """Snakemake ARGS in `workdir`, output captured; TimeoutExpired after `timeout` s."""
    # The rules call `python`: the interpreter running the tests, and `python -m
    # paper_checks` from the copy's root.
    path = os.pathsep.join([str(Path(sys.executable).parent), _no_scontrol(), os.environ.get("PATH", "")])
    env = {**os.environ, "PYTHONPATH": str(workdir), "PATH": path}
    return subprocess.run([SNAKEMAKE, *args], cwd=workdir, capture_output=True, text=True,
                          timeout=timeout, env=env)
