"""`snakemake --profile slurm -n` says where the training jobs go (issue 40): it planned
silently, naming neither the partition, the account nor a missing `sbatch`."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from repro.pipeline import cluster

ROOT = Path(__file__).resolve().parents[1]
ARGV = ["snakemake", "--profile", "slurm", "-n"]


def test_the_shipped_profile_is_recognised_as_slurm():
    assert cluster.executor_of(ARGV, ROOT, environ={}) == cluster.EXECUTOR
    assert cluster.executor_of(["snakemake", "-n"], ROOT, environ={}) is None
    assert cluster.executor_of(["snakemake", "--executor", "slurm"], ROOT, environ={}) == "slurm"
    assert cluster.executor_of(["snakemake"], ROOT, environ={"SNAKEMAKE_PROFILE": "slurm"}) == "slurm"


def test_without_settings_or_sbatch_the_notice_says_so(tmp_path):
    notice = cluster.slurm_notice(ARGV, ["mem_mb=4000"], {"train": {"gpu": 1}}, ROOT,
                                  environ={"PATH": str(tmp_path)})
    assert notice.startswith("SLURM (dry run)")
    assert "partition: not set" in notice and "slurm_partition=NAME" in notice
    assert "account: not set" in notice and "slurm_account=NAME" in notice
    assert "sbatch: NOT FOUND on PATH" in notice


def test_the_notice_names_partition_account_and_sbatch(tmp_path):
    sbatch = tmp_path / "sbatch"
    sbatch.write_text("#!/bin/sh\n")
    sbatch.chmod(0o755)
    notice = cluster.slurm_notice(ARGV, ["slurm_partition=gpu", "slurm_account='proj'"],
                                  {"train": {"slurm_account": "other"}}, ROOT,
                                  environ={"PATH": str(tmp_path)})
    assert "partition: gpu" in notice
    assert "account: other" in notice  # the train rule's set-resources win over the defaults
    assert f"sbatch: {sbatch}" in notice


def test_other_executors_get_no_notice():
    assert cluster.slurm_notice(["snakemake", "--cores", "2"], [], {}, ROOT, environ={}) is None


def test_a_dry_run_with_the_profile_prints_it(tmp_path):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}/usr/bin:/bin"}
    done = subprocess.run([str(Path(sys.executable).parent / "snakemake"), "--profile", "slurm", "-n",
                           "--nolock", "--config", "scale=cpu3", "train=false",
                           "--default-resources", "slurm_partition=gpu", "--",
                           "results/cpu3/claims.csv"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "SLURM (dry run)" in done.stderr and "partition: gpu" in done.stderr
    assert "account: not set" in done.stderr


def test_a_dry_run_without_the_profile_prints_no_notice():
    """Without --default-resources Snakemake hands the Snakefile no default resources (None):
    the notice's reading of them must not break a plain run."""
    done = subprocess.run([str(Path(sys.executable).parent / "snakemake"), "-n", "--nolock",
                           "--config", "scale=cpu3", "train=false", "--", "results/cpu3/claims.csv"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "SLURM" not in done.stderr
