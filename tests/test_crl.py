"""Tests of CRL / StableCRL: losses against numpy, diagnostics on constructed batches,
configs of the registry, and a CPU learning test (issue 4, item 8).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repro.registry import config as run_config
from repro.registry import experiments
from repro.agents.crl import losses
from repro.agents.crl import train as crl_train
from repro.agents.crl.config import CRLConfig, config_for
from repro.task import Task
from standins import CubeStandIn


# ------------------------------------------------------------------ losses

def _np_logits(sa, g):
    return -np.sqrt(((sa[:, None, :] - g[None, :, :]) ** 2).sum(-1))


def _np_logsumexp(x):
    m = x.max(1, keepdims=True)
    return (m + np.log(np.exp(x - m).sum(1, keepdims=True)))[:, 0]


def test_infonce_matches_numpy():
    rng = np.random.default_rng(0)
    sa = rng.normal(size=(7, 5)).astype(np.float64)
    g = rng.normal(size=(7, 5)).astype(np.float64)
    logits = np.asarray(losses.energy_logits(jnp.asarray(sa, jnp.float32), jnp.asarray(g, jnp.float32)))
    ref_logits = _np_logits(sa, g)
    np.testing.assert_allclose(logits, ref_logits, rtol=1e-5, atol=1e-5)
    # Forward InfoNCE: -mean_i [l_ii - log sum_j exp l_ij], written as a softmax cross-entropy.
    softmax = np.exp(ref_logits) / np.exp(ref_logits).sum(1, keepdims=True)
    infonce = -np.mean(np.log(np.diag(softmax)))
    lse = _np_logsumexp(ref_logits)
    for cost in (0.0, 0.1, 1.0):
        loss, aux = losses.critic_loss(jnp.asarray(ref_logits, jnp.float32), logsumexp_cost=cost)
        np.testing.assert_allclose(float(loss), infonce + cost * np.mean(lse ** 2), rtol=1e-5)
        np.testing.assert_allclose(float(aux["infonce"]), infonce, rtol=1e-5)
        np.testing.assert_allclose(float(aux["logsumexp"]), lse.mean(), rtol=1e-5)


def test_infonce_gradient_pulls_positives_together():
    """Gradient descent on the critic loss makes every positive the row's largest logit."""
    rng = np.random.default_rng(1)
    sa = jnp.asarray(rng.normal(size=(6, 3)), jnp.float32)
    g = jnp.asarray(rng.normal(size=(6, 3)), jnp.float32)

    def loss(sa):
        return losses.critic_loss(losses.energy_logits(sa, g), logsumexp_cost=0.1)[0]

    sa = jax.jit(lambda sa: jax.lax.fori_loop(0, 300, lambda _, x: x - 0.1 * jax.grad(loss)(x),
                                              sa))(sa)
    acc = losses.critic_diagnostics(losses.energy_logits(sa, g), g, g)["critic_accuracy"]
    assert float(acc) == 1.0


def test_actor_loss_matches_formula():
    log_prob = jnp.array([-1.0, 0.5, 2.0])
    q = jnp.array([-3.0, -1.0, -0.5])
    for alpha in (0.1, 0.01):
        expected = np.mean(alpha * np.asarray(log_prob) - np.asarray(q))
        np.testing.assert_allclose(float(losses.actor_loss(log_prob, q, entropy_cost=alpha)),
                                   expected, rtol=1e-6)


def test_actor_q_is_the_critic_logits_diagonal():
    """The actor climbs the critic the InfoNCE loss trains: for one batch, its Q equals the
    diagonal of the critic's logits, and both equal -||phi - psi|| computed in numpy."""
    env = CubeStandIn()
    nets = crl_train._networks(dataclasses.replace(POINT_CFG, width=8), env)
    critic = nets.init(jax.random.key(3)).critic
    k_obs, k_act, k_goal = jax.random.split(jax.random.key(4), 3)
    obs = jax.random.normal(k_obs, (5, env.observation_size))
    action = jax.random.uniform(k_act, (5, env.action_size), minval=-1, maxval=1)
    goal = jax.random.normal(k_goal, (5, env.goal_size))
    goal_repr = nets.goal_encoder.apply(critic["goal_encoder"], goal)
    q = crl_train.actor_q(nets, critic, obs, action, goal_repr)
    logits = crl_train.critic_logits(nets, critic, obs, action, goal)
    np.testing.assert_allclose(np.asarray(q), np.diagonal(np.asarray(logits)), rtol=1e-6)
    sa_repr = np.asarray(nets.sa_encoder.apply(critic["sa_encoder"], obs, action), np.float64)
    expected = -np.linalg.norm(sa_repr - np.asarray(goal_repr, np.float64), axis=-1)
    np.testing.assert_allclose(np.asarray(q), expected, rtol=1e-5)
    assert np.ptp(np.asarray(logits)) > 0  # distinct rows: the diagonal is a real check


# ------------------------------------------------------------------ diagnostics

def test_diagnostics_when_the_shortcut_is_perfect():
    """Goals a small step from their own state: -||s - g|| ranks every positive first."""
    rng = np.random.default_rng(2)
    states = rng.uniform(-1, 1, size=(32, 3))
    goals = states + 1e-3 * rng.normal(size=states.shape)
    # Representations: positives at distance 1, negatives at distance 3 (ratio 3), one row wrong.
    b = 32
    dist = np.full((b, b), 3.0)
    np.fill_diagonal(dist, 1.0)
    dist[5, 9] = 0.5  # row 5's best goal is column 9: critic accuracy 31/32
    d = losses.critic_diagnostics(jnp.asarray(-dist, jnp.float32), jnp.asarray(states, jnp.float32),
                                  jnp.asarray(goals, jnp.float32))
    assert float(d["shortcut_accuracy"]) == 1.0
    np.testing.assert_allclose(float(d["critic_accuracy"]), 31 / 32)
    neg = (3.0 * (b * b - b - 1) + 0.5) / (b * b - b)
    np.testing.assert_allclose(float(d["distance_ratio"]), neg / 1.0, rtol=1e-6)


def test_diagnostics_when_the_shortcut_is_at_chance():
    """Each goal lies next to the *next* row's state except for one fixed point in B rows:
    the shortcut is right on exactly 1 / B of the rows, the chance rate of a B-way choice."""
    b = 16
    states = np.stack([np.arange(b) * 1.0, np.zeros(b), np.zeros(b)], 1)
    perm = np.array([0] + list(range(2, b)) + [1])  # row 0 fixed; rows 1 .. B-1 one cycle
    # Goal j sits on state perm[j]: the nearest goal to state i is the j with perm[j] = i.
    goals = states[perm] + 0.01
    np.testing.assert_equal(sorted(perm), np.arange(b))
    fixed_points = int(np.sum(perm == np.arange(b)))
    assert fixed_points == 1
    dist = np.ones((b, b))  # the critic: every goal at the same distance -> ratio 1
    d = losses.critic_diagnostics(jnp.asarray(-dist, jnp.float32), jnp.asarray(states, jnp.float32),
                                  jnp.asarray(goals, jnp.float32))
    np.testing.assert_allclose(float(d["shortcut_accuracy"]), 1 / b)
    np.testing.assert_allclose(float(d["distance_ratio"]), 1.0, rtol=1e-6)


def test_diagnostics_shortcut_on_independent_goals_is_near_chance():
    rng = np.random.default_rng(3)
    b = 512
    s = jnp.asarray(rng.normal(size=(b, 6)), jnp.float32)
    g = jnp.asarray(rng.normal(size=(b, 6)), jnp.float32)
    acc = float(losses.critic_diagnostics(-jnp.ones((b, b)), s, g)["shortcut_accuracy"])
    assert acc < 6 / b  # chance is 1 / b; 6 / b is about 4 sd above it


def test_raw_distance_ratio_matches_numpy():
    """Mean negative over mean positive ||s_i - g_j|| on raw goal coordinates, independent
    of the critic's logits (which give the representation-space ratio)."""
    rng = np.random.default_rng(5)
    b = 24
    states = rng.uniform(-0.3, 0.3, size=(b, 6))
    goals = states + rng.normal(scale=0.02, size=states.shape)
    logits = -rng.uniform(1.0, 4.0, size=(b, b))
    d = losses.critic_diagnostics(jnp.asarray(logits, jnp.float32),
                                  jnp.asarray(states, jnp.float32), jnp.asarray(goals, jnp.float32))
    dist = np.linalg.norm(states[:, None, :] - goals[None, :, :], axis=-1)
    off = ~np.eye(b, dtype=bool)
    np.testing.assert_allclose(float(d["raw_distance_ratio"]),
                               dist[off].mean() / np.diag(dist).mean(), rtol=1e-4)
    rep = -logits
    np.testing.assert_allclose(float(d["distance_ratio"]), rep[off].mean() / np.diag(rep).mean(),
                               rtol=1e-5)
    assert float(d["raw_distance_ratio"]) > 5.0  # positives 2 cm away, negatives tens of cm


# ------------------------------------------------------------------ configs

CRL_EXPERIMENTS = [n for n, e in experiments.EXPERIMENTS.items() if e.agent == "crl"]


@pytest.mark.parametrize("scale", list(experiments.SCALES))
def test_config_for_every_crl_experiment(scale):
    sc = experiments.get_scale(scale)
    for name in CRL_EXPERIMENTS:
        exp = experiments.get_experiment(name)
        cfg = config_for(exp, sc)
        assert cfg.repetition_factor == exp.repetition_factor
        assert cfg.batch_rows % cfg.repetition_factor == 0
        assert cfg.batch_rows > cfg.batch_size - cfg.repetition_factor
        assert cfg.num_trajectories >= 2
        assert cfg.entropy_cost == (exp.entropy_cost if exp.entropy_cost is not None else 0.1)
        if sc.max_width is not None:
            # A capped residual tower keeps its smallest legal depth, one block of 4 (config_for).
            cap = max(sc.max_depth, 4) if cfg.architecture == "residual" else sc.max_depth
            assert cfg.width <= sc.max_width and cfg.depth <= cap
        elif exp.depth is not None:
            assert (cfg.depth, cfg.width) == (exp.depth, exp.width)
        # The buffer is filled before the readiness test (train_iteration), so a first chunk
        # that stores exactly min_replay_size decisions per column learns in its last iteration.
        assert cfg.min_replay_size <= cfg.iterations_per_chunk * cfg.unroll_length, \
            "the first chunk must reach the learning phase"
        assert CRLConfig.from_dict(dataclasses.asdict(cfg)) == cfg


def test_stablecrl_is_a_config_of_crl():
    paper = experiments.get_scale("paper")
    crl = config_for(experiments.get_experiment("crl_4c_pd5"), paper)
    stable = config_for(experiments.get_experiment("stablecrl_4c_pd5"), paper)
    diff = {f.name for f in dataclasses.fields(CRLConfig)
            if getattr(crl, f.name) != getattr(stable, f.name)}
    assert diff == {"experiment", "repetition_factor", "entropy_cost"}
    assert (stable.repetition_factor, stable.entropy_cost) == (12, 0.01)
    assert stable.batch_rows == 1020 and crl.batch_rows == 1024
    scaled = config_for(experiments.get_experiment("stablecrl_scaled_4c_pd5"), paper)
    assert (scaled.architecture, scaled.depth, scaled.width) == ("residual", 32, 1024)
    # BuilderBench CRL defaults.
    assert (crl.num_envs, crl.unroll_length, crl.batch_size, crl.gradient_steps_per_iteration) == (
        1024, 64, 1024, 64)
    assert (crl.actor_learning_rate, crl.critic_learning_rate, crl.rep_size) == (3e-4, 3e-4, 64)
    assert (crl.buffer_capacity, crl.min_replay_size, crl.discount) == (10_000, 1_000, 0.99)
    # The authors' schedule: 50 evaluations after training chunks (we add one before), a
    # hard reset every (2e8 // (1024 * 64)) // 50 = 61 iterations, first-state auto-resets.
    assert crl.num_chunks == 50 and crl.hard_reset_interval == 61 and crl.task.auto_reset == "first_state"
    # StableCRL-Scaled scales the actor's residual branches only (crl-block-pd.py, the
    # registry's why); plain towers have none.
    assert scaled.scale_actor_branches and not scaled.scale_critic_branches
    assert not (crl.scale_actor_branches or crl.scale_critic_branches)
    assert experiments.get_experiment("stablecrl_scaled_4c_pd5").why == experiments.WHY_SCALED_BRANCHES
    assert "--set scale_critic_branches=true" in experiments.WHY_SCALED_BRANCHES


def test_stablecrl_scaled_critic_scaling_runs_with_set():
    """The other choice (the encoders' branches / sqrt(8) too, as the mirror-edited
    stable_crl.py) is one --set away, and it changes the critic's towers."""
    from repro.agents.crl import networks as crl_networks

    base = run_config.resolve("stablecrl_scaled_4c_pd5", "smoke")
    both = run_config.resolve("stablecrl_scaled_4c_pd5", "smoke", ["scale_critic_branches=true"])
    assert not base.agent.scale_critic_branches and both.agent.scale_critic_branches
    assert both.agent.scale_actor_branches and both.agent.depth == base.agent.depth
    outs = []
    for cfg in (base.agent, both.agent):  # two blocks (the smoke scale caps the depth at one)
        nets = crl_networks.make_networks(
            architecture=cfg.architecture, width=16, depth=8, rep_size=4, obs_size=20,
            goal_size=6, action_size=5, scale_actor_branches=cfg.scale_actor_branches,
            scale_critic_branches=cfg.scale_critic_branches)
        params = nets.init(jax.random.key(0))
        goal = jnp.linspace(-1, 1, 12).reshape(2, 6)
        outs.append(np.asarray(nets.goal_encoder.apply(params.goal_encoder, goal)))
    assert not np.allclose(outs[0], outs[1])


@pytest.mark.parametrize("name,early", [
    ("crl_4c_raw", False),         # the authors' crl.py (9b18a4d): env_early_termination False
    ("crl_4c_pd5", False),         # crl_pd.py: False
    ("crl_4c_pd1", False),         # crl_pd.py with a duration of 1
    ("stablecrl_4c_raw", False),   # stable_crl.py: False
    ("stablecrl_scaled_5c_raw", False),
    ("crl_4c_pd5_res16x256", False),  # crl-block-pd.py: False
])
def test_early_termination_follows_the_authors_scripts(name, early):
    for scale in ("smoke", "paper"):
        assert config_for(experiments.get_experiment(name), experiments.get_scale(scale)).task.early_termination is early


def test_figure5_towers_are_crl_block_pd_defaults():
    """16 x 256 is 16 residual blocks (64 Dense layers after the stem); the actor's branches
    are scaled by 1 / sqrt(blocks), the encoders' are not (crl-block-pd.py)."""
    paper = experiments.get_scale("paper")
    narrow = config_for(experiments.get_experiment("crl_4c_pd5_res16x256"), paper)
    wide = config_for(experiments.get_experiment("crl_4c_pd5_res32x1024"), paper)
    assert (narrow.architecture, narrow.depth // 4, narrow.width) == ("residual", 16, 256)
    assert (wide.architecture, wide.depth // 4, wide.width) == ("residual", 8, 1024)
    for cfg in (narrow, wide):
        assert cfg.scale_actor_branches and not cfg.scale_critic_branches


def test_config_rejects_batch_smaller_than_r():
    with pytest.raises(ValueError):
        CRLConfig(batch_size=8, repetition_factor=12)
    with pytest.raises(ValueError):
        config_for(experiments.get_experiment("ppo_3c_pd5"), experiments.get_scale("smoke"))


# ------------------------------------------------------------------ training loop (stand-in env)

POINT_CFG = CRLConfig(
    task=Task(num_cubes=1), env_steps=3 * 8 * 12 * 2, num_evals=3, eval_episodes=16, num_envs=8,
    unroll_length=12, buffer_capacity=40, min_replay_size=12, batch_size=30,
    gradient_steps_per_iteration=3, width=16, depth=2, repetition_factor=4,
    hard_reset_interval=0,
)


@pytest.fixture(scope="module")
def point_agent():
    return crl_train.make_agent(POINT_CFG, CubeStandIn())


def test_train_chunk_metrics_buffer_and_counters(point_agent):
    cfg = POINT_CFG
    assert cfg.iterations_per_chunk == 3 and point_agent.steps_per_chunk == 3 * 8 * 12
    state = point_agent.init(jax.random.key(0))
    state, metrics = point_agent.train_chunk(state)
    assert set(metrics) == set(crl_train.METRIC_NAMES)
    assert all(np.isfinite(float(v)) for v in metrics.values())
    assert 0.0 <= float(metrics["critic_accuracy"]) <= 1.0
    assert int(state.iteration) == 3 and int(state.buffer.size) == 36
    assert int(state.gradient_steps) == 3 * 3  # min_replay_size 12 is reached by iteration 1
    state, _ = point_agent.train_chunk(state)
    assert int(state.buffer.size) == 40 and int(state.gradient_steps) == 18
    # AutoReset's episode ids line up with the stored observations: each complete episode
    # of 8 decisions holds exactly 8 stored states (its final observation is replaced by
    # the next episode's first), and ids grow by one at each boundary.
    ids = np.asarray(state.buffer.episode)[np.asarray(
        crl_train.replay.physical_slot(state.buffer, jnp.arange(40)))]
    for col in ids.T:
        assert set(np.diff(col)) <= {0, 1}
        lengths = np.bincount(col - col.min())
        np.testing.assert_array_equal(lengths[1:-1], 8)
    ev = point_agent.evaluate(state, jax.random.key(1))
    assert set(ev) == {"reward", "success", "easy_success"}


@pytest.mark.slow
def test_seeds_vmap_and_determinism(point_agent):
    keys = jax.random.split(jax.random.key(7), 2)
    batched = jax.vmap(point_agent.init)(keys)
    batched, metrics = jax.jit(jax.vmap(point_agent.train_chunk))(batched)
    alone, alone_metrics = point_agent.train_chunk(point_agent.init(keys[1]))
    again, _ = point_agent.train_chunk(point_agent.init(keys[1]))
    leaves = lambda t: jax.tree.leaves(t.params)  # noqa: E731
    for a, b in zip(leaves(alone), leaves(again)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))  # same seed, same run
    for a, b in zip(leaves(alone), leaves(batched)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b)[1], rtol=1e-4, atol=1e-5)
    first = [np.asarray(x)[0] for x in leaves(batched)]
    assert any(not np.allclose(f, np.asarray(x)) for f, x in zip(first, leaves(alone)))
    np.testing.assert_allclose(float(metrics["critic_loss"][1]),
                               float(alone_metrics["critic_loss"]), rtol=1e-4)


def test_hard_reset_keeps_episode_ids_growing_and_draws_new_goals():
    """With hard_reset_interval 2 every column starts a new episode (id + 1) after each
    second iteration, with a new start and goal; between hard resets a finished episode
    restarts from the column's first state (same goal)."""
    cfg = dataclasses.replace(POINT_CFG, hard_reset_interval=2, unroll_length=5,
                              buffer_capacity=40, env_steps=8 * 5 * 4 * 2)
    assert cfg.iterations_per_chunk == 4
    agent = crl_train.make_agent(cfg, CubeStandIn())
    state = agent.init(jax.random.key(2))
    first_goal = np.asarray(state.env_state.goal)
    state, _ = agent.train_chunk(state)
    ids = np.asarray(state.buffer.episode)[np.asarray(
        crl_train.replay.physical_slot(state.buffer, jnp.arange(20)))]  # (20 decisions, 8 envs)
    # Decisions 0-9 are before the first hard reset, 10-19 after it: 10 decisions with
    # episodes of 8 give ids 0, 1 before and 2, 3 after (the hard reset ends episode 1).
    np.testing.assert_array_equal(ids[:8], 0)
    np.testing.assert_array_equal(ids[8:10], 1)
    np.testing.assert_array_equal(ids[10:18], 2)
    np.testing.assert_array_equal(ids[18:20], 3)
    # Two hard resets (after iterations 2 and 4): the goals are new.
    assert not np.isclose(first_goal, np.asarray(state.env_state.goal)).any()
    # The starts of episodes 0 and 1 (first-state auto-reset) are equal; those of 1 and 2
    # (across the hard reset) are not.
    obs = np.asarray(state.buffer.obs)[np.asarray(
        crl_train.replay.physical_slot(state.buffer, jnp.arange(20)))]
    np.testing.assert_allclose(obs[0, :, :3], obs[8, :, :3], rtol=0, atol=1e-6)
    assert not np.isclose(obs[8, :, :3], obs[10, :, :3]).all(axis=-1).any()


# ------------------------------------------------------------------ CPU learning test

LEARN_CFG = CRLConfig(
    experiment="learning_test_1c_pd5",
    # the episode shortened for this test only: 20 decisions (the task has 30)
    task=Task(num_cubes=1, control="pd", pd_steps=5, episode_steps=100),
    env_steps=16_000, num_evals=2, eval_episodes=32,
    num_envs=32, unroll_length=20, buffer_capacity=400, min_replay_size=20,
    batch_size=256, gradient_steps_per_iteration=16, width=64, depth=2,
)


@pytest.mark.slow
def test_crl_learns_one_cube_pd5():
    """CRL on 1 cube with PD-5 (20-decision episodes) after 16k decisions: its deterministic
    policy ends much closer to the goals than the untrained one (the assert asks for +15
    reward of 100, and more easy successes than before). Measured in issue 24 (seed 0 /
    seed 1, before and after its sampler and PD-observation changes): 25-32 -> 43-52
    reward, every run at least +17; easy success after training 0.06-0.53 of the 32
    episodes, too noisy at this size for a margin, so it only has to rise."""
    agent = crl_train.make_agent(LEARN_CFG)
    state = agent.init(jax.random.key(0))
    eval_key = jax.random.key(1)
    before = {k: float(v) for k, v in agent.evaluate(state, eval_key).items()}
    state, metrics = agent.train_chunk(state)
    after = {k: float(v) for k, v in agent.evaluate(state, eval_key).items()}
    assert after["reward"] > before["reward"] + 15, (before, after)
    assert after["easy_success"] > before["easy_success"], (before, after)
    assert float(metrics["critic_accuracy"]) > 1.0 / LEARN_CFG.batch_rows
