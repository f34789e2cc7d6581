"""What `snakemake --profile slurm` will submit with, said at start-up (rules/report.smk).

A dry run (`snakemake --profile slurm -n`) planned silently: it named neither the partition
nor the account the jobs would go to, nor that `sbatch` is missing on this machine. The
profile is read from the command line (Snakemake hands a Snakefile no executor during a dry
run), the partition and account from the resources the profile and the command line set.

This module imports no JAX: the Snakefile reads it at every start.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Iterable

import yaml

EXECUTOR = "slurm"
"""The executor plugin this notice is about (snakemake-executor-plugin-slurm)."""

SETTINGS = (("partition", "slurm_partition"), ("account", "slurm_account"))
"""(word, resource) of what each training job is submitted with."""

RULE = "train"
"""The rule whose jobs go to SLURM (every other rule is local)."""


def _values(argv: list[str], *flags: str) -> list[str]:
    out = []
    for i, arg in enumerate(argv):
        for flag in flags:
            if arg == flag and i + 1 < len(argv):
                out.append(argv[i + 1])
            elif arg.startswith(flag + "="):
                out.append(arg.split("=", 1)[1])
    return out


def profile_dirs(name: str, cwd: Path) -> list[Path]:
    """Where Snakemake looks for a profile of this name: the path itself, then the user's
    and the system's profile folders."""
    return [cwd / name, Path.home() / ".config" / "snakemake" / name, Path("/etc/xdg/snakemake") / name]


def executor_of(argv: list[str], cwd: Path | None = None, environ=os.environ) -> str | None:
    """The executor the command line asks for: `--executor`/`-e`, else that of the last
    profile (`--profile`, `--workflow-profile`, $SNAKEMAKE_PROFILE) that names one."""
    cwd = Path.cwd() if cwd is None else cwd
    direct = _values(argv, "--executor", "-e")
    if direct:
        return direct[-1]
    profiles = _values(argv, "--workflow-profile") + (
        _values(argv, "--profile") or ([environ["SNAKEMAKE_PROFILE"]] if environ.get("SNAKEMAKE_PROFILE") else []))
    found = None
    for name in profiles:
        for folder in profile_dirs(name, cwd):
            path = folder / "config.yaml"
            if path.is_file():
                executor = (yaml.safe_load(path.read_text()) or {}).get("executor")
                found = executor or found
                break
    return found


def _plain(value):
    value = getattr(value, "value", value)
    return None if callable(value) else value


def submitted_with(default_args: Iterable[str], overwrite: dict) -> dict[str, str | None]:
    """Partition and account of a training job: the rule's set-resources, else the default
    resources (`name=value` arguments); None where neither sets it."""
    defaults = dict(a.split("=", 1) for a in default_args if "=" in a)
    rule = overwrite.get(RULE, {}) or {}
    out = {}
    for word, resource in SETTINGS:
        value = _plain(rule[resource]) if resource in rule else None
        if value is None:
            value = defaults.get(resource)
        out[word] = None if value is None else str(value).strip("'\"")
    return out


def slurm_notice(argv: list[str], default_args: Iterable[str], overwrite: dict,
                 cwd: Path | None = None, environ=os.environ) -> str | None:
    """The start-up lines of a SLURM invocation (None for any other executor): partition,
    account and whether `sbatch` is on PATH."""
    if executor_of(argv, cwd, environ) != EXECUTOR:
        return None
    settings = submitted_with(default_args, overwrite)
    lines = [f"SLURM ({'dry run' if '-n' in argv or '--dry-run' in argv or '--dryrun' in argv else 'submitting'}): "
             f"training jobs (rule {RULE}) go to"]
    for word, resource in SETTINGS:
        value = settings[word]
        lines.append(f"  {word}: {value}" if value else
                     f"  {word}: not set (the cluster's default; set it with "
                     f"--default-resources {resource}=NAME)")
    sbatch = shutil.which("sbatch", path=environ.get("PATH"))
    lines.append(f"  sbatch: {sbatch}" if sbatch else
                 "  sbatch: NOT FOUND on PATH: this machine cannot submit jobs (run from a "
                 "SLURM login node, or without --profile slurm to train here)")
    return "\n".join(lines)
