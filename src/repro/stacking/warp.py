"""MJX's Warp implementation of the stacking env: `Task(backend="mjx_warp")`.

The same env as `repro.stacking.env.StackingEnv` (reset, PD control, matching, reward are
shared); only the physics is put with `mjx.put_model(m, impl="warp")` and stepped by MuJoCo
Warp's kernels. Three things differ from the JAX implementation:

- **Buffers shared by all worlds.** Warp keeps one contact buffer for every world of a
  batch (`naconmax` contacts in all) and `njmax` constraint rows per world. They are sized
  per world here, `CONTACTS_PER_WORLD` contacts and `ROWS_PER_WORLD` rows (the probe of
  2026-12-24 saw 12-15 contacts and at most 64 rows a world at 4 cubes), for however many
  worlds the physics call steps: the env's `vmap`, or a seed group's `vmap` of it (seeds x
  envs worlds). The physics of one raw control step is a `custom_vmap` that sees every
  enclosing `vmap`, flattens them into one batch of W worlds, gives that batch a fresh
  contact buffer of `CONTACTS_PER_WORLD x W` (contacts are recomputed from qpos and qvel at
  every step) and hands back the one-world buffer it was given, so the env state's shapes
  never depend on the batch.
- **Overflow is an error.** After every raw step the worlds' overflow flags (contacts
  beyond the buffer, rows beyond `njmax`, broadphase and narrowphase buffers; not the
  solver's iteration caps) and the contact count against the buffer are read; if any is
  set the run stops with `WarpBufferOverflow` naming the sizes. The test runs on the
  device: a scalar predicate, and a host callback only when it is true.
- **Not bit-deterministic.** Warp's kernels add with atomics, so two runs of the same
  program differ: by about 1e-6 m in the cube positions after the first decisions (one H100,
  2026-12-25; the prototype saw 1.9e-5 on an H200), growing as the contacts amplify it like
  any other difference (2.5 mm after 12 decisions at 8 cubes;
  results/bench/gpu_calls/2026-12-25_warp). No rule of the package compares runs bit for
  bit: resume compares code and config, not numbers; the tests that compare a seed group
  with single runs, a resumed run with an uninterrupted one and `repro eval` with its
  evaluation row run the JAX implementation (docs/gpu.md says what differs under Warp).

Merging per-world data (the non-finite keep and the auto-reset) goes through
`StackingEnv.merge_data`, MJX's `Data.where`, which keeps the shared buffers whole.
`require_warp()` is the check made before anything compiles.
"""

from __future__ import annotations

import functools
from importlib import metadata

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from repro.stacking.env import SUBSTEPS, StackingEnv

CONTACTS_PER_WORLD = 64
"""Contacts a world may hold at once (Warp's `naconmax` is this times the worlds)."""
ROWS_PER_WORLD = 256
"""Constraint rows a world may hold at once (Warp's `njmax`)."""
WARP_REQUIREMENT = "warp-lang==1.18.0"
"""The warp-lang that mujoco-mjx 3.17's `warp` extra names (pyproject's `warp` extra pins
it; another version may fail to generate MJX's kernels)."""
RERUN_TOLERANCE = 1e-4
"""Largest cube-position difference (m) two reruns of the same program may show after one
decision (measured 1e-6 to 1.9e-5; later decisions drift further; the JAX implementation
reruns bit for bit)."""

# MuJoCo Warp's OverflowType bits that mean a buffer was too small (results are then
# wrong); the solver's iteration caps (ITERATIONS, LS_ITERATIONS) are not buffer overflows.
_BUFFER_OVERFLOWS = ("NEFC", "NJMAX_NNZ", "BROADPHASE", "NARROWPHASE", "CCD", "NVMAX",
                     "EPA_HORIZON", "CONTACT_MATCH")


class WarpBufferOverflow(RuntimeError):
    """A Warp contact or constraint buffer was too small for a physics step."""


def warp_version() -> str | None:
    try:
        return metadata.version("warp-lang")
    except metadata.PackageNotFoundError:
        return None


def require_warp() -> None:
    """Refuse the Warp backend, before anything compiles, where warp-lang cannot be used."""
    version = warp_version()
    problem = None
    if version is None:
        problem = "warp-lang is not installed"
    else:
        try:
            import warp  # noqa: F401
            from mujoco.mjx.warp import types as _types  # noqa: F401
            from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType  # noqa: F401
        except Exception as e:  # noqa: BLE001  (any import failure is the same refusal)
            problem = f"warp-lang {version} does not import with mujoco-mjx ({type(e).__name__}: {e})"
    if problem:
        raise ValueError(f"backend 'mjx_warp' (MJX's Warp implementation) cannot run here: {problem}. "
                         f"Install the `warp` extra (pip install 'repro[warp]', {WARP_REQUIREMENT}) "
                         "on a CUDA machine, or choose another backend: mjx (MJX's JAX "
                         "implementation) or host (native MuJoCo)")


def _overflow_mask() -> int:
    from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType
    mask = 0
    for name in _BUFFER_OVERFLOWS:
        mask |= int(getattr(OverflowType, name, 0))
    return mask


def _attr(path) -> str:
    """'contact__pos' for the leaf at path `._impl.contact__pos` (MJX's field names)."""
    return "__".join(str(getattr(k, "name", getattr(k, "key", k))) for k in path
                     if str(getattr(k, "name", "")) != "_impl")


def _shared_fields(data: mjx.Data) -> frozenset:
    """Attribute names of the leaves of `data` that Warp shares by all worlds (no world axis)."""
    from mujoco.mjx.warp import types as warp_types
    batched = warp_types._BATCH_DIM["Data"]  # noqa: SLF001  (MJX's own table of them)
    names = set()
    for path, _ in jax.tree_util.tree_flatten_with_path(data)[0]:
        name = _attr(path)
        if not batched.get(name, True):
            names.add(name)
    return frozenset(names)


def worlds_batched(step_worlds, is_shared):
    """f(data, ctrl) of one world that calls `step_worlds(data_W, ctrl_W)` once, on the
    explicit batch of all W worlds, however many `vmap`s enclose it (a seed group's vmap of
    the env's vmap: W = seeds x envs). `is_shared(path)`: whether a leaf of data is shared
    by all worlds (it has no world axis and is passed as it is)."""

    def axes_of(data):
        return jax.tree_util.tree_map_with_path(lambda p, _: not is_shared(p), data)

    def broadcast(data, batched, size):
        per_world = axes_of(data)
        return jax.tree.map(lambda x, b, w: jnp.broadcast_to(x, (size, *x.shape)) if w and not b else x,
                            data, batched, per_world)

    @jax.custom_batching.custom_vmap
    def explicit(data, ctrl):
        return step_worlds(data, ctrl)

    @explicit.def_vmap
    def explicit_rule(axis_size, in_batched, data, ctrl):
        # Another vmap around an explicit batch: (S, W, ...) -> (S W, ...), stepped as one.
        data = broadcast(data, in_batched[0], axis_size)
        ctrl = ctrl if in_batched[1] else jnp.broadcast_to(ctrl, (axis_size, *ctrl.shape))
        per_world = axes_of(data)
        merge = lambda x: x.reshape(x.shape[0] * x.shape[1], *x.shape[2:])  # noqa: E731
        flat = jax.tree.map(lambda x, w: merge(x) if w else x, data, per_world)
        out = explicit(flat, merge(ctrl))
        out = jax.tree.map(lambda x, w: x.reshape(axis_size, x.shape[0] // axis_size, *x.shape[1:])
                           if w else x, out, per_world)
        return out, per_world

    @jax.custom_batching.custom_vmap
    def one(data, ctrl):
        per_world = axes_of(data)
        out = explicit(jax.tree.map(lambda x, w: x[None] if w else x, data, per_world), ctrl[None])
        return jax.tree.map(lambda x, w: x[0] if w else x, out, per_world)

    @one.def_vmap
    def one_rule(axis_size, in_batched, data, ctrl):
        data = broadcast(data, in_batched[0], axis_size)
        ctrl = ctrl if in_batched[1] else jnp.broadcast_to(ctrl, (axis_size, *ctrl.shape))
        return explicit(data, ctrl), axes_of(data)

    return one


class WarpStackingEnv(StackingEnv):
    """`StackingEnv` on MJX's Warp implementation (`Task(backend="mjx_warp")`).

    `contacts_per_world` and `rows_per_world` size Warp's buffers (module docstring)."""

    def __init__(self, *args, contacts_per_world: int = CONTACTS_PER_WORLD,
                 rows_per_world: int = ROWS_PER_WORLD, **kwargs):
        for name, value in (("contacts_per_world", contacts_per_world), ("rows_per_world", rows_per_world)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        require_warp()
        self.contacts_per_world = contacts_per_world
        self.rows_per_world = rows_per_world
        super().__init__(*args, **kwargs)
        shared = _shared_fields(self._template)
        self._contact_fields = tuple(sorted(n for n in shared if n.startswith("contact__")))
        self._mask = _overflow_mask()
        self.worlds_stepped: list[int] = []  # W of every physics program traced (tests, benchmarks)
        self._physics_one = worlds_batched(self._step_worlds, lambda p: _attr(p) in shared)

    def _device_model(self):
        from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType
        model = mjx.put_model(self.mj_model, impl="warp")
        # The solver runs a fixed 4 / 8 iterations by design (scene.SolverOptions), which
        # Warp would print a warning about from every world at every step; buffer
        # overflows still print, and stop the run (`_step_worlds`).
        opt = model.opt
        quiet = opt._impl.warn_overflow & ~int(OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS)  # noqa: SLF001
        model = model.replace(opt=opt.replace(_impl=opt._impl.replace(warn_overflow=quiet)))  # noqa: SLF001
        data = mjx.make_data(self.mj_model, impl="warp", naconmax=self.contacts_per_world,
                             njmax=self.rows_per_world)
        return model, data

    @property
    def buffer_sizes(self) -> dict:
        return {"contacts_per_world": self.contacts_per_world, "rows_per_world": self.rows_per_world}

    def _physics(self, data: mjx.Data, ctrl: jax.Array) -> mjx.Data:
        return self._physics_one(data, ctrl)

    def _with_contacts(self, data: mjx.Data, naconmax: int, like: mjx.Data | None = None) -> mjx.Data:
        """`data` with a contact buffer of `naconmax` (fresh zeros, or `like`'s)."""
        impl = data._impl  # noqa: SLF001
        new = {}
        for name in self._contact_fields:
            leaf = getattr(impl, name)
            if leaf.shape and leaf.shape[0]:
                new[name] = (getattr(like._impl, name) if like is not None  # noqa: SLF001
                             else jnp.zeros((naconmax, *leaf.shape[1:]), leaf.dtype))
        # Warp's convex-collision (CCD) buffer is shared by the worlds too: as many entries.
        return data.replace(_impl=impl.replace(naconmax=naconmax, naccdmax=naconmax, **new))

    def _step_worlds(self, data: mjx.Data, ctrl: jax.Array) -> mjx.Data:
        """One raw control step of W worlds (per-world leaves with a leading axis W)."""
        worlds = int(data.qpos.shape[0])
        self.worlds_stepped.append(worlds)
        naconmax = self.contacts_per_world * worlds
        data = self._with_contacts(data.replace(ctrl=ctrl), naconmax)
        shared = _shared_fields(data)
        paths, treedef = jax.tree_util.tree_flatten_with_path(data)
        is_world = [_attr(p) not in shared for p, _ in paths]

        def split(d):
            leaves = jax.tree.leaves(d)
            return ([x for x, w in zip(leaves, is_world) if w], [x for x, w in zip(leaves, is_world) if not w])

        def join(world, common):
            world, common = iter(world), iter(common)
            return jax.tree.unflatten(treedef, [next(world) if w else next(common) for w in is_world])

        def step(d):
            world, common = split(d)
            stepped = jax.vmap(lambda wl: split(mjx.step(self.mjx_model, join(wl, common))),
                               out_axes=(0, None))(world)
            return join(*stepped)

        def substep(carry, _):
            d, worst = carry
            d = step(d)
            flags = jnp.bitwise_and(d._impl.overflow, self._mask)  # noqa: SLF001
            worst = jnp.maximum(worst, jnp.stack([jnp.sum(flags != 0).astype(jnp.int32),
                                                  jnp.max(d._impl.nacon).astype(jnp.int32)]))  # noqa: SLF001
            return (d, worst), None

        (data, worst), _ = jax.lax.scan(substep, (data, jnp.zeros(2, jnp.int32)), None, length=SUBSTEPS)
        bad = (worst[0] > 0) | (worst[1] > naconmax)
        report = functools.partial(_raise_overflow, worlds=worlds, naconmax=naconmax,
                                   njmax=self.rows_per_world)
        jax.lax.cond(bad, lambda w: jax.debug.callback(report, w), lambda w: None, worst)
        return self._with_contacts(data, self.contacts_per_world, like=self._template)


def _raise_overflow(worst, *, worlds: int, naconmax: int, njmax: int):
    flagged, nacon = (int(v) for v in np.asarray(worst))
    raise WarpBufferOverflow(
        f"MJX Warp buffers overflowed in a physics step of {worlds} worlds: {flagged} world(s) "
        f"flagged an overflow, {nacon} contacts for a buffer of {naconmax} "
        f"({naconmax // worlds} a world), {njmax} constraint rows a world. Results past this "
        "step would be wrong; raise repro.stacking.warp.CONTACTS_PER_WORLD / ROWS_PER_WORLD "
        "(or the env's contacts_per_world / rows_per_world)")
