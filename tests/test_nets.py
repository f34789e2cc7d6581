"""Tests of the network towers (issue 4, item 5) and the CRL policy head."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repro.agents import nets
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


def test_scaled_residual_branches_match_numpy():
    """scale_branches: each block adds branch / sqrt(blocks) to its input (the authors'
    ResidualBlock residual_scale = 1 / sqrt(num_blocks)); with one block nothing changes."""
    x = np.random.default_rng(3).normal(size=(3, 5)).astype(np.float32)
    for depth in (4, 12):
        blocks = depth // 4
        plain = nets.tower("residual", 6, depth, out_dim=2)
        scaled = nets.tower("residual", 6, depth, out_dim=2, scale_branches=True)
        params = plain.init(jax.random.key(4), x)["params"]
        p = jax.tree.map(np.asarray, params)

        def layer(h, i):
            return _swish(_layer_norm(h @ p[f"Dense_{i}"]["kernel"] + p[f"Dense_{i}"]["bias"],
                                      p[f"LayerNorm_{i}"]))

        h = layer(x, 0)
        for block in range(blocks):
            branch = h
            for j in range(4):
                branch = layer(branch, 1 + 4 * block + j)
            h = h + branch / np.sqrt(blocks)
        want = h @ p[f"Dense_{depth + 1}"]["kernel"] + p[f"Dense_{depth + 1}"]["bias"]
        got = np.asarray(scaled.apply({"params": params}, x))
        np.testing.assert_allclose(got, want, rtol=2e-4, atol=2e-5)
        unscaled = np.asarray(plain.apply({"params": params}, x))
        assert np.allclose(got, unscaled) == (blocks == 1)


def _dense(n_in, n_out):
    return n_in * n_out + n_out


def _hand_count(arch, width, depth, n_in, n_out):
    """Parameters of a tower with LayerNorm after every hidden Dense: a hand formula."""
    hidden = depth if arch == "mlp" else depth + 1  # the residual stem adds one layer
    layers = [_dense(n_in, width)] + [_dense(width, width)] * (hidden - 1)
    return sum(layers) + hidden * 2 * width + n_out


@pytest.mark.parametrize("arch,width,depth", [("mlp", 1024, 4), ("residual", 256, 64),
                                              ("residual", 256, 16), ("residual", 1024, 32)])
def test_crl_parameter_counts_match_hand_formula(arch, width, depth):
    """Actor, phi and psi of 4 cubes (obs 53, goal 12, action 5, rep 64) against a formula,
    and the registry's Figure 5 text carries the counts the networks have."""
    obs, goal, action, rep = 53, 12, 5, 64
    net = crl_nets.make_networks(architecture=arch, width=width, depth=depth, rep_size=rep,
                                 obs_size=obs, goal_size=goal, action_size=action)
    params = jax.eval_shape(net.init, jax.random.key(0))
    actor = _hand_count(arch, width, depth, obs + rep, 0) + 2 * _dense(width, action)
    sa = _hand_count(arch, width, depth, obs + action, _dense(width, rep))
    g = _hand_count(arch, width, depth, goal, _dense(width, rep))
    assert nets.count_parameters(params.actor) == actor
    assert nets.count_parameters(params.sa_encoder) == sa
    assert nets.count_parameters(params.goal_encoder) == g
    from repro.registry import experiments

    why = experiments.get_experiment("crl_4c_pd5_res16x256").why
    total = f"{actor + sa + g:,}"
    if (arch, depth) in (("mlp", 4), ("residual", 64), ("residual", 16)):
        assert total in why, (total, why)
    if (arch, depth) in (("mlp", 4), ("residual", 64)):
        assert f"actor {actor:,}" in why and f"critic {sa + g:,}" in why


def test_kernel_init_option_keeps_default():
    """The tower's own default init (glorot) is unchanged; CRL's lecun-uniform bound is sqrt(1 / fan_in)."""
    default = nets.tower("mlp", 64, 1).init(jax.random.key(0), jnp.zeros((1, 400)))
    lecun = nets.tower("mlp", 64, 1, kernel_init=nets.lecun_uniform()).init(
        jax.random.key(0), jnp.zeros((1, 400)))
    k_default = np.asarray(default["params"]["Dense_0"]["kernel"])
    k_lecun = np.asarray(lecun["params"]["Dense_0"]["kernel"])
    assert np.abs(k_default).max() > np.sqrt(1 / 400) * 1.2  # glorot bound sqrt(6/464)
    assert np.abs(k_lecun).max() <= np.sqrt(1 / 400) + 1e-6


def test_ppo_towers_are_lecun_uniform_fan_in():
    """BuilderBench's PPO MLP: every kernel variance_scaling(1, fan_in, uniform) (bound
    sqrt(3 / fan_in), variance 1 / fan_in), biases zero; fan_avg would give the first layer
    (fan_in 65, fan_out 256) variance 2 / 321 instead of 1 / 65."""
    from repro.agents.ppo import networks as ppo_nets
    from repro.agents.ppo.config import PPOConfig

    nets_ = ppo_nets.make_networks(PPOConfig(), action_size=5)
    params = nets_.init(jax.random.key(0), 65)
    for tower_params in (params.policy, params.value):
        layers = tower_params["params"]
        for name, layer in layers.items():
            if "kernel" not in layer:
                continue
            k = np.asarray(layer["kernel"])
            fan_in = k.shape[0]
            bound = np.sqrt(3.0 / fan_in)
            assert np.abs(k).max() <= bound + 1e-6 and np.abs(k).max() > 0.95 * bound, name
            if k.size > 5000:
                assert abs(k.var() * fan_in - 1.0) < 0.1, (name, k.var() * fan_in)
            np.testing.assert_array_equal(np.asarray(layer["bias"]), 0.0)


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
    # Reference: Gaussian density of atanh(a) minus log(1 - a^2 + 1e-6) (the authors' form).
    x = np.arctanh(np.asarray(action, np.float64))
    std = np.exp(-0.5)
    ref = (-0.5 * ((x - 0.3) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
           - np.log(1 - np.asarray(action, np.float64) ** 2 + 1e-6)).sum(-1)
    np.testing.assert_allclose(np.asarray(log_prob), ref, rtol=1e-4, atol=1e-4)
    assert np.abs(np.asarray(action)).max() < 1
    # Saturated actions: the change-of-variables term is capped at -log(1e-6) per dimension
    # (the exact term, 2 |u| - 2 log 2 for large u, would be about 2 * 20 - 1.4).
    mean, log_std = jnp.full((2, 5), 20.0), jnp.full((2, 5), -5.0)
    _, log_prob = crl_nets.sample_tanh_gaussian(jax.random.key(3), mean, log_std)
    gauss_max = 5 * (5.0 - 0.5 * np.log(2 * np.pi))  # log N at its mode, std e^-5
    assert np.all(np.asarray(log_prob) <= gauss_max - 5 * np.log(1e-6) + 1e-3)
    assert np.all(np.asarray(log_prob) >= gauss_max - 5 * np.log(1e-6) - 5 * 2.0)
