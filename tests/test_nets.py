"""Tests of the network towers (issue 4, item 5) and the CRL policy head."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repro import nets
from repro.agents.crl import networks as crl_nets


def _shapes(module, in_dim):
    return jax.eval_shape(module.init, jax.random.key(0), jnp.zeros((1, in_dim)))


def _kernels(params):
    return [leaf.shape for path, leaf in jax.tree_util.tree_flatten_with_path(params)[0]
            if getattr(path[-1], "key", None) == "kernel"]


@pytest.mark.parametrize("depth,width", [(4, 1024), (16, 256), (32, 1024)])
def test_residual_tower_has_stated_dense_layers(depth, width):
    """Stem + depth / 4 blocks of four Dense layers + the head: 1 + depth + 1 kernels."""
    params = _shapes(nets.tower("residual", width, depth, out_dim=64), 20)
    assert nets.count_dense_layers(params) == depth + 2
    assert nets.count_dense_layers(_shapes(nets.tower("residual", width, depth), 20)) == depth + 1
    kernels = _kernels(params)
    assert sum(k == (width, width) for k in kernels) == depth
    norms = [p for p, _ in jax.tree_util.tree_flatten_with_path(params)[0]
             if "LayerNorm" in jax.tree_util.keystr(p) and p[-1].key == "scale"]
    assert len(norms) == depth + 1


@pytest.mark.parametrize("depth", [0, 3, 6, 30])
def test_residual_depth_must_be_multiple_of_four(depth):
    with pytest.raises(ValueError):
        _shapes(nets.tower("residual", 8, depth), 3)


def test_mlp_tower_dense_layers():
    assert nets.count_dense_layers(_shapes(nets.tower("mlp", 32, 4), 5)) == 4
    assert nets.count_dense_layers(_shapes(nets.tower("mlp", 32, 4, out_dim=3), 5)) == 5
    with pytest.raises(ValueError):
        nets.tower("transformer", 8, 4)


def _layer_norm(x, p):
    mu = x.mean(-1, keepdims=True)
    var = x.var(-1, keepdims=True)
    return (x - mu) / np.sqrt(var + 1e-6) * p["scale"] + p["bias"]


def _swish(x):
    return x / (1.0 + np.exp(-x))


def test_residual_tower_forward_matches_numpy():
    """The skip is added after each block of four layers (Wang et al., 2025)."""
    module = nets.tower("residual", 6, 8, out_dim=2)
    x = np.random.default_rng(0).normal(size=(3, 5)).astype(np.float32)
    params = module.init(jax.random.key(1), x)["params"]
    p = jax.tree.map(np.asarray, params)
    dense = [p[f"Dense_{i}"] for i in range(10)]
    norm = [p[f"LayerNorm_{i}"] for i in range(9)]

    def layer(h, i):
        return _swish(_layer_norm(h @ dense[i]["kernel"] + dense[i]["bias"], norm[i]))

    h = layer(x, 0)
    for block in range(2):
        skip = h
        for j in range(4):
            h = layer(h, 1 + 4 * block + j)
        h = h + skip
    out = h @ dense[9]["kernel"] + dense[9]["bias"]
    np.testing.assert_allclose(np.asarray(module.apply({"params": params}, x)), out,
                               rtol=2e-4, atol=2e-5)


def test_kernel_init_option_keeps_default():
    """PPO's default init is unchanged; CRL's lecun-uniform bound is sqrt(1 / fan_in)."""
    default = nets.tower("mlp", 64, 1).init(jax.random.key(0), jnp.zeros((1, 400)))
    lecun = nets.tower("mlp", 64, 1, kernel_init=nets.lecun_uniform()).init(
        jax.random.key(0), jnp.zeros((1, 400)))
    k_default = np.asarray(default["params"]["Dense_0"]["kernel"])
    k_lecun = np.asarray(lecun["params"]["Dense_0"]["kernel"])
    assert np.abs(k_default).max() > np.sqrt(1 / 400) * 1.2  # glorot bound sqrt(6/464)
    assert np.abs(k_lecun).max() <= np.sqrt(1 / 400) + 1e-6


def test_crl_actor_log_std_range_and_log_prob():
    net = crl_nets.make_networks(architecture="mlp", width=16, depth=2, rep_size=4,
                                 obs_size=6, goal_size=3, action_size=5)
    params = jax.jit(net.init)(jax.random.key(0))
    obs = 1e3 * jax.random.normal(jax.random.key(1), (64, 6))
    mean, log_std = jax.jit(net.policy)(params, obs, jnp.ones((64, 3)))
    assert mean.shape == (64, 5)
    assert float(log_std.min()) >= -5.0 and float(log_std.max()) <= 2.0
    mean, log_std = jnp.zeros((4, 5)) + 0.3, jnp.full((4, 5), -0.5)
    action, log_prob = jax.jit(crl_nets.sample_tanh_gaussian)(jax.random.key(2), mean, log_std)
    # Reference: Gaussian density of atanh(a) minus log|da/dx| = log(1 - a^2).
    x = np.arctanh(np.asarray(action, np.float64))
    std = np.exp(-0.5)
    ref = (-0.5 * ((x - 0.3) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
           - np.log(1 - np.asarray(action, np.float64) ** 2)).sum(-1)
    np.testing.assert_allclose(np.asarray(log_prob), ref, rtol=1e-4, atol=1e-4)
    assert np.abs(np.asarray(action)).max() < 1
