"""CRL networks (paper Section 3; scaled towers of Sections 4.1 and 4.3).

Three towers, each an `repro.agents.nets.tower` (the BuilderBench MLP or the Wang et al. residual
tower) followed by a linear head:

- state-action encoder phi(s, a) -> R^rep,
- goal encoder psi(g) -> R^rep,
- actor pi(a | s, psi(g)): a tanh-Gaussian whose log-std is squashed into [-5, 2].

As in BuilderBench's CRL the actor is conditioned on the goal *representation*, and the
kernels use BuilderBench's lecun-uniform initialisation with zero biases. Residual towers
can scale each block's branch by 1 / sqrt(blocks), set separately for the actor and for the
two encoders (the authors' scripts differ there: see `repro.registry.experiments`).

The log-density of the squashed action follows the authors' code: log N(u) - log(1 - tanh(u)^2
+ 1e-6); the 1e-6 caps the change-of-variables term at log(1e-6) per dimension once an
action saturates, so the entropy term cannot grow without bound there.
"""

from __future__ import annotations

from typing import NamedTuple

import flax
import flax.linen as nn
import jax
import jax.numpy as jnp

from repro.agents.nets import lecun_uniform, tower

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
TANH_JACOBIAN_EPSILON = 1e-6
"""Added to 1 - tanh(u)^2 inside the log of the tanh change of variables (authors' value)."""


class Encoder(nn.Module):
    """Concatenate the inputs, run the tower, project to `rep_size`."""

    architecture: str
    width: int
    depth: int
    rep_size: int
    scale_branches: bool = False

    @nn.compact
    def __call__(self, *inputs: jax.Array) -> jax.Array:
        x = jnp.concatenate(inputs, axis=-1)
        x = tower(self.architecture, self.width, self.depth, kernel_init=lecun_uniform(),
                  scale_branches=self.scale_branches)(x)
        return nn.Dense(self.rep_size, kernel_init=lecun_uniform())(x)


class Actor(nn.Module):
    """(obs, goal representation) -> (mean, log_std) of the pre-tanh Gaussian."""

    architecture: str
    width: int
    depth: int
    action_size: int
    scale_branches: bool = False

    @nn.compact
    def __call__(self, obs: jax.Array, goal_repr: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = jnp.concatenate([obs, goal_repr], axis=-1)
        x = tower(self.architecture, self.width, self.depth, kernel_init=lecun_uniform(),
                  scale_branches=self.scale_branches)(x)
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
                  obs_size: int, goal_size: int, action_size: int,
                  scale_actor_branches: bool = False,
                  scale_critic_branches: bool = False) -> CRLNetworks:
    """Actor and both encoders with the same tower shape (as in BuilderBench and the paper);
    the branch scaling of residual towers is chosen for the actor and the encoders apart."""
    return CRLNetworks(
        actor=Actor(architecture, width, depth, action_size, scale_actor_branches),
        sa_encoder=Encoder(architecture, width, depth, rep_size, scale_critic_branches),
        goal_encoder=Encoder(architecture, width, depth, rep_size, scale_critic_branches),
        obs_size=obs_size, goal_size=goal_size, action_size=action_size, rep_size=rep_size,
    )


def sample_tanh_gaussian(key: jax.Array, mean: jax.Array,
                         log_std: jax.Array) -> tuple[jax.Array, jax.Array]:
    """a = tanh(mean + std * eps) and log pi(a) = sum(log N(u) - log(1 - a^2 + 1e-6))."""
    std = jnp.exp(log_std)
    pre_tanh = mean + std * jax.random.normal(key, mean.shape, mean.dtype)
    action = jnp.tanh(pre_tanh)
    log_prob = jax.scipy.stats.norm.logpdf(pre_tanh, loc=mean, scale=std)
    log_prob -= jnp.log(1.0 - jnp.square(action) + TANH_JACOBIAN_EPSILON)
    return action, jnp.sum(log_prob, axis=-1)


def deterministic_action(mean: jax.Array) -> jax.Array:
    """The evaluation action: tanh of the Gaussian's mean."""
    return jnp.tanh(mean)
