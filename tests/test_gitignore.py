"""What the README's commands make and nobody commits is git-ignored (issue 40): the smoke
scale's outputs and the short-name copies figures/figN.pdf (with figures/figN.scale); the
committed scales' outputs are not."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from repro import contracts

ROOT = Path(__file__).resolve().parents[1]

IGNORED = [contracts.run_dir("smoke", "crl_4c_pd5", 0) + "/metrics.csv", contracts.figure_csv("smoke", "fig6"),
           contracts.claims_csv("smoke"), "figures/smoke/fig6.pdf", "figures/smoke/fig6.png",
           "figures/fig6.pdf", "figures/fig6.scale", "figures/cpu3_fig6.pdf"]
KEPT = [contracts.figure_csv("cpu3", "cpu3_fig6"), contracts.claims_csv("cpu3"), "figures/cpu3/cpu3_fig6.pdf",
        "figures/cpu/cpu_trends.png", "figures/fig2.pdf", contracts.run_dir("cpu3", "crl_3c_pd5", 0) + "/run.json"]


def _ignored(paths):
    if subprocess.run(["git", "-C", str(ROOT), "rev-parse"], capture_output=True).returncode != 0:
        pytest.skip("not a git work tree")
    done = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index", "--stdin"],
                          input="\n".join(paths), capture_output=True, text=True)
    return set(done.stdout.split())


def test_smoke_outputs_and_figure_copies_are_ignored():
    assert _ignored(IGNORED) == set(IGNORED)


def test_committed_scales_outputs_are_not_ignored():
    assert _ignored(KEPT) == set()
