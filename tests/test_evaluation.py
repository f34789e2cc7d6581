"""The shared evaluation protocol (repro.agents.evaluation) against a plain Python episode loop."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repro.agents import evaluation


def reference(env, act_fn, key, num_episodes):
    """Each episode stepped on its own in Python until its first done."""
    returns, successes, easy = [], [], []
    for episode_key in jax.random.split(key, num_episodes):
        state = env.reset(episode_key)
        ret, hit, easy_hit = 0.0, False, False
        for _ in range(env.episode_length):
            state = env.step(state, act_fn(state.obs, state.goal))
            ret += float(state.reward)
            hit |= bool(state.metrics["success"] > 0)
            easy_hit |= bool(state.metrics["easy_success"] > 0)
            if float(state.done) > 0:
                break
        returns.append(ret)
        successes.append(hit)
        easy.append(easy_hit)
    return {"reward": np.mean(returns), "success": np.mean(successes), "easy_success": np.mean(easy)}


def towards_goal(gain):
    def act(obs, goal):
        return jnp.zeros(5).at[0].set(jnp.tanh(gain * (goal[0] - obs[0])))
    return act


def overshoot(obs, goal):
    """Drifts right in steps of 0.15 whatever the goal: passes through goals to its right
    (success mid-episode only) and runs off the line (|x| > 2, an early end) within 20
    decisions, so the steps after the end must not count."""
    return jnp.zeros(5).at[0].set(0.3)


@pytest.fixture(scope="module")
def long_env(point_env_class):
    return point_env_class(episode_length=20)


@pytest.mark.parametrize("policy", [towards_goal(3.0), towards_goal(0.5), overshoot],
                         ids=["fast", "slow", "overshoot"])
def test_matches_python_loop(long_env, policy):
    key = jax.random.PRNGKey(3)
    got = jax.jit(lambda k: evaluation.evaluate(long_env, policy, k, 16))(key)
    want = reference(long_env, policy, key, 16)
    assert set(got) == set(evaluation.METRICS)
    for name in evaluation.METRICS:
        np.testing.assert_allclose(float(got[name]), want[name], rtol=1e-5, atol=1e-6, err_msg=name)


def test_overshoot_exercises_masking_and_any_step_success(long_env):
    """The overshoot policy must end some episodes early and succeed only in passing,
    otherwise the test above would not check the masking and the any-step rule."""
    key = jax.random.PRNGKey(3)
    ends_early, passing_success = 0, 0
    for episode_key in jax.random.split(key, 16):
        state = long_env.reset(episode_key)
        hits = []
        for t in range(long_env.episode_length):
            state = long_env.step(state, overshoot(state.obs, state.goal))
            hits.append(float(state.metrics["success"]))
            if float(state.done) > 0:
                ends_early += t + 1 < long_env.episode_length
                break
        passing_success += max(hits) > hits[-1]
    assert ends_early > 0 and passing_success > 0
    # Without the mask, stepping past the early end would change the mean return.
    got = evaluation.evaluate(long_env, overshoot, key, 16)
    unmasked = reference_unmasked(long_env, overshoot, key, 16)
    assert abs(float(got["reward"]) - unmasked) > 1e-3


def reference_unmasked(env, act_fn, key, num_episodes):
    total = 0.0
    for episode_key in jax.random.split(key, num_episodes):
        state = env.reset(episode_key)
        for _ in range(env.episode_length):
            state = env.step(state, act_fn(state.obs, state.goal))
            total += float(state.reward)
    return total / num_episodes


def test_keys_decide_the_episodes(point_env):
    policy = towards_goal(0.5)
    a = evaluation.evaluate(point_env, policy, jax.random.PRNGKey(0), 8)
    b = evaluation.evaluate(point_env, policy, jax.random.PRNGKey(0), 8)
    c = evaluation.evaluate(point_env, policy, jax.random.PRNGKey(1), 8)
    assert float(a["reward"]) == float(b["reward"])
    assert float(a["reward"]) != float(c["reward"])
