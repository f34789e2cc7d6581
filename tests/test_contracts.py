"""repro.contracts: the run-path round trip and its refusals, the config schema's enums
against the registry, the allowed values against every module that checks them, the
column schemas against their writers, and the done rule."""

import dataclasses
import math
import re
import subprocess
import sys
import typing
from pathlib import Path

import pytest
import yaml

from repro import contracts
from repro.runs import done_rule, formats
from repro.runs.folder import RunFolder
from repro.registry import experiments
from repro.contracts import Identity, RunPathError

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- run paths


@pytest.mark.parametrize("root", ["results", "/abs/results", "rel/deeper/results"])
@pytest.mark.parametrize("scale, experiment, seed", [
    ("smoke", "crl_4c_pd5", 0), ("gpu", "stablecrl_scaled_5c_raw", 9),
    ("paper", "ppo_1c_pd5", 2**32 - 1), ("custom", "x", 10),
])
def test_run_dir_round_trips(root, scale, experiment, seed):
    folder = contracts.run_dir(scale, experiment, seed, root)
    assert folder == f"{root}/{scale}/runs/{experiment}/seed{seed}"
    want = Identity(scale, experiment, seed)
    assert contracts.parse_run_path(folder) == want
    assert contracts.parse_run_path(Path(folder) / "metrics.csv") == want
    assert contracts.parse_run_path(f"{folder}/run.json") == want
    assert contracts.run_dir_pattern(root).format(scale=scale, experiment=experiment,
                                                  seed=seed) == folder
    assert contracts.identity_of(folder) == want
    assert contracts.run_dir_in(contracts.runs_root(scale, root), experiment, seed) == Path(folder)


def test_run_dir_takes_numpy_and_digit_seeds(tmp_path):
    np = pytest.importorskip("numpy")
    assert contracts.run_dir("smoke", "e", np.int64(3), tmp_path) == f"{tmp_path}/smoke/runs/e/seed3"
    assert contracts.run_dir("smoke", "e", "12") == "results/smoke/runs/e/seed12"


@pytest.mark.parametrize("path", [
    "results/smoke/runs/crl_4c_pd5/seed01",    # a leading zero: two folders for one seed
    "results/smoke/runs/crl_4c_pd5/seed-1",
    "results/smoke/runs/crl_4c_pd5/seedx",
    "results/smoke/runs/crl_4c_pd5/seed",
    "results/smoke/runs/crl_4c_pd5/Seed0",
    "results/smoke/crl_4c_pd5/seed0",          # no runs/ level
    "results/smoke/runs/crl_4c_pd5",           # the experiment, not a seed
    "results/smoke/runs/crl_4c_pd5/seed0/policy.msgpack",
    "/runs/crl_4c_pd5/seed0",                  # no scale above runs/
    "elsewhere/runs/crl_4c_pd5/seed0",         # not under a results root: not scale "elsewhere"
    "out/smoke/runs/crl_4c_pd5/seed0",
])
def test_parse_run_path_refuses_other_paths(path):
    with pytest.raises(RunPathError, match=re.escape(path)) as err:
        contracts.parse_run_path(path)
    assert "<root>/{scale}/runs/{experiment}/seed{seed}" in str(err.value)
    assert isinstance(err.value, ValueError)
    assert contracts.identity_of(contracts.folder_of(path)) is None


@pytest.mark.parametrize("scale, experiment, seed, what", [
    ("smoke", "crl", -1, "seed"), ("smoke", "crl", True, "seed"), ("smoke", "crl", 1.0, "seed"),
    ("smoke", "crl", "01", "seed"), ("smoke", "crl", "1a", "seed"), ("smoke", "a/b", 0, "experiment"),
    ("smoke", "", 0, "experiment"), ("", "crl", 0, "scale"), ("..", "crl", 0, "scale"),
])
def test_run_dir_refuses_what_would_not_parse_back(scale, experiment, seed, what):
    with pytest.raises(ValueError, match=what):
        contracts.run_dir(scale, experiment, seed)


def test_seed_pattern_is_the_folder_names_rule():
    for good in ("0", "7", "10", "4294967295"):
        assert re.fullmatch(contracts.SEED_PATTERN, good)
        assert contracts.seed_of_dir(f"seed{good}") == int(good)
    for bad in ("", "00", "01", "-1", "+1", "1.0", "x"):
        assert not re.fullmatch(contracts.SEED_PATTERN, bad)
        assert contracts.seed_of_dir(f"seed{bad}") is None


def test_other_tables_live_beside_the_runs():
    assert contracts.figure_csv("gpu", "fig6") == "results/gpu/fig6.csv"
    assert contracts.claims_csv("gpu", "r") == "r/gpu/claims.csv"
    assert contracts.provenance_csv("smoke") == "results/smoke/provenance.csv"
    assert contracts.BENCH_CSV == contracts.bench_csv() == "results/bench/sps.csv"
    assert contracts.runs_root("paper") == "results/paper/runs"
    assert Path(contracts.run_dir("paper", "e", 1)).parent.parent == Path(contracts.runs_root("paper"))


# ---------------------------------------------------------------- config/schema.yaml


def _schema() -> dict:
    return yaml.safe_load((ROOT / "config" / "schema.yaml").read_text())


def test_schema_scales_and_figures_are_the_registrys():
    props = _schema()["properties"]
    assert props["scale"]["enum"] == list(experiments.SCALES)
    assert props["figures"]["items"]["enum"] == list(experiments.ALL_FIGURES)
    assert set(experiments.FIGURES) <= set(experiments.ALL_FIGURES)
    assert set(experiments.ALL_FIGURES) - set(experiments.FIGURES) == {"fig2"}


def test_schema_keys_are_the_config_files_keys():
    schema = _schema()
    config = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    assert set(schema["propertyNames"]["enum"]) == set(schema["properties"]) == set(schema["required"])
    assert set(config) == set(schema["properties"])
    assert config["scale"] in experiments.SCALES
    assert config["figures"] is None or set(config["figures"]) <= set(experiments.ALL_FIGURES)


# ---------------------------------------------------------------- allowed values


def test_the_registry_allows_the_contracts_values():
    from repro.task import Task

    hints = {**typing.get_type_hints(experiments.Experiment), **typing.get_type_hints(Task)}
    for field, allowed in (("agent", contracts.AGENTS), ("control", contracts.CONTROLS),
                           ("architecture", contracts.ARCHITECTURES),
                           ("auto_reset", contracts.AUTO_RESETS), ("backend", contracts.BACKENDS)):
        assert typing.get_args(hints[field]) == allowed, field
    assert {e.agent for e in experiments.EXPERIMENTS.values()} == set(contracts.AGENTS)
    for bad in (dict(agent="sac"), dict(agent="crl", control="joint"),
                dict(agent="crl", auto_reset="never"), dict(agent="crl", num_cubes=10)):
        with pytest.raises(ValueError, match="allowed|1..9"):
            experiments.experiment(name="x", **{"num_cubes": 1, **bad})


def test_the_env_and_networks_allow_the_contracts_values():
    """The env and the towers read their allowed values from the contracts; their own
    tables (the backends' classes) must name the same ones, and every allowed value must
    build (a value the contracts allow that an implementation lacks fails here)."""
    from repro.agents import nets
    from repro import stacking

    assert stacking.BACKENDS == contracts.BACKENDS  # the table of env classes
    for architecture in contracts.ARCHITECTURES:
        assert nets.tower(architecture, width=4, depth=4, out_dim=2) is not None
    with pytest.raises(ValueError, match="allowed"):
        nets.tower("transformer", width=4, depth=4)
    env = stacking.make(1, "pd", 5)
    for control in contracts.CONTROLS:
        assert stacking.make(1, control, 5).action_size == env.action_size
    for mode in contracts.AUTO_RESETS:
        assert stacking.AutoReset(env, mode=mode).mode == mode
    for bad in (lambda: stacking.make(1, "joint"), lambda: stacking.AutoReset(env, mode="never")):
        with pytest.raises(ValueError, match="allowed"):
            bad()


def test_states_and_outcomes_are_the_contracts():
    import paper_checks
    from repro.pipeline import provenance

    assert contracts.RUN_STATES == contracts.RUN_STATES
    assert set(provenance.PROVENANCE_STATUS) == set(contracts.RUN_STATES)
    assert paper_checks.OUTCOMES == contracts.CLAIM_OUTCOMES
    assert (paper_checks.SUPPORTED, paper_checks.NOT_TESTABLE) == ("SUPPORTED", "NOT TESTABLE")


def test_check_choice_names_the_allowed_values():
    assert contracts.check_choice("control", "pd", contracts.CONTROLS) == "pd"
    with pytest.raises(ValueError, match=r"unknown backend 'gpu'; allowed: mjx, mjx_warp, host"):
        contracts.check_choice("backend", "gpu", contracts.BACKENDS)


# ---------------------------------------------------------------- CSV schemas


def test_the_figure_and_claims_read_columns_the_benchmark_writes():
    assert set(contracts.FIGURE2_COLUMNS) <= set(contracts.BENCH_COLUMNS)
    for columns in (contracts.BENCH_COLUMNS, contracts.BENCH_ENV_COLUMNS):
        assert columns[-len(contracts.BENCH_VERSION_COLUMNS):] == contracts.BENCH_VERSION_COLUMNS
        assert len(set(columns)) == len(columns)


def test_bench_rows_carry_the_version_columns():
    from repro.bench import throughput as bench

    assert tuple(bench.versions()) == contracts.BENCH_VERSION_COLUMNS


def test_metrics_csv_starts_with_the_shared_columns(tmp_path):
    rows = [{"env_steps": 0, "raw_steps": 0, "reward": 0.0, "success": 0.0, "easy_success": 0.0,
             "sps": None, "extra": 1.0}]
    text = formats.metrics_csv(rows, [*contracts.SHARED_COLUMNS, "extra"])
    assert text.splitlines()[0].split(",")[:len(contracts.SHARED_COLUMNS)] == list(contracts.SHARED_COLUMNS)
    with pytest.raises(formats.MetricsError, match="lacks the shared columns"):
        formats.parse_metrics("env_steps,reward\n0,1\n")


# ---------------------------------------------------------------- the done rule


def _rows(steps, reward_last=0.5):
    return [{"env_steps": s, "raw_steps": 5 * s, "reward": reward_last if i == len(steps) - 1 else 0.1,
             "success": 0.0, "easy_success": 0.0, "sps": None if i == 0 else 100.0}
            for i, s in enumerate(steps)]


def test_is_done_is_the_runs_rule(tmp_path):
    budget = experiments.SCALES["smoke"].env_steps
    tmp_path = tmp_path / "results"  # the results layout is a folder named results
    done = contracts.run_dir("smoke", "crl_4c_pd5", 0, tmp_path)
    RunFolder(done, Identity("smoke", "crl_4c_pd5", 0)).write_run(_rows([0, budget // 2, budget]))
    short = contracts.run_dir("smoke", "crl_4c_pd5", 1, tmp_path)
    RunFolder(short, Identity("smoke", "crl_4c_pd5", 1)).write_run(_rows([0, budget // 2]))
    diverged = contracts.run_dir("smoke", "crl_4c_pd5", 2, tmp_path)
    RunFolder(diverged, Identity("smoke", "crl_4c_pd5", 2)).write_run(_rows([0, budget // 2, budget], math.nan))
    elsewhere = contracts.run_dir("smoke", "crl_4c_pd5", 3, tmp_path)  # run.json of seed 0
    RunFolder(elsewhere, Identity("smoke", "crl_4c_pd5", 0)).write_run(_rows([0, budget // 2, budget]))
    absent = contracts.run_dir("smoke", "crl_4c_pd5", 4, tmp_path)

    expected = {done: "complete", short: "incomplete", diverged: "complete", elsewhere: "invalid",
                absent: "absent"}
    for folder, state in expected.items():
        assert done_rule.run_state(folder) == done_rule.inspect_run(folder).state == state, folder
        assert done_rule.is_done(folder) == (state == "complete")
    # outside the layout, the run is the one `expect` names
    outside = tmp_path / "anywhere"
    RunFolder(outside, Identity("smoke", "crl_4c_pd5", 5)).write_run(_rows([0, budget // 2, budget]))
    assert done_rule.is_done(outside, Identity("smoke", "crl_4c_pd5", 5))
    assert not done_rule.is_done(outside, Identity("smoke", "crl_4c_pd5", 6))


# ---------------------------------------------------------------- imports


def test_contracts_imports_no_jax_no_pandas_no_other_repro_module():
    code = ("import sys, repro.contracts; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('jax', 'pandas', 'numpy') "
            "or (m.startswith('repro.') and m not in ('repro.contracts', 'repro._xla_flags'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         check=True).stdout
    assert out.strip() == "[]", out


def test_identity_is_one_class():
    assert contracts.Identity is contracts.Identity
    assert dataclasses.astuple(Identity("s", "e", 1)) == ("s", "e", 1)
