"""PPO: GAE, the loss, the normaliser and the config against independent references; the
agent's interface on a stand-in env; and a learning test on the real one-cube PD-5 task."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repro.registry import experiments
from repro.registry import config as run_config
from repro.agents.ppo import losses
from repro.agents.ppo import networks as ppo_networks
from repro.agents.ppo.config import PPOConfig, config_for
from standins import LineEnv

# ---------------------------------------------------------------- GAE


def gae_loop(rewards, values, next_values, terminations, ends, discount, lam):
    """Textbook GAE, one environment and one step at a time, backwards."""
    T, N = rewards.shape
    adv = np.zeros((T, N))
    for n in range(N):
        running = 0.0
        for t in reversed(range(T)):
            if ends[t, n]:
                running = 0.0  # nothing after the episode's end flows back into it
            bootstrap = 0.0 if terminations[t, n] else next_values[t, n]
            delta = rewards[t, n] + discount * bootstrap - values[t, n]
            running = delta + discount * lam * running
            adv[t, n] = running
    return adv


def test_gae_matches_python_loop():
    rng = np.random.default_rng(0)
    T, N = 11, 4
    rewards, values, next_values = (rng.normal(size=(T, N)) for _ in range(3))
    ends = rng.random((T, N)) < 0.25
    terminations = ends & (rng.random((T, N)) < 0.5)
    assert ends.any() and terminations.any() and (ends & ~terminations).any()
    got = losses.gae(
        jnp.asarray(rewards, jnp.float32), jnp.asarray(values, jnp.float32),
        jnp.asarray(next_values, jnp.float32), jnp.asarray(terminations, jnp.float32),
        jnp.asarray(ends, jnp.float32), discount=0.97, gae_lambda=0.9,
    )
    want = gae_loop(rewards, values, next_values, terminations, ends, 0.97, 0.9)
    np.testing.assert_allclose(np.asarray(got.advantages), want, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(got.value_targets), want + values, rtol=1e-5, atol=1e-5)


def authors_gae_numpy(rewards, values, bootstrap, terminations, truncations, discount, lam):
    """The authors' ppo.py compute_gae (Brax's), written again in numpy, step by step: the
    next value is the next row's V(s_t+1) (the bootstrap after the last row), deltas and
    advantages are zeroed where truncated; returns (value targets vs, advantages)."""
    T = len(rewards)
    next_v = np.concatenate([values[1:], bootstrap[None]], 0)
    keep = 1.0 - truncations
    deltas = (rewards + discount * (1 - terminations) * next_v - values) * keep
    acc = np.zeros_like(bootstrap)
    vs_minus_v = np.zeros_like(values)
    for t in reversed(range(T)):
        acc = deltas[t] + discount * (1 - terminations[t]) * keep[t] * lam * acc
        vs_minus_v[t] = acc
    vs = vs_minus_v + values
    next_vs = np.concatenate([vs[1:], bootstrap[None]], 0)
    return vs, (rewards + discount * (1 - terminations) * next_vs - values) * keep


def test_policy_advantage_is_the_authors_compute_gae():
    """Without time-limit ends (where the two bootstrap conventions agree: see
    docs/agents_reference.md), the agent's advantage and value target equal the authors'
    compute_gae: r_t + gamma vs_{t+1} - V(s_t), which is not the textbook GAE."""
    rng = np.random.default_rng(7)
    T, N, gamma, lam = 9, 5, 0.99, 0.95
    rewards, values = rng.normal(size=(T, N)), rng.normal(size=(T, N))
    bootstrap = rng.normal(size=N)
    terminations = (rng.random((T, N)) < 0.2).astype(float)
    assert terminations.any()
    next_values = np.concatenate([values[1:], bootstrap[None]], 0)  # V(s'_t) before any reset
    got = losses.gae(*(jnp.asarray(x, jnp.float32) for x in (rewards, values, next_values,
                                                               terminations, terminations)),
                     discount=gamma, gae_lambda=lam)
    vs, adv = authors_gae_numpy(rewards, values, bootstrap, terminations, np.zeros((T, N)), gamma, lam)
    np.testing.assert_allclose(np.asarray(got.value_targets), vs, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(got.return_advantages), adv, rtol=1e-5, atol=1e-5)
    assert not np.allclose(np.asarray(got.advantages), adv, atol=1e-2)  # GAE itself differs


def test_gae_ignores_the_value_after_a_terminal_step():
    """A terminal step's next value is never read, even when it is not finite (the value of
    the observation a blown-up physics state left behind)."""
    rewards, values = jnp.ones((3, 1)), jnp.zeros((3, 1))
    next_values = jnp.array([[0.5], [jnp.nan], [0.25]])
    terminations = jnp.array([[0.0], [1.0], [0.0]])
    got = losses.gae(rewards, values, next_values, terminations, terminations,
                     discount=0.9, gae_lambda=1.0)
    want = gae_loop(np.ones((3, 1)), np.zeros((3, 1)), np.array([[0.5], [0.0], [0.25]]),
                    np.array([[0], [1], [0]]), np.array([[0], [1], [0]]), 0.9, 1.0)
    np.testing.assert_allclose(np.asarray(got.advantages), want, rtol=1e-6)


def test_gae_lambda_one_is_the_discounted_return():
    """lambda = 1 without episode ends: the target is the discounted return to the end of the
    segment plus the discounted bootstrap value (a closed form, not the loop)."""
    rng = np.random.default_rng(1)
    T, gamma = 6, 0.9
    rewards, values = rng.normal(size=(T, 1)), rng.normal(size=(T + 1, 1))
    zeros = jnp.zeros((T, 1))
    got = losses.gae(jnp.asarray(rewards), jnp.asarray(values[:-1]), jnp.asarray(values[1:]),
                     zeros, zeros, discount=gamma, gae_lambda=1.0)
    for t in range(T):
        ret = sum(gamma ** (k - t) * rewards[k, 0] for k in range(t, T)) + gamma ** (T - t) * values[T, 0]
        assert math.isclose(float(got.value_targets[t, 0]), ret, rel_tol=1e-5, abs_tol=1e-5)


# ---------------------------------------------------------------- the loss


def _numpy_mlp(params, x):
    """Forward pass of a repro.agents.nets.MLP without LayerNorm, from its parameter tree."""
    layers = params["params"]
    names = sorted(layers, key=lambda n: int(n.split("_")[-1]))
    for i, name in enumerate(names):
        x = x @ np.asarray(layers[name]["kernel"]) + np.asarray(layers[name]["bias"])
        if i < len(names) - 1:
            x = x / (1.0 + np.exp(-x))  # swish
    return x


def test_ppo_loss_matches_numpy():
    cfg = PPOConfig(width=5, depth=2, min_std=0.01)
    nets = ppo_networks.make_networks(cfg, action_size=3)
    B, D = 12, 4
    params = nets.init(jax.random.PRNGKey(0), D)
    rng = np.random.default_rng(2)
    inputs = rng.normal(size=(B, D)).astype(np.float32)
    u = rng.normal(size=(B, 3)).astype(np.float32)
    # Old log-probs off by up to +-0.6 from the new ones: ratios on both sides of the clip.
    out = _numpy_mlp(params.policy, inputs.astype(np.float64))
    loc, raw = out[:, :3], out[:, 3:]
    scale = np.log1p(np.exp(raw)) + 0.01
    gauss = -0.5 * ((u - loc) / scale) ** 2 - np.log(scale) - 0.5 * np.log(2 * np.pi)
    logp = np.sum(gauss - np.log(1.0 - np.tanh(u) ** 2), axis=-1)
    old = logp + rng.uniform(-0.6, 0.6, size=B)
    adv = rng.normal(size=B) * 3 + 1
    targets = rng.normal(size=B) * 2
    batch = losses.Minibatch(*(jnp.asarray(a, jnp.float32) for a in (inputs, u, old, adv, targets)))
    key = jax.random.PRNGKey(7)
    hp = dict(clip_epsilon=0.2, value_cost=0.25, entropy_cost=0.05)
    total, m = losses.ppo_loss(params, batch, key, networks=nets, **hp)

    ratio = np.exp(logp - old)
    assert (ratio > 1.2).any() and (ratio < 0.8).any() and (np.abs(ratio - 1) < 0.2).any()
    a = adv  # the loss takes the advantages as given (the agent standardised them already)
    policy_loss = -np.mean(np.minimum(ratio * a, np.clip(ratio, 0.8, 1.2) * a))
    v = _numpy_mlp(params.value, inputs.astype(np.float64))[:, 0]
    value_loss = np.mean((v - targets) ** 2)
    eps = np.asarray(jax.random.normal(key, (B, 3)))  # the entropy estimate's one sample
    sample = loc + scale * eps
    ent = np.sum(0.5 + 0.5 * np.log(2 * np.pi) + np.log(scale) + np.log(1 - np.tanh(sample) ** 2), -1)
    want_total = policy_loss + 0.25 * value_loss - 0.05 * ent.mean()

    close = lambda got, want: np.testing.assert_allclose(float(got), want, rtol=2e-4, atol=2e-5)  # noqa: E731
    close(m.policy_loss, policy_loss)
    close(m.value_loss, value_loss)
    close(m.entropy, ent.mean())
    close(total, want_total)
    close(m.total_loss, want_total)
    close(m.approx_kl, np.mean(ratio - 1 - np.log(ratio)))
    close(m.clip_fraction, np.mean(np.abs(ratio - 1) > 0.2))


def test_advantages_are_standardised_over_the_whole_batch():
    """One mean and one std over every (time, env) element, as the authors' learn_step does
    before its epochs, not per minibatch or per column."""
    adv = np.random.default_rng(3).normal(size=(7, 5)) * np.arange(1, 6) + np.arange(5)
    got = np.asarray(losses.normalize_advantages(jnp.asarray(adv, jnp.float32)))
    want = (adv - adv.mean()) / (adv.std() + 1e-8)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    assert not np.allclose(got.mean(axis=0), 0.0, atol=1e-3)  # columns are not centred one by one


def test_log_prob_is_a_density_of_the_squashed_action():
    """The tanh-Gaussian density integrates to 1 over (-1, 1) (1-D, Riemann sum)."""
    dist = ppo_networks.GaussianParams(loc=jnp.array([[0.4]]), scale=jnp.array([[0.7]]))
    a = np.linspace(-1 + 1e-6, 1 - 1e-6, 200_001)
    u = np.arctanh(a)[:, None]
    dens = np.exp(np.asarray(ppo_networks.log_prob(dist, jnp.asarray(u, jnp.float32))))
    assert abs(np.sum(dens) * (a[1] - a[0]) - 1.0) < 1e-3


def test_log_prob_of_the_stored_pre_tanh_action_is_exact_where_atanh_is_not():
    """The rollout stores u and the ratio recomputes log pi(tanh(u)) from u (as the authors'
    ppo_pd.py stores `raw_action`), so a saturated action costs nothing: against a float64
    reference (norm.logpdf(u) - log(1 - tanh(u)^2) in the stable form) up to |u| = 15. A
    recomputation from the action through atanh, at |a| near 1 in float32, cannot: tanh(9.5)
    rounds to 1 - 6e-8, whose atanh is 8.66, and tanh(15) to 1, whose atanh is inf (issue
    42's first suspect, which this package does not do)."""
    from scipy import stats

    u = np.array([[-15.0, -9.5, -3.0, 0.0, 2.0, 9.5, 15.0]]).T.astype(np.float32)
    loc, scale = 0.3, 1.7
    dist = ppo_networks.GaussianParams(loc=jnp.full_like(jnp.asarray(u), loc),
                                       scale=jnp.full_like(jnp.asarray(u), scale))
    got = np.asarray(ppo_networks.log_prob(dist, jnp.asarray(u)))
    u64 = u[:, 0].astype(np.float64)
    log_det = 2.0 * (np.log(2.0) - np.abs(u64) - np.log1p(np.exp(-2.0 * np.abs(u64))))
    want = stats.norm.logpdf(u64, loc, scale) - log_det
    np.testing.assert_allclose(got, want, rtol=1e-5)
    with np.errstate(divide="ignore"):
        recovered = np.arctanh(np.tanh(u[:, 0]))  # float32, as an action would be stored
    lost = ~np.isfinite(recovered) | (np.abs(recovered - u[:, 0]) > 0.5)
    np.testing.assert_array_equal(lost, np.abs(u[:, 0]) > 9.1)  # 9.5 -> 8.66, 15 -> inf


# ---------------------------------------------------------------- normaliser


def test_input_clip_matches_numpy_and_is_on_by_default():
    """Issue 42: an entry that barely moved in the statistics so far (here spread 3e-5, a
    resting cube's tilt after the first cpu iteration) normalises to ~3e3 once it moves by
    0.1; PPOConfig's default `input_clip` (10) holds it at 10, as np.clip of the numpy
    normalisation. Unclipped (the authors' ppo.py, `input_clip=None`) it stays ~3e3."""
    rng = np.random.default_rng(5)
    data = np.stack([rng.normal(0.0, 1.0, 64), 1.0 + rng.normal(0.0, 3e-5, 64)], -1)
    stats = ppo_networks.update_statistics(ppo_networks.init_statistics(2), jnp.asarray(data, jnp.float32))
    probe = np.array([[0.5, 1.1], [-30.0, 0.9]], np.float32)
    mean, std = data.mean(0), np.clip(data.std(0), 1e-6, 1e6)
    clip = PPOConfig().input_clip
    assert clip == 10.0
    got = np.asarray(ppo_networks.normalize(stats, jnp.asarray(probe), True, clip))
    np.testing.assert_allclose(got, np.clip((probe - mean) / std, -clip, clip), rtol=1e-3, atol=1e-4)
    raw = np.asarray(ppo_networks.normalize(stats, jnp.asarray(probe), True, None))
    assert np.abs(raw[:, 1]).min() > 1e3 and np.abs(got).max() == clip




def test_running_statistics_match_numpy():
    rng = np.random.default_rng(3)
    batches = [rng.normal(loc=3.0, scale=s, size=(n, 4)) for s, n in ((0.5, 7), (2.0, 30), (1.0, 1))]
    stats = ppo_networks.init_statistics(4)
    for b in batches:
        stats = ppo_networks.update_statistics(stats, jnp.asarray(b, jnp.float32))
    everything = np.concatenate(batches)
    assert float(stats.count) == len(everything)
    np.testing.assert_allclose(np.asarray(stats.mean), everything.mean(0), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(stats.sum_sq) / len(everything), everything.var(0), rtol=1e-4)
    x = everything[:3].astype(np.float32)
    want = (x - everything.mean(0)) / np.clip(np.sqrt(everything.var(0)), 1e-6, 1e6)
    np.testing.assert_allclose(np.asarray(ppo_networks.normalize(stats, jnp.asarray(x, jnp.float32))),
                               want, rtol=1e-4, atol=1e-5)
    assert np.array_equal(np.asarray(ppo_networks.normalize(ppo_networks.init_statistics(4), x)), x)


def test_normaliser_std_is_clipped_to_1e_6_and_1e6():
    """BuilderBench's running statistics: std = clip(sqrt(var), 1e-6, 1e6), no epsilon under
    the root. A column of spread 1e-8 (std 1e-8 -> 1e-6) and one of spread 1e8 (-> 1e6) tell
    it from sqrt(var + 1e-8) (floor 1e-4) and from an unclipped std."""
    base = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 3.0]])
    data = np.array([0.5, 0.02, 0.0]) + (base - base.mean(0)) * np.array([1e-8, 1e8, 2.0])
    stats = ppo_networks.update_statistics(ppo_networks.init_statistics(3),
                                           jnp.asarray(data, jnp.float32))
    probe = np.array([[0.5 + 1e-6, 0.02 + 1e6, 2.0 + 2.0]], np.float32)
    got = np.asarray(ppo_networks.normalize(stats, jnp.asarray(probe)))
    mean = np.asarray(stats.mean)
    var = np.asarray(stats.sum_sq) / 2.0
    std = np.clip(np.sqrt(var), 1e-6, 1e6)
    assert std[0] == np.float32(1e-6) and std[1] == np.float32(1e6) and abs(std[2] - 2.0) < 1e-5
    np.testing.assert_allclose(got, (probe - mean) / std, rtol=1e-4)
    assert abs(got[0, 0] - 1.0) < 0.1  # (1e-6 above the mean) / 1e-6; with a 1e-4 floor: 0.01


# ---------------------------------------------------------------- config


def test_paper_config_is_the_builderbench_default():
    cfg = config_for(experiments.get_experiment("ppo_4c_pd5"), experiments.get_scale("paper"))
    assert (cfg.num_envs, cfg.unroll_length, cfg.num_minibatches, cfg.num_epochs) == (2048, 160, 32, 8)
    assert (cfg.learning_rate, cfg.entropy_cost, cfg.discount, cfg.gae_lambda) == (1e-4, 0.02, 0.99, 0.95)
    assert (cfg.clip_epsilon, cfg.value_cost, cfg.depth, cfg.width) == (0.3, 0.25, 4, 256)
    assert cfg.normalize_observations and cfg.normalize_advantage and cfg.architecture == "mlp"
    assert (cfg.task.num_cubes, cfg.task.control, cfg.task.pd_steps, cfg.task.episode_steps) == (4, "pd", 5, None)
    # 2e8 decisions in the authors' 50 evaluation intervals of whole 2048 x 160 iterations.
    assert cfg.num_chunks == 50
    assert cfg.iterations_per_chunk == math.ceil(2e8 / (2048 * 160 * 50))
    assert cfg.num_chunks * cfg.iterations_per_chunk * cfg.steps_per_iteration >= 2e8
    # Authors' ppo_pd.py / ppo.py: first-state auto-resets, a hard reset every
    # (2e8 // (2048 * 160)) // 50 = 12 iterations, early termination only with raw actions.
    assert (cfg.task.auto_reset, cfg.hard_reset_interval, cfg.task.early_termination) == ("first_state", 12, False)
    raw = config_for(experiments.get_experiment("ppo_4c_raw"), experiments.get_scale("paper"))
    assert raw.task.early_termination


def test_config_for_applies_overrides_and_scale_caps():
    exp = dataclasses.replace(experiments.get_experiment("ppo_3c_raw"), width=512, depth=8,
                              entropy_cost=0.005, architecture="residual")
    gpu = experiments.get_scale("gpu")
    cfg = config_for(exp, gpu)
    assert (cfg.width, cfg.depth, cfg.entropy_cost, cfg.architecture) == (512, 8, 0.005, "residual")
    assert (cfg.task.control, cfg.task.num_cubes, cfg.env_steps, cfg.eval_episodes) == ("raw", 3, gpu.env_steps, 128)
    assert cfg.num_evals == gpu.num_evals
    smoke = config_for(exp, experiments.get_scale("smoke"))
    assert (smoke.width, smoke.depth) == (32, 4)  # capped by the smoke scale
    assert smoke.num_envs < 2048 and smoke.unroll_length < 160 and smoke.task.episode_steps == 60
    assert smoke.num_epochs == 8 and smoke.entropy_cost == 0.005  # the algorithm is unchanged
    with pytest.raises(ValueError, match="not PPO"):
        config_for(experiments.get_experiment("crl_4c_pd5"), experiments.get_scale("smoke"))
    with pytest.raises(ValueError, match="divisible"):
        PPOConfig(num_envs=10, unroll_length=3, num_minibatches=4)
    with pytest.raises(ValueError, match="whole time steps"):  # 8 x 6 = 48 transitions: not enough
        PPOConfig(num_envs=8, unroll_length=6, num_minibatches=4)


def test_every_ppo_experiment_resolves():
    for name, exp in experiments.EXPERIMENTS.items():
        if exp.agent == "ppo":
            for scale in experiments.SCALES:
                cfg = PPOConfig.from_dict(run_config.resolve(name, scale).to_dict()["agent"])
                assert cfg.experiment == name and cfg.unroll_length % cfg.num_minibatches == 0


def test_minibatches_are_whole_time_steps():
    """The authors' shuffle_and_reshape: each epoch permutes the time axis only, so a
    minibatch holds T / M whole time steps of all N environments, and the M minibatches
    together hold every time step once. A shuffle of all T x N transitions fails this."""
    from repro.agents.ppo.train import time_step_minibatches

    T, N, M = 12, 7, 4
    t, n = np.meshgrid(np.arange(T), np.arange(N), indexing="ij")
    batch = {"code": jnp.asarray(np.stack([t, n], -1)), "value": jnp.asarray(t * 100.0 + n)}
    for seed in range(3):
        mb = jax.tree.map(np.asarray, time_step_minibatches(batch, jax.random.key(seed), M))
        assert mb["code"].shape == (M, T // M, N, 2)
        steps = mb["code"][..., 0]
        assert (steps == steps[..., :1]).all(), "a row of a minibatch mixes time steps"
        np.testing.assert_array_equal(mb["code"][..., 1], np.broadcast_to(np.arange(N), (M, T // M, N)))
        np.testing.assert_array_equal(np.sort(steps[..., 0].reshape(-1)), np.arange(T))
        np.testing.assert_array_equal(mb["value"], steps * 100.0 + mb["code"][..., 1])  # one permutation for all fields
    orders = [np.asarray(time_step_minibatches(batch, jax.random.key(s), M)["code"])[..., 0, 0].reshape(-1)
              for s in range(3)]
    assert not all(np.array_equal(orders[0], o) for o in orders[1:]), "the time order is not shuffled"


# ---------------------------------------------------------------- the agent (stand-in env)


POINT_PPO_CFG = PPOConfig(num_envs=8, unroll_length=4, num_minibatches=2, num_epochs=2, width=8,
                          depth=1, env_steps=64, num_evals=3, eval_episodes=4,
                          hard_reset_interval=0)


@pytest.fixture(scope="module")
def point_env():
    return LineEnv()


@pytest.fixture(scope="module")
def point_agent(point_env):
    from repro.agents.ppo.train import make_agent

    return POINT_PPO_CFG, make_agent(POINT_PPO_CFG, env=point_env)


def test_agent_interface(point_agent, point_env):
    cfg, agent = point_agent
    assert agent.steps_per_chunk == cfg.iterations_per_chunk * 8 * 4 == 32
    assert agent.raw_steps_per_chunk == 32 * point_env.raw_steps_per_decision
    assert agent.num_chunks == 2
    state = agent.init(jax.random.PRNGKey(0))
    before = jax.tree.map(np.asarray, state.params)
    state, metrics = agent.train_chunk(state)
    assert int(state.iteration) == cfg.iterations_per_chunk
    assert set(metrics) == {"total_loss", "policy_loss", "value_loss", "entropy", "approx_kl",
                            "clip_fraction", "max_abs_log_ratio", "start_approx_kl",
                            "start_clip_fraction", "max_abs_input", "train_reward",
                            "nonfinite_episodes", "terminated_episodes", "numeric_fault"}
    assert all(np.ndim(v) == 0 and np.isfinite(v) for v in metrics.values())
    changed = jax.tree.map(lambda a, b: not np.array_equal(a, np.asarray(b)), before, state.params)
    assert all(jax.tree.leaves(changed))
    result = agent.evaluate(state, jax.random.PRNGKey(1))
    assert set(result) == {"reward", "success", "easy_success"}
    assert float(state.normalizer.count) == cfg.iterations_per_chunk * 32


def test_the_update_starts_at_ratio_one(point_env):
    """Issue 42: by default (`loss_normalizer="rollout"`) the update evaluates the policy
    under the statistics the rollout acted with, so before the first gradient step every
    ratio is exactly 1 (start_approx_kl 0, start_clip_fraction 0), and the mean approx_kl
    is that of the parameter steps alone. Under the authors' order ("updated": the loss sees
    the statistics with the rollout folded in, the ratio's denominator the old ones) the
    first iteration starts away from 1 (the identity -> first-batch statistics): the cpu
    runs' clip fraction of 0.6-0.7 at their first evaluation."""
    from repro.agents.ppo.train import make_agent

    starts = {}
    for order in ("rollout", "updated"):
        cfg = dataclasses.replace(POINT_PPO_CFG, loss_normalizer=order)
        agent = make_agent(cfg, env=point_env)
        state = agent.init(jax.random.PRNGKey(0))
        for _ in range(agent.num_chunks):
            state, metrics = agent.train_chunk(state)
            starts.setdefault(order, []).append((float(metrics["start_approx_kl"]),
                                                 float(metrics["start_clip_fraction"])))
    assert all(abs(kl) < 1e-6 and clip == 0.0 for kl, clip in starts["rollout"])
    kl, clip = starts["updated"][0]
    assert kl > 1e-3 and clip > 0.0


@pytest.mark.slow
def test_first_state_auto_reset_and_hard_reset_schedule():
    """Between hard resets every environment keeps its goal (first-state auto-resets, the
    authors' AutoResetWrapper); the hard reset every `hard_reset_interval` iterations draws
    new goals for all; `fresh` auto-resets draw a new goal at every episode end."""
    from repro.agents.ppo.train import make_agent

    env = LineEnv(episode_length=3)
    base = dataclasses.replace(POINT_PPO_CFG, env_steps=8 * 4 * 2 * 2)  # 2 iterations a chunk
    goals = {}
    for mode, interval in (("first_state", 0), ("first_state", 2), ("fresh", 0)):
        cfg = base.with_fields(auto_reset=mode, hard_reset_interval=interval)
        agent = make_agent(cfg, env=env)
        state = agent.init(jax.random.PRNGKey(3))
        start = np.asarray(state.env_state.goal)
        state, _ = agent.train_chunk(state)  # 8 decisions a column: 2 episode ends at least
        goals[mode, interval] = (start, np.asarray(state.env_state.goal))
    start, end = goals["first_state", 0]
    np.testing.assert_array_equal(start, end)
    start_h, end_h = goals["first_state", 2]
    np.testing.assert_array_equal(start_h, start)  # same seed, same initial draw
    assert not np.isclose(start_h, end_h).any()  # the hard reset after iteration 2
    start_f, end_f = goals["fresh", 0]
    assert not np.isclose(start_f, end_f).any()


def test_a_seed_group_program_equals_its_seeds_own_programs(point_agent):
    """The device part of a run (repro.driver.multiseed.Program): the vmapped program of a seed group
    evaluates and trains each seed as that seed's own program does, chunk by chunk."""
    from repro.driver import multiseed

    _, agent = point_agent
    seeds = [5, 6]
    group = multiseed.group_program(agent, seeds)
    state = group.init()
    rewards = [[float(group.pick(jax.device_get(group.evaluate(state, 0)), i)["reward"])
                for i in range(2)]]
    for chunk in range(1, agent.num_chunks + 1):
        state, metrics = group.train_chunk(state)
        assert np.shape(metrics["policy_loss"]) == (2,)
        rewards.append([float(group.pick(jax.device_get(group.evaluate(state, chunk)), i)["reward"])
                        for i in range(2)])
    for i, seed in enumerate(seeds):
        own = multiseed.one_seed_program(agent, seed)
        mine = own.init()
        alone = [float(own.evaluate(mine, 0)["reward"])]
        for chunk in range(1, agent.num_chunks + 1):
            mine, _ = own.train_chunk(mine)
            alone.append(float(own.evaluate(mine, chunk)["reward"]))
        np.testing.assert_allclose([r[i] for r in rewards], alone, rtol=1e-4, atol=1e-4)
        for a, b in zip(jax.tree.leaves(mine.params), jax.tree.leaves(group.seed_state(state, i).params)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)
    a0, a1 = (jax.tree.leaves(group.seed_state(state, i).params)[0] for i in range(2))
    assert not np.allclose(a0, a1)


# ---------------------------------------------------------------- learning (real env)


@pytest.mark.slow
def test_ppo_learns_one_cube_pd5(tiny_ppo_run):
    """On one cube with PD-5, PPO lifts the mean evaluation reward by at least 30% over the
    untrained policy within 48k decisions (a 100-raw-step episode and small batches: see
    tiny_ppo_config in conftest.py). An agent that does not learn fails here: on the
    authors' task the untrained policy scores about 18 and the trained one about 45."""
    _, rows = tiny_ppo_run
    untrained = rows[0]["reward"]
    trained = np.mean([r["reward"] for r in rows[-2:]])
    assert trained >= 1.3 * untrained, [r["reward"] for r in rows]
    assert rows[-1]["easy_success"] > rows[0]["easy_success"]
