"""CRL networks (paper Section 3; scaled towers of Sections 4.1 and 4.3).

Three towers, each an `repro.nets.tower` (the BuilderBench MLP or the Wang et al. residual
tower) followed by a linear head:

- state-action encoder phi(s, a) -> R^rep,
- goal encoder psi(g) -> R^rep,
- actor pi(a | s, psi(g)): a tanh-Gaussian whose log-std is squashed into [-5, 2].

As in BuilderBench's CRL the actor is conditioned on the goal *representation*, and the
kernels use BuilderBench's lecun-uniform initialisation with zero biases.
"""

from __future__ import annotations

from typing import NamedTuple

import flax
import flax.linen as nn
import jax
import jax.numpy as jnp

from repro.nets import lecun_uniform, tower

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class Encoder(nn.Module):
    """Concatenate the inputs, run the tower, project to `rep_size`."""

    architecture: str
    width: int
    depth: int
    rep_size: int

    @nn.compact
    def __call__(self, *inputs: jax.Array) -> jax.Array:
        x = jnp.concatenate(inputs, axis=-1)
        x = tower(self.architecture, self.width, self.depth, kernel_init=lecun_uniform())(x)
        return nn.Dense(self.rep_size, kernel_init=lecun_uniform())(x)


class Actor(nn.Module):
    """(obs, goal representation) -> (mean, log_std) of the pre-tanh Gaussian."""

    architecture: str
    width: int
    depth: int
    action_size: int

    @nn.compact
    def __call__(self, obs: jax.Array, goal_repr: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = jnp.concatenate([obs, goal_repr], axis=-1)
        x = tower(self.architecture, self.width, self.depth, kernel_init=lecun_uniform())(x)
        mean = nn.Dense(self.action_size, kernel_init=lecun_uniform())(x)
        raw = nn.Dense(self.action_size, kernel_init=lecun_uniform())(x)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (jnp.tanh(raw) + 1.0)
        return mean, log_std


@flax.struct.dataclass
class CRLParams:
    """Parameters of the three towers; the critic is (sa_encoder, goal_encoder)."""

    actor: dict
    sa_encoder: dict
    goal_encoder: dict

    @property
    def critic(self) -> dict:
        return {"sa_encoder": self.sa_encoder, "goal_encoder": self.goal_encoder}


class CRLNetworks(NamedTuple):
    """The flax modules and the sizes they were built for."""

    actor: Actor
    sa_encoder: Encoder
    goal_encoder: Encoder
    obs_size: int
    goal_size: int
    action_size: int
    rep_size: int

    def init(self, key: jax.Array) -> CRLParams:
        ka, ks, kg = jax.random.split(key, 3)
        obs = jnp.zeros((1, self.obs_size))
        return CRLParams(
            actor=self.actor.init(ka, obs, jnp.zeros((1, self.rep_size))),
            sa_encoder=self.sa_encoder.init(ks, obs, jnp.zeros((1, self.action_size))),
            goal_encoder=self.goal_encoder.init(kg, jnp.zeros((1, self.goal_size))),
        )

    def policy(self, params: CRLParams, obs: jax.Array, goal: jax.Array):
        """(mean, log_std) of pi(. | s, psi(g)) with the goal encoder's current parameters."""
        goal_repr = self.goal_encoder.apply(params.goal_encoder, goal)
        return self.actor.apply(params.actor, obs, goal_repr)


def make_networks(*, architecture: str, width: int, depth: int, rep_size: int,
                  obs_size: int, goal_size: int, action_size: int) -> CRLNetworks:
    """Actor and both encoders with the same tower shape (as in BuilderBench and the paper)."""
    return CRLNetworks(
        actor=Actor(architecture, width, depth, action_size),
        sa_encoder=Encoder(architecture, width, depth, rep_size),
        goal_encoder=Encoder(architecture, width, depth, rep_size),
        obs_size=obs_size, goal_size=goal_size, action_size=action_size, rep_size=rep_size,
    )


def sample_tanh_gaussian(key: jax.Array, mean: jax.Array,
                         log_std: jax.Array) -> tuple[jax.Array, jax.Array]:
    """a = tanh(mean + std * eps) and log pi(a) with the tanh change of variables."""
    std = jnp.exp(log_std)
    pre_tanh = mean + std * jax.random.normal(key, mean.shape, mean.dtype)
    action = jnp.tanh(pre_tanh)
    log_prob = jax.scipy.stats.norm.logpdf(pre_tanh, loc=mean, scale=std)
    # log(1 - tanh(x)^2) = 2 (log 2 - x - softplus(-2x)), exact and stable for large |x|.
    log_prob -= 2.0 * (jnp.log(2.0) - pre_tanh - jax.nn.softplus(-2.0 * pre_tanh))
    return action, jnp.sum(log_prob, axis=-1)


def deterministic_action(mean: jax.Array) -> jax.Array:
    """The evaluation action: tanh of the Gaussian's mean."""
    return jnp.tanh(mean)
