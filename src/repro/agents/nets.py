"""Network towers shared by PPO and CRL.

`MLP` is the BuilderBench tower: depth x [Dense -> LayerNorm -> swish] (LayerNorm optional).
`ResidualTower` is the scaled architecture of Wang et al. (2025), used in paper Sections 4.1
and 4.3: Dense -> LayerNorm -> swish, then depth / 4 residual blocks, each four
[Dense -> LayerNorm -> swish] with the block input added after the fourth. The paper's
settings are 4 x 1024 (default MLP), 16 blocks x 256 (Figure 5: `depth` 64) and 32 layers x
1024 (8 blocks; StableCRL-Scaled). With `scale_branches` each block's output is multiplied
by 1 / sqrt(number of blocks) before the skip is added (x + branch / sqrt(depth / 4)), which
keeps a deep stack at the scale of a one-block tower at initialisation; the authors' code
applies it to StableCRL-Scaled's actor and critic and to the actor of Figure 5's towers.

Dense-layer counts (hidden layers; add one for an `out_dim` head):
MLP depth d has d; ResidualTower depth d has 1 + d (the stem plus d / 4 blocks of four).
`count_parameters` counts every weight of a parameter tree (kernels, biases, LayerNorms).
"""

from __future__ import annotations

from typing import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from repro.contracts import ARCHITECTURES, Architecture


Initializer = Callable[..., jax.Array]


def lecun_uniform(scale: float = 1.0 / 3.0) -> Initializer:
    """variance_scaling(scale, fan_in, uniform), bound sqrt(3 scale / fan_in). The default 1/3
    is the kernel init of BuilderBench's CRL towers (every `nn.Dense` of `crl.py` and
    `stable_crl.py`); scale 1 is jax's lecun_uniform, the init of BuilderBench's PPO MLP
    (`utils/networks.py`, as Brax's MLP)."""
    return nn.initializers.variance_scaling(scale, "fan_in", "uniform")


class MLP(nn.Module):
    """depth x [Dense(width) -> (LayerNorm) -> swish], then an optional linear head.

    `kernel_init` overrides the default variance_scaling(kernel_init_scale, fan_avg, uniform).
    """

    width: int
    depth: int
    out_dim: int | None = None
    layer_norm: bool = True
    kernel_init_scale: float = 1.0
    kernel_init: Initializer | None = None

    @nn.compact
    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        init = self.kernel_init or nn.initializers.variance_scaling(
            self.kernel_init_scale, "fan_avg", "uniform"
        )
        for _ in range(self.depth):
            x = nn.Dense(self.width, kernel_init=init)(x)
            if self.layer_norm:
                x = nn.LayerNorm()(x)
            x = nn.swish(x)
        if self.out_dim is not None:
            x = nn.Dense(self.out_dim, kernel_init=init)(x)
        return x


class ResidualTower(nn.Module):
    """Wang et al. (2025) residual tower; `depth` counts hidden Dense layers after the stem.

    depth must be a positive multiple of 4: depth / 4 blocks of four layers each, the skip
    added after each block (paper Sections 4.1 and 4.3). `scale_branches`: each block adds
    branch / sqrt(depth / 4) instead of the branch itself (no effect with one block).
    """

    width: int
    depth: int
    out_dim: int | None = None
    kernel_init: Initializer | None = None
    scale_branches: bool = False

    @nn.compact
    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        if self.depth < 4 or self.depth % 4:
            raise ValueError(f"residual depth must be a positive multiple of 4, got {self.depth}")
        init = self.kernel_init or nn.initializers.lecun_normal()
        x = nn.swish(nn.LayerNorm()(nn.Dense(self.width, kernel_init=init)(x)))
        blocks = self.depth // 4
        branch_scale = blocks ** -0.5 if self.scale_branches else 1.0
        for _ in range(blocks):
            skip = x
            for _ in range(4):
                x = nn.swish(nn.LayerNorm()(nn.Dense(self.width, kernel_init=init)(x)))
            x = skip + branch_scale * x
        if self.out_dim is not None:
            x = nn.Dense(self.out_dim, kernel_init=init)(x)
        return x


def tower(
    architecture: Architecture,
    width: int,
    depth: int,
    out_dim: int | None = None,
    layer_norm: bool = True,
    kernel_init: Initializer | None = None,
    scale_branches: bool = False,
) -> nn.Module:
    """Build a tower by name; `architecture` is "mlp" or "residual".

    `kernel_init` (optional) replaces each tower's default kernel initializer; the residual
    tower always uses LayerNorm, so `layer_norm` applies to the MLP only, and
    `scale_branches` (1 / sqrt(blocks) on each residual branch) to the residual tower only.
    """
    if architecture == "mlp":
        return MLP(width=width, depth=depth, out_dim=out_dim, layer_norm=layer_norm,
                   kernel_init=kernel_init)
    if architecture == "residual":
        return ResidualTower(width=width, depth=depth, out_dim=out_dim, kernel_init=kernel_init,
                             scale_branches=scale_branches)
    raise ValueError(f"unknown architecture {architecture!r}; allowed: {ARCHITECTURES}")


def count_dense_layers(params) -> int:
    """Number of Dense kernels in a parameter tree (used by tests of the tower shapes)."""
    return sum(
        1
        for path, _ in jax.tree_util.tree_flatten_with_path(params)[0]
        if getattr(path[-1], "key", None) == "kernel"
    )


def count_parameters(params) -> int:
    """Number of scalar weights in a parameter tree (kernels, biases and LayerNorm scales)."""
    return int(sum(leaf.size for leaf in jax.tree_util.tree_leaves(params)))


__all__: Sequence[str] = (
    "MLP", "ResidualTower", "tower", "count_dense_layers", "count_parameters", "lecun_uniform",
)
