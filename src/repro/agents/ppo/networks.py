"""PPO's networks: a tanh-Gaussian policy and a value function on concat(obs, goal), with a
running normaliser of that input (BuilderBench defaults, docs/agents_reference.md "PPO").

The towers are `repro.agents.nets` towers (4 x 256 swish by default). The policy head outputs the
mean and a softplus-parameterised standard deviation of a Gaussian over pre-tanh actions
u; the action is tanh(u) in [-1, 1]^5. Rollouts store u, so the PPO ratio needs no arctanh.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import flax.linen as nn
import flax.struct
import jax
import jax.numpy as jnp

from repro.agents import nets

LOG_2PI = math.log(2.0 * math.pi)
STD_MIN, STD_MAX = 1e-6, 1e6
"""Bounds of the normaliser's standard deviation, sqrt(variance) clipped to [1e-6, 1e6] as
BuilderBench's `utils/running_statistics.py` (Brax's) does: a constant input (the goal's z
of a one-cube tower) then normalises to (x - mean) / 1e-6 instead of 0 / 0."""

KERNEL_INIT_SCALE = 1.0
"""Kernel init of both towers: variance_scaling(1, fan_in, uniform), jax's lecun_uniform,
the default of BuilderBench's `utils/networks.py` MLP (Brax's); zero biases."""


# ---------------------------------------------------------------- observation normaliser


@flax.struct.dataclass
class RunningStatistics:
    """Running mean and variance of the network input (Chan et al. parallel update)."""

    count: jax.Array
    """Samples seen (float32 scalar)."""
    mean: jax.Array
    """(input_size,)"""
    sum_sq: jax.Array
    """(input_size,) sum of squared deviations from the mean (variance = sum_sq / count)."""


def init_statistics(size: int) -> RunningStatistics:
    return RunningStatistics(
        count=jnp.zeros((), jnp.float32),
        mean=jnp.zeros((size,), jnp.float32),
        sum_sq=jnp.zeros((size,), jnp.float32),
    )


def update_statistics(stats: RunningStatistics, batch: jax.Array) -> RunningStatistics:
    """Merge a batch (..., input_size) into the running statistics."""
    x = batch.reshape(-1, batch.shape[-1]).astype(jnp.float32)
    n_batch = jnp.asarray(x.shape[0], jnp.float32)
    batch_mean = x.mean(axis=0)
    batch_sum_sq = ((x - batch_mean) ** 2).sum(axis=0)
    total = stats.count + n_batch
    delta = batch_mean - stats.mean
    mean = stats.mean + delta * (n_batch / total)
    sum_sq = stats.sum_sq + batch_sum_sq + delta**2 * (stats.count * n_batch / total)
    return RunningStatistics(count=total, mean=mean, sum_sq=sum_sq)


def normalize(stats: RunningStatistics, x: jax.Array, enabled: bool = True,
              clip: float | None = None) -> jax.Array:
    """(x - mean) / std, by default unclipped as in the authors' ppo.py (Actor / Value
    `__call__`), with std = sqrt(variance) clipped to [STD_MIN, STD_MAX]; identity while no
    sample was seen (the authors' initial statistics are mean 0, std 1). `clip`: the result
    clipped to [-clip, clip] (PPOConfig.input_clip)."""
    if not enabled:
        return x
    var = stats.sum_sq / jnp.maximum(stats.count, 1.0)
    std = jnp.clip(jnp.sqrt(var), STD_MIN, STD_MAX)
    seen = stats.count > 0
    out = jnp.where(seen, (x - stats.mean) / std, x)
    return out if clip is None else jnp.clip(out, -clip, clip)


# ---------------------------------------------------------------- tanh-Gaussian policy


class GaussianParams(NamedTuple):
    """Pre-tanh Gaussian of the policy, each (..., action_size)."""

    loc: jax.Array
    scale: jax.Array


def split_policy_output(out: jax.Array, min_std: float) -> GaussianParams:
    """Policy tower output (..., 2 * action_size) -> loc and softplus(raw) + min_std."""
    loc, raw_scale = jnp.split(out, 2, axis=-1)
    return GaussianParams(loc=loc, scale=jax.nn.softplus(raw_scale) + min_std)


def _log_det_tanh_jacobian(u: jax.Array) -> jax.Array:
    """log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u)), stable for large |u|."""
    return 2.0 * (math.log(2.0) - u - jax.nn.softplus(-2.0 * u))


def sample_pre_tanh(dist: GaussianParams, key: jax.Array) -> jax.Array:
    return dist.loc + dist.scale * jax.random.normal(key, dist.loc.shape, dist.loc.dtype)


def log_prob(dist: GaussianParams, u: jax.Array) -> jax.Array:
    """Log density of the action tanh(u) (summed over action dims): Gaussian minus log|J|."""
    z = (u - dist.loc) / dist.scale
    gauss = -0.5 * z**2 - jnp.log(dist.scale) - 0.5 * LOG_2PI
    return jnp.sum(gauss - _log_det_tanh_jacobian(u), axis=-1)


def entropy(dist: GaussianParams, key: jax.Array) -> jax.Array:
    """One-sample estimate of the entropy of tanh(u): H(u) + E[log|d tanh(u)/du|].

    The tanh-Gaussian has no closed-form entropy; Brax's PPO uses this estimator.
    """
    u = sample_pre_tanh(dist, key)
    gauss_entropy = 0.5 + 0.5 * LOG_2PI + jnp.log(dist.scale)
    return jnp.sum(gauss_entropy + _log_det_tanh_jacobian(u), axis=-1)


def deterministic_action(dist: GaussianParams) -> jax.Array:
    """The evaluation policy: tanh of the Gaussian's mean."""
    return jnp.tanh(dist.loc)


# ---------------------------------------------------------------- towers


@flax.struct.dataclass
class PPOParams:
    """Parameters of the two towers."""

    policy: dict
    value: dict


class PPONetworks(NamedTuple):
    """The flax modules and how their outputs are read."""

    policy: nn.Module
    """input (..., obs + goal) -> (..., 2 * action_size)"""
    value: nn.Module
    """input (..., obs + goal) -> (..., 1)"""
    action_size: int
    min_std: float

    def init(self, key: jax.Array, input_size: int) -> PPOParams:
        policy_key, value_key = jax.random.split(key)
        x = jnp.zeros((1, input_size), jnp.float32)
        return PPOParams(policy=self.policy.init(policy_key, x), value=self.value.init(value_key, x))

    def policy_dist(self, params: PPOParams, inputs: jax.Array) -> GaussianParams:
        return split_policy_output(self.policy.apply(params.policy, inputs), self.min_std)

    def value_fn(self, params: PPOParams, inputs: jax.Array) -> jax.Array:
        return self.value.apply(params.value, inputs)[..., 0]


def make_networks(cfg, action_size: int) -> PPONetworks:
    """Policy and value towers of `cfg` (a PPOConfig): architecture, depth, width; every kernel
    (head included) lecun_uniform, biases zero."""
    init = nets.lecun_uniform(KERNEL_INIT_SCALE)
    return PPONetworks(
        policy=nets.tower(cfg.architecture, cfg.width, cfg.depth, out_dim=2 * action_size,
                          layer_norm=cfg.layer_norm, kernel_init=init),
        value=nets.tower(cfg.architecture, cfg.width, cfg.depth, out_dim=1,
                         layer_norm=cfg.layer_norm, kernel_init=init),
        action_size=action_size,
        min_std=cfg.min_std,
    )


def network_input(obs: jax.Array, goal: jax.Array) -> jax.Array:
    """The networks see concat(obs, goal) (BuilderBench)."""
    return jnp.concatenate([obs, goal], axis=-1)
