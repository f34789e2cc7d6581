"""The one run config (repro.registry.config): derived once, one JSON round trip, typed `--set`
overrides that are recorded, refused in the results layout and never read as the
registry's experiment."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from repro import cli, contracts
from repro.runs import done_rule, formats
from repro.runs.folder import RunFolder
from repro.registry import experiments
from repro.driver import training
from repro.registry import config as run_config
from repro.agents import registry
from repro.agents.crl.config import CRLConfig
from repro.agents.ppo.config import PPOConfig
from repro.agents.agent_config import AgentConfig
from repro import task
from repro.task import Task


@pytest.mark.parametrize("scale", list(experiments.SCALES))
def test_every_registered_run_round_trips_through_json(scale):
    for name, exp in experiments.EXPERIMENTS.items():
        cfg = run_config.resolve(name, scale)
        assert cfg.agent == registry.config_for(exp, experiments.SCALES[scale])
        sc = experiments.SCALES[scale]
        # The agent's task is the experiment's with the scale's episode length and the
        # task fields among its agent_overrides (the cpu scale's backend), nothing else.
        changed = {k: v for k, v in sc.agent_overrides.get(exp.agent, {}).items() if k in task.FIELDS}
        if sc.episode_steps is not None:
            changed["episode_steps"] = sc.episode_steps
        assert cfg.agent.task == dataclasses.replace(exp.task, **changed)
        assert cfg.to_dict() == {"experiment": dataclasses.asdict(exp),
                                 "scale": dataclasses.asdict(experiments.SCALES[scale]),
                                 "agent": dataclasses.asdict(cfg.agent)}
        back = run_config.RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
        assert back == cfg and type(back.agent) is type(cfg.agent)


def test_agent_configs_share_one_task_base_and_keep_their_defaults():
    assert issubclass(PPOConfig, AgentConfig) and issubclass(CRLConfig, AgentConfig)
    shared = {f.name for f in dataclasses.fields(AgentConfig)}
    assert shared <= {f.name for f in dataclasses.fields(PPOConfig)}
    assert (PPOConfig().num_envs, PPOConfig().unroll_length, PPOConfig().width) == (2048, 160, 256)
    assert (CRLConfig().num_envs, CRLConfig().unroll_length, CRLConfig().width) == (1024, 64, 1024)
    # The authors' hard-reset intervals at 2e8 steps: 610 // 50 and 3051 // 50 iterations.
    assert (PPOConfig().hard_reset_interval, CRLConfig().hard_reset_interval) == (12, 61)


def test_the_smoke_reductions_belong_to_the_scale():
    smoke, gpu = experiments.SCALES["smoke"], experiments.SCALES["gpu"]
    assert gpu.agent_overrides == {} and set(smoke.agent_overrides) == set(registry.AGENTS)
    for name in ("ppo_4c_pd5", "crl_4c_pd5"):
        exp = experiments.EXPERIMENTS[name]
        cfg = registry.config_for(exp, smoke)
        for field, value in smoke.agent_overrides[exp.agent].items():
            assert run_config.settable_values(cfg)[field] == value
        paper = registry.config_for(exp, experiments.SCALES["paper"])
        assert paper.num_envs == type(paper)().num_envs


@pytest.mark.parametrize("sets, expected", [
    (["learning_rate=3e-4"], {"learning_rate": 3e-4}),
    (["agent.num_envs=5.12e2", "unroll_length=64"], {"num_envs": 512, "unroll_length": 64}),
    (["max_grad_norm=none"], {"max_grad_norm": None}),
    (["max_grad_norm=0.5", "normalize_advantage=false"], {"max_grad_norm": 0.5, "normalize_advantage": False}),
    (["auto_reset=fresh"], {"auto_reset": "fresh"}),
    (["learning_rate=1e-3", "learning_rate=2e-3"], {"learning_rate": 2e-3}),
])
def test_set_reads_each_value_by_its_field_type(sets, expected):
    cfg = run_config.resolve("ppo_4c_pd5", "gpu", sets)
    assert dict(cfg.overrides) == expected
    for field, value in expected.items():
        got = run_config.settable_values(cfg.agent)[field]  # a task field from the task
        assert got == value and type(got) is type(value)
    assert cfg.to_dict()["overrides"] == expected
    assert run_config.RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


@pytest.mark.parametrize("item, message", [
    ("learning_rat=1", "has no field 'learning_rat'; allowed:"),
    ("num_envs=1.5", "cannot read '1.5'"),
    ("normalize_advantage=maybe", "a bool"),
    ("auto_reset=sometimes", "allowed: ('first_state', 'fresh')"),
    ("learning_rate", "wants field=value"),
    ("scale.env_steps=100", "only agent fields can be set"),
    ("num_minibatches=7", "must be divisible by num_minibatches"),
    ("max_grad_norm=", "cannot read ''"),
])
def test_set_refuses_bad_items_naming_the_problem(item, message):
    with pytest.raises(ValueError) as err:
        run_config.resolve("ppo_4c_pd5", "gpu", [item])
    assert message in str(err.value)


def test_train_with_set_needs_a_folder_outside_the_results_layout(monkeypatch, tmp_path, capsys):
    calls = []
    monkeypatch.setattr(training, "train", lambda *a, **k: calls.append((a, k)))
    monkeypatch.chdir(tmp_path)
    base = ["train", "--experiment", "crl_4c_pd5", "--seed", "0", "--scale", "smoke",
            "--set", "entropy_cost=0.05", "--quiet"]
    for extra in ([], ["--out", "results/smoke/runs/crl_4c_pd5/seed0"]):
        with pytest.raises(SystemExit) as exit_:
            cli.main(base + extra)
        assert exit_.value.code == 2
        assert "not the registry's crl_4c_pd5" in capsys.readouterr().err
    assert not calls and not (tmp_path / "results").exists()
    with pytest.raises(SystemExit) as exit_:
        cli.main(base[:-3] + ["--set", "entropy_cost=x", "--out", "variant"])
    assert exit_.value.code == 2 and "cannot read 'x'" in capsys.readouterr().err

    assert cli.main(base + ["--out", "variant"]) == 0
    (request, _), _ = calls[0]
    config = run_config.RunConfig.from_dict(request.config)
    assert config.overrides == (("entropy_cost", 0.05),) and config.agent.entropy_cost == 0.05
    assert request.folders == {0: Path("variant")}


def test_a_run_with_overrides_in_the_layout_is_invalid(tmp_path):
    cfg = run_config.resolve("crl_4c_pd5", "smoke", ["entropy_cost=0.05"])
    steps = cfg.scale.env_steps
    rows = [{"env_steps": k * steps // 2, "raw_steps": 0, "reward": 0.0, "success": 0.0,
             "easy_success": 0.0, "sps": None} for k in range(3)]
    identity = contracts.Identity("smoke", "crl_4c_pd5", 0)
    inside = tmp_path / contracts.run_dir("smoke", "crl_4c_pd5", 0, root="results")
    status = RunFolder(inside, identity).write_run(rows, config=cfg.to_dict(), status="complete")
    assert status.state == "invalid" and "overrides" in " ".join(status.reasons)
    # The same files outside the layout are a complete run of their own budget.
    outside = tmp_path / "variant"
    short = run_config.resolve("crl_4c_pd5", "smoke", ["entropy_cost=0.05", "env_steps=2000"])
    rows_short = [dict(r, env_steps=k * 1000) for k, r in enumerate(rows)]
    status = RunFolder(outside, identity).write_run(rows_short, config=short.to_dict(), status="complete")
    assert status.state == "complete", status.reasons
    plain = RunFolder(tmp_path / contracts.run_dir("smoke", "crl_4c_pd5", 1, root="results"), contracts.Identity("smoke", "crl_4c_pd5", 1)).write_run(rows, config=run_config.resolve("crl_4c_pd5", "smoke").to_dict(), status="complete")
    assert plain.state == "complete", plain.reasons


def test_the_backend_is_a_recorded_task_field_and_reaches_the_env():
    from repro.agents.base import task_env
    from repro.stacking.host import HostStackingEnv

    default = run_config.resolve("crl_3c_pd5", "smoke")
    assert default.agent.task.backend == "mjx" and type(task_env(default.agent)) is not HostStackingEnv
    fast = run_config.resolve("crl_3c_pd5", "smoke", ["backend=host"])
    assert fast.to_dict()["agent"]["task"]["backend"] == "host" and fast.overrides == (("backend", "host"),)
    assert type(task_env(fast.agent)) is HostStackingEnv


def test_the_drivers_refuse_overrides_in_the_layout_before_creating_anything(tmp_path):
    cfg = run_config.resolve("crl_1c_pd5", "smoke", ["entropy_cost=0.05"])
    inside = tmp_path / contracts.run_dir("smoke", "crl_1c_pd5", 0, root="results")
    with pytest.raises(formats.RunError, match="not the registry's crl_1c_pd5"):
        training.run(cfg, 0, inside, progress=None)
    with pytest.raises(formats.RunError, match="not the registry's crl_1c_pd5"):
        training.run_group(cfg, [0, 1], inside.parent.parent, progress=None)
    assert not (tmp_path / "results").exists()
    assert done_rule.overrides_problem(tmp_path / "variant", cfg.to_dict()) is None
    assert done_rule.overrides_problem(inside, run_config.resolve("crl_1c_pd5", "smoke").to_dict()) is None


def _old_layout(config: dict) -> dict:
    """A run.json "config" as it was recorded before the task was one value: the task's
    fields among the experiment's (early_termination None: the authors' default) and the
    agent's."""
    old = json.loads(json.dumps(config))
    for key in ("experiment", "agent"):
        old[key].update(old[key].pop("task"))
    old["experiment"]["early_termination"] = None
    return old


@pytest.mark.parametrize("name, scale", [("crl_1c_pd5", "cpu"), ("ppo_4c_raw", "gpu"),
                                         ("stablecrl_4c_pd5_fresh", "smoke")])
def test_a_config_of_the_layout_before_tasks_reads_as_today(name, scale):
    cfg = run_config.resolve(name, scale)
    old = _old_layout(cfg.to_dict())
    assert "task" not in old["agent"] and old["agent"]["num_cubes"] == cfg.agent.task.num_cubes
    assert run_config.RunConfig.from_dict(old) == cfg
    assert formats.current_layout(old) == json.loads(json.dumps(cfg.to_dict()))
    assert formats.config_diff(formats.fingerprint(old, 0), formats.fingerprint(cfg.to_dict(), 0)) == []
    assert formats.config_diff(formats.fingerprint(old, 0), formats.fingerprint(cfg.to_dict(), 1)) == ["seed 0 != 1"]
    # A recorded value the registry no longer has still shows as a difference.
    old["agent"]["num_cubes"] = 2
    assert formats.config_diff(formats.fingerprint(old, 0), formats.fingerprint(cfg.to_dict(), 0)) == [
        f"agent.task.num_cubes 2 != {cfg.agent.task.num_cubes}"]


COMMITTED = sorted((Path(__file__).resolve().parents[1] / "results").glob("cpu*/runs/*/seed*/run.json"))


PPO_FIELDS_OF_ISSUE_42 = ("loss_normalizer", "input_clip")


@pytest.mark.skipif(not COMMITTED, reason="no committed cpu-scale runs")
def test_the_committed_runs_read_as_their_registry_config():
    """The committed CPU runs (some recorded the layout before the task was one value) each
    read back as the experiment and agent config the registry resolves today, with an equal
    fingerprint (so `repro train` and the done rule see them as the same runs)."""
    for path in COMMITTED:
        record = json.loads(path.read_text())
        cfg = run_config.resolve(record["experiment"], record["scale"])
        recorded = run_config.RunConfig.from_dict(record["config"])
        agent = cfg.agent
        if set(PPO_FIELDS_OF_ISSUE_42).isdisjoint(record["config"]["agent"]) and record["agent"] == "ppo":
            # recorded before issue 42: read back as what it ran, the authors' order unclipped
            agent = dataclasses.replace(agent, loss_normalizer="updated", input_clip=None)
        assert (recorded.experiment, recorded.agent) == (cfg.experiment, agent), path
        wanted = formats.fingerprint(cfg.to_dict(), record["seed"])
        diff = formats.config_diff(formats.record_fingerprint(record), wanted)
        # PPO runs trained before issue 42 record neither field: they ran with the old
        # behaviour (the updated normaliser, no input clip), which their run.json keeps saying.
        older = [d for d in diff if record["agent"] == "ppo"
                 and any(d.startswith(f"agent.{k} <absent>") for k in PPO_FIELDS_OF_ISSUE_42)]
        assert [d for d in diff if d not in older] == [], path
        assert done_rule.inspect_run(path.parent).state == "complete", path


def test_a_record_from_before_a_field_reads_back_as_what_its_run_ran():
    """A whole PPO record without issue 42's fields ran the authors' order, unclipped: it
    reads back so (the kept policy then replays as trained), not with today's defaults; a
    partial config (a test's) still takes today's defaults for what it leaves out."""
    record = run_config.resolve("ppo_3c_pd5", "cpu3").to_dict()
    assert run_config.RunConfig.from_dict(record).agent.input_clip == 10.0  # today's default
    for key in PPO_FIELDS_OF_ISSUE_42:
        del record["agent"][key]
    old = run_config.RunConfig.from_dict(record).agent
    assert (old.loss_normalizer, old.input_clip) == ("updated", None)
    partial = {**record, "agent": {"num_envs": 64, "task": record["agent"]["task"]}}
    today = run_config.RunConfig.from_dict(partial).agent
    assert (today.num_envs, today.loss_normalizer, today.input_clip) == (64, "rollout", 10.0)
    crl = run_config.resolve("crl_3c_pd5", "cpu3").to_dict()
    del crl["agent"]["entropy_cost"]  # CRL lists no recorded_before: a gap takes today's value
    assert run_config.RunConfig.from_dict(crl).agent == run_config.resolve("crl_3c_pd5", "cpu3").agent


def test_a_fingerprint_holds_what_one_run_computes():
    """Another agent's batch, the seeds planned, the figures and the cluster requests of a
    scale do not make a run another run; its own agent's overrides and the budget do."""
    base = run_config.resolve("crl_2c_pd5", "cpu").to_dict()

    def changed(**scale):
        config = json.loads(json.dumps(base))
        for key, value in scale.items():
            config["scale"][key] = value
        return formats.config_diff(formats.fingerprint(config, 0), formats.fingerprint(base, 0))

    overrides = base["scale"]["agent_overrides"]
    assert changed(agent_overrides={**overrides, "ppo": {"num_envs": 4096}}) == []
    assert changed(seeds=7, figures=["fig6"], runtime_minutes=1, mem_mb=1, doc="other") == []
    assert changed(agent_overrides={**overrides, "crl": {**overrides["crl"], "batch_size": 8}}) == [
        "scale.agent_overrides.crl.batch_size 8 != 256"]
    assert changed(env_steps=1) == [f"scale.env_steps 1 != {base['scale']['env_steps']}"]


@pytest.mark.parametrize("item, message", [
    ("task=3", "has no field 'task'; allowed:"),
    ("task.num_cubes=12", "num_cubes=12 must be [1, 9]"),
    ("control=joint", "allowed: ('raw', 'pd')"),
    ("goal=pyramid", "goal='pyramid' must be one of tower"),
])
def test_set_of_a_task_field_names_the_problem(item, message):
    with pytest.raises(ValueError) as err:
        run_config.resolve("crl_1c_pd5", "smoke", [item])
    assert message in str(err.value)


def test_set_of_a_task_field_changes_the_task_only():
    cfg = run_config.resolve("crl_1c_pd5", "smoke", ["task.num_cubes=2", "early_termination=true"])
    base = run_config.resolve("crl_1c_pd5", "smoke")
    assert cfg.agent.task == dataclasses.replace(base.agent.task, num_cubes=2, early_termination=True)
    assert dataclasses.replace(cfg.agent, task=base.agent.task) == base.agent
    assert cfg.experiment == base.experiment and cfg.agent.task.num_cubes == 2
    assert dict(cfg.overrides) == {"num_cubes": 2, "early_termination": True}


def test_one_typed_loader_reads_every_part_of_the_record():
    """contracts.to_record / from_record are the one serialisation of run.json's config:
    each part (task, experiment, scale, agent config) reads back equal from its JSON round
    trip, lists back as tuples, nested dataclasses rebuilt; unknown fields are refused."""
    cfg = run_config.resolve("stablecrl_3c_pd5", "cpu3")
    for part in (cfg.agent.task, cfg.experiment, cfg.scale, cfg.agent):
        record = json.loads(json.dumps(contracts.to_record(part)))
        assert isinstance(record, dict) and contracts.from_record(type(part), record) == part
    scale = contracts.from_record(experiments.Scale, json.loads(json.dumps(contracts.to_record(cfg.scale))))
    assert scale.figures == ("cpu3_fig6", "cpu3_fig1", "cpu3_fig3", "cpu3_fig4", "cpu3_fig7")
    agent = contracts.from_record(type(cfg.agent), json.loads(json.dumps(contracts.to_record(cfg.agent))))
    assert isinstance(agent.task, Task)
    with pytest.raises(ValueError, match=r"unknown Task fields \['cubes'\]; allowed: num_cubes"):
        contracts.from_record(Task, {"cubes": 3})
    with pytest.raises(ValueError, match="a Task is a mapping of num_cubes"):
        contracts.from_record(Task, [3])
    assert run_config.RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
