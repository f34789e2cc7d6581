"""Network towers shared by PPO and CRL.

`MLP` is the BuilderBench tower: depth x [Dense -> LayerNorm -> swish] (LayerNorm optional).
`ResidualTower` is the scaled architecture of Wang et al. (2025), used in paper Sections 4.1
and 4.3: Dense -> LayerNorm -> swish, then depth / 4 residual blocks, each four
[Dense -> LayerNorm -> swish] with the block input added after the fourth. The paper's
settings are depth 4 x width 1024 (default), 16 x 256 and 32 x 1024 (StableCRL-Scaled).
"""

from __future__ import annotations

from typing import Literal, Sequence

import flax.linen as nn
import jax.numpy as jnp

ARCHITECTURES = ("mlp", "residual")


class MLP(nn.Module):
    """depth x [Dense(width) -> (LayerNorm) -> swish], then an optional linear head."""

    width: int
    depth: int
    out_dim: int | None = None
    layer_norm: bool = True
    kernel_init_scale: float = 1.0

    @nn.compact
    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        init = nn.initializers.variance_scaling(self.kernel_init_scale, "fan_avg", "uniform")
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

    depth must be a positive multiple of 4: depth / 4 blocks of four layers each.
    """

    width: int
    depth: int
    out_dim: int | None = None

    @nn.compact
    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        if self.depth < 4 or self.depth % 4:
            raise ValueError(f"residual depth must be a positive multiple of 4, got {self.depth}")
        init = nn.initializers.lecun_normal()
        x = nn.swish(nn.LayerNorm()(nn.Dense(self.width, kernel_init=init)(x)))
        for _ in range(self.depth // 4):
            skip = x
            for _ in range(4):
                x = nn.swish(nn.LayerNorm()(nn.Dense(self.width, kernel_init=init)(x)))
            x = x + skip
        if self.out_dim is not None:
            x = nn.Dense(self.out_dim, kernel_init=init)(x)
        return x


def tower(
    architecture: Literal["mlp", "residual"],
    width: int,
    depth: int,
    out_dim: int | None = None,
    layer_norm: bool = True,
) -> nn.Module:
    """Build a tower by name; `architecture` is "mlp" or "residual"."""
    if architecture == "mlp":
        return MLP(width=width, depth=depth, out_dim=out_dim, layer_norm=layer_norm)
    if architecture == "residual":
        return ResidualTower(width=width, depth=depth, out_dim=out_dim)
    raise ValueError(f"unknown architecture {architecture!r}; allowed: {ARCHITECTURES}")


def count_dense_layers(params) -> int:
    """Number of Dense kernels in a parameter tree (used by tests of the tower shapes)."""
    import jax

    return sum(
        1
        for path, _ in jax.tree_util.tree_flatten_with_path(params)[0]
        if getattr(path[-1], "key", None) == "kernel"
    )


__all__: Sequence[str] = ("MLP", "ResidualTower", "tower", "count_dense_layers", "ARCHITECTURES")
