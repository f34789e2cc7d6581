"""repro.pipeline.episodes: which arms get a rendered episode in the report and from which
seed (issue 40); rendering itself is the slow test's and `repro render`'s."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from helpers import write_smoke_run as write
from repro import contracts
from repro.pipeline import episodes
from repro.registry.experiments import EXPERIMENTS, FIGURES


def kept(root, experiment, seed, reward=0.5, policy=True):
    folder = Path(write(root, experiment, seed, reward_last=reward))
    if policy:
        (folder / contracts.POLICY).write_bytes(b"stand-in")
    return folder


def test_the_best_seed_keeps_its_policy_and_did_best(tmp_path):
    kept(tmp_path, "crl_3c_pd5", 0, reward=0.2)
    kept(tmp_path, "crl_3c_pd5", 1, reward=0.9, policy=False)  # best, but no policy kept
    assert episodes.best_seed("smoke", "crl_3c_pd5", root=tmp_path) == 0
    kept(tmp_path, "crl_3c_pd5", 1, reward=0.9)
    assert episodes.best_seed("smoke", "crl_3c_pd5", root=tmp_path) == 1
    assert episodes.best_seed("smoke", "stablecrl_3c_pd5", root=tmp_path) is None


def test_only_three_cube_arms_with_a_kept_policy_get_an_episode(tmp_path):
    kept(tmp_path, "crl_3c_pd5", 0)
    kept(tmp_path, "crl_4c_pd5", 0)
    kept(tmp_path, "ppo_3c_pd5", 0, policy=False)
    kept(tmp_path, "stablecrl_3c_pd5", 0)
    assert episodes.episode_arms(["fig1", "fig6"], "smoke", root=tmp_path) == []  # 3 to 5 cubes; 4
    arms = episodes.episode_arms(["fig1", "cpu3_fig1", "cpu3_fig7"], "smoke", root=tmp_path)
    assert arms == ["crl_3c_pd5", "stablecrl_3c_pd5"]
    assert all(EXPERIMENTS[a].task.num_cubes == episodes.CUBES for a in arms)
    assert [f for f in FIGURES if episodes.three_cube_figure(f)] == [
        f for f in FIGURES if {EXPERIMENTS[e].task.num_cubes for e in FIGURES[f]} == {episodes.CUBES}]
    assert episodes.episode_targets(["cpu3_fig1"], "smoke", root=tmp_path) == [
        "figures/smoke/episodes/crl_3c_pd5.gif", "figures/smoke/episodes/stablecrl_3c_pd5.gif"]


def test_an_arm_without_a_policy_is_refused_naming_those_with_one(tmp_path):
    kept(tmp_path, "crl_3c_pd5", 0)
    kept(tmp_path, "crl_3c_pd5_r12", 0, policy=False)
    assert episodes.policy_input("smoke", "crl_3c_pd5", root=tmp_path).endswith(
        f"crl_3c_pd5/seed0/{contracts.POLICY}")
    with pytest.raises(ValueError, match="stablecrl_3c_pd5 at scale smoke: no complete run keeps its "
                                         "policy; arms with one: none"):
        episodes.policy_input("smoke", "stablecrl_3c_pd5", root=tmp_path)


def test_the_report_labels_come_from_the_episode_json(tmp_path):
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"experiment": "crl_3c_pd5", "seed": 2, "reward": 401.25,
                                "success": False, "easy_success": True}))
    assert episodes.labels(path) == {"arm": "crl_3c_pd5", "seed": "2", "reward": "401.2",
                                     "success": "no", "easy success": "yes"}
    assert episodes.labels(tmp_path / "missing.json") == {"arm": "missing"}
