"""Several seeds of one experiment as one vmapped program: one compile, one device, and one
ordinary run folder per seed.

`run_seeds(config, seeds, out_root)` vmaps the agent's `init`, `train_chunk` and `evaluate`
over the seeds' keys and keeps the host loop of `repro.training.run`: an evaluation before
training and after every chunk, one metrics.csv row per evaluation, run.json and, once
complete, policy.msgpack, written into `out_root/<experiment>/seed<k>` for each seed exactly
as a single-seed run writes them. The keys are the single-seed run's (`repro.evaluation.run_keys`),
so seed k's files equal those of `repro train --seed k` up to float rounding of batched
kernels, timing columns aside. `sps` of a seed is its own decisions per second of wall time
(the program's total is that times the number of seeds; run.json names the group).

Scalar integer counters of the state that no seed's randomness can reach (iteration and
gradient-step counts, the replay buffer's size and write index) are kept unbatched when the
agent's functions allow it: a `lax.cond` on such a counter (CRL's "is the buffer full
enough to learn") then stays a branch instead of becoming a select that runs both sides for
every seed.

No checkpoints: a seed group is sized to finish in one job (a run longer than one job uses
`repro train --seed K`, which resumes). Each folder follows `repro.publishing`: locked while the
group trains, its rows staged after every evaluation, published (metrics.csv, run.json,
policy.msgpack) only once the whole group is done.
"""

from __future__ import annotations

import contextlib
import datetime
import time
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp

from repro import contracts, done_rule, metrics_io, publishing, run_json, run_layout, run_request, training
from repro.config import as_run_config
from repro.evaluation import run_keys


# ---------------------------------------------------------------- vmapping


def _is_none(x) -> bool:
    return x is None


def _seed_axes(init, keys) -> object:
    """Axis tree of the batched state: 0 everywhere, None for the scalar integer leaves
    (candidates for staying unbatched; `vmapped` checks that the agent allows it)."""
    states = jax.eval_shape(jax.vmap(init), keys)

    def axis(leaf):
        return None if leaf.ndim == 1 and jnp.issubdtype(leaf.dtype, jnp.integer) else 0

    return jax.tree.map(axis, states)


def vmapped(agent, keys):
    """(init, train_chunk, evaluate, axes) over seeds; `axes` is the state's axis tree."""
    candidate = _seed_axes(agent.init, keys)

    def build(axes):
        init = jax.jit(jax.vmap(agent.init, out_axes=axes))
        chunk = jax.jit(jax.vmap(agent.train_chunk, in_axes=(axes,), out_axes=(axes, 0)),
                        donate_argnums=0)
        evaluate = jax.jit(jax.vmap(agent.evaluate, in_axes=(axes, 0)))
        return init, chunk, evaluate

    for axes in (candidate, jax.tree.map(lambda _: 0, candidate, is_leaf=_is_none)):
        init, chunk, evaluate = build(axes)
        try:
            shapes = jax.eval_shape(init, keys)
            jax.eval_shape(chunk, shapes)
            jax.eval_shape(evaluate, shapes, keys)
        except ValueError:  # a counter the agent makes seed-dependent: batch everything
            continue
        return init, chunk, evaluate, axes
    raise AssertionError("unreachable: the fully batched program always traces")


def seed_slice(state, axes, index: int):
    """Seed `index`'s state out of the batched one."""
    return jax.tree.map(lambda a, x: x if a is None else x[index], axes, state, is_leaf=_is_none)


# ---------------------------------------------------------------- the group run


def run_seeds(
    config,
    seeds: list[int],
    out_root: str | Path,
    progress: Callable[[str], None] | None = training.print_to_stderr,
    force: bool = False,
) -> dict[int, list[dict]]:
    """Train `seeds` of a resolved config as one vmapped program; publish one run folder
    per seed under `out_root/<experiment>/seed<k>` by the rules of `repro.publishing` (every
    folder locked for the whole run, refused when it holds a complete run unless `force`,
    rows staged after each evaluation, the finished files published together). Returns
    seed -> metrics.csv rows; raises repro.run_layout.RunError before anything is compiled."""
    seeds = run_request.check_seeds(seeds)
    resolved = as_run_config(config).to_dict()
    name, scale = resolved["experiment"]["name"], resolved["scale"]["name"]
    dirs = {s: contracts.run_dir_in(out_root, name, s) for s in seeds}
    for d in dirs.values():
        problem = run_layout.out_dir_problem(d) or done_rule.overrides_problem(d, resolved)
        if problem:
            raise run_layout.RunError(problem)
    with contextlib.ExitStack() as stack:
        stack.enter_context(run_layout.disk_full_is_an_error(Path(out_root) / name))
        for s in seeds:
            stack.enter_context(publishing.locked(dirs[s]))
            publishing.claim(dirs[s], contracts.Identity(scale, name, s), run_json.fingerprint(resolved, s),
                       force=force)
        return _train_group(resolved, seeds, dirs, progress or (lambda line: None))


def _train_group(resolved: dict, seeds: list[int], dirs: dict, say) -> dict[int, list[dict]]:
    wall_start = time.perf_counter()
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    cache_dir = training.configure_compilation_cache()
    agent, _ = training.make_agent(resolved)
    name = resolved["experiment"]["name"]
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    init_keys, eval_roots = jax.vmap(run_keys)(keys)
    num_evals = agent.num_chunks + 1

    init, train_chunk, evaluate, axes = vmapped(agent, init_keys)
    t = time.perf_counter()
    state = init(init_keys)
    chunk_metric_names = list(jax.eval_shape(train_chunk, state)[1])
    if agent.num_chunks:
        train_chunk.lower(state).compile()
    compile_s = time.perf_counter() - t
    columns = list(contracts.SHARED_COLUMNS) + [
        n for n in chunk_metric_names if n not in contracts.SHARED_COLUMNS]
    provenance = {"git": training.git_commit(), "code": training.code_identity(),
                  "versions": training.package_versions(),
                  "device": training.device_info(), "state_bytes": training.state_bytes(agent)}
    rows: dict[int, list[dict]] = {s: [] for s in seeds}
    chunk_times: list[float] = []
    eval_times: list[float] = []
    label = f"{name} seeds {','.join(map(str, seeds))}"

    def record(seed: int) -> dict:
        return training.run_record(
            resolved, seed, len(rows[seed]), num_evals, provenance, columns, compile_s=compile_s,
            wall_s=time.perf_counter() - wall_start, train_s=sum(chunk_times),
            eval_s=sum(eval_times), started=started, resumed_from_chunk=None,
            compilation_cache=cache_dir, seed_group=seeds)

    def evaluate_rows(chunks_done: int, chunk_metrics: dict | None, sps: float | None) -> None:
        t = time.perf_counter()
        eval_keys = jax.vmap(lambda root: jax.random.fold_in(root, chunks_done))(eval_roots)
        result = jax.device_get(evaluate(state, eval_keys))
        eval_times.append(time.perf_counter() - t)
        for i, s in enumerate(seeds):
            mine = None if chunk_metrics is None else {m: chunk_metrics[m][i] for m in chunk_metric_names}
            rows[s].append(training.metrics_row(agent, chunks_done, {k: v[i] for k, v in result.items()},
                                                chunk_metric_names, mine, sps))

    def stage() -> None:
        for s in seeds:
            publishing.stage(dirs[s], {contracts.METRICS: metrics_io.metrics_csv(rows[s], columns)}, record(s))

    def publish() -> None:
        for i, s in enumerate(seeds):
            files = {contracts.METRICS: metrics_io.metrics_csv(rows[s], columns)}
            files.update(training.kept_files(resolved, s, seed_slice(state, axes, i),
                                             agent.num_chunks, rows[s][-1]["env_steps"]))
            publishing.publish(dirs[s], files, record(s))

    def report() -> None:
        first = rows[seeds[0]][-1]
        success = " ".join(f"{rows[s][-1]['success']:.3f}" for s in seeds)
        sps = "-" if first["sps"] is None else f"{first['sps'] * len(seeds):,.0f}"
        say(f"[{label}] eval {len(rows[seeds[0]])}/{num_evals} steps {first['env_steps']:,} "
            f"success {success} sps (all seeds) {sps}")

    evaluate_rows(0, None, None)
    report()
    for chunk in range(agent.num_chunks):
        stage()
        t = time.perf_counter()
        state, chunk_metrics = train_chunk(state)
        chunk_metrics = jax.device_get(chunk_metrics)
        chunk_times.append(time.perf_counter() - t)
        evaluate_rows(chunk + 1, chunk_metrics, agent.steps_per_chunk / chunk_times[-1])
        report()
    publish()
    return rows
