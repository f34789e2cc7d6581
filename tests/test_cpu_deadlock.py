"""The MJX env must not deadlock on a CPU, and `import repro` is what prevents it.

With jaxlib 0.10.x and XLA's default (concurrency-optimised) CPU scheduler, one jitted
`vmap(env.step)` of 64 environments never returns from N = 4-5 cubes on a 2-core
machine (two batched Cholesky calls block both intra-op threads; see
`repro._xla_flags`). The package appends `--xla_cpu_enable_concurrency_optimized_scheduler=false`
to XLA_FLAGS when it is imported; these tests check that rule and run the env in child
processes that start with the flag removed from XLA_FLAGS, so only the package's own fix
can save them. A deadlock leaves a child asleep (no output, no CPU use): the parent kills
it after 90 s of that and the test fails naming the case, instead of hanging CI.

`REPRO_KEEP_XLA_FLAGS=1 pytest tests/test_cpu_deadlock.py` switches the fix off in the
children and shows the deadlock (the env test then fails at the first case that hangs).

The child is also a script: `python tests/test_cpu_deadlock.py 5:pd:64 3:pd:256:full ...`.
"""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
import time

import pytest

from repro import _xla_flags  # in the child too: repro is imported before JAX

# Every cube count in both action spaces at 64 environments, and 3 cubes at 256 (the
# smallest N that deadlocked at 256). Compiling a vmapped step is the whole cost (about 45
# CPU seconds each at XLA's default optimisation), so the children compile with
# `jax_disable_most_optimizations` (XLA backend optimisation level 0, no expensive LLVM
# passes: about 25 CPU seconds). The deadlock is a race of two pool threads in the run-time
# order of the thunks, so it depends on the program and the timing: with the fix off under
# that setting, 5 cubes PD-5 (twice) and 4, 6 and 7 cubes raw hung, while 1-3, 5, 8 and 9
# cubes raw returned (one try each; 5 raw also returned at full optimisation). The test
# fails when any case hangs. The 256-env case compiles as users do (":full"), so the
# default optimisation level is covered too. The cases run in
# two children at once (one per core of a 2-core CI host), each compiling its cases in
# turn; a case seen to hang without the fix comes first in each, so that such a run fails
# within minutes.
CASES = [[(4, "raw", 64)] + [(n, "raw", 64) for n in range(1, 10) if n != 4]
         + [(3, "pd", 256, "full")],
         [(5, "pd", 64)] + [(n, "pd", 64) for n in range(1, 10) if n != 5]]
POOL_THREADS = 2  # the deadlock needs every intra-op pool thread blocked: pin each child to 2 CPUs
IDLE_S = 90  # seconds without output or CPU use that count as a deadlock
WALL_S = 3600  # cap on the whole child, for a machine too loaded to tell


# --------------------------------------------------------------------------- flag rules

@pytest.mark.parametrize("before, after", [
    (None, _xla_flags.FLAG_SETTING),
    ("", _xla_flags.FLAG_SETTING),
    ("--xla_dump_to=/tmp/x", f"--xla_dump_to=/tmp/x {_xla_flags.FLAG_SETTING}"),
    (f"--a=1 {_xla_flags.FLAG_SETTING} --b=2", f"--a=1 {_xla_flags.FLAG_SETTING} --b=2"),
    (f"--{_xla_flags.FLAG}=true", f"--{_xla_flags.FLAG}=true"),
    (f"--{_xla_flags.FLAG}", f"--{_xla_flags.FLAG}"),
])
def test_merged_flags_appends_once_and_keeps_the_users(before, after):
    assert _xla_flags.merged_flags(before) == after


@pytest.mark.parametrize("flags, value", [
    (None, None), ("--xla_dump_to=/x", None), ("--xla_cpu_enable_concurrency_optimized_scheduler_x=1", None),
    (f"--{_xla_flags.FLAG}", "true"), (f"-{_xla_flags.FLAG}=0", "0"),
    (f"--{_xla_flags.FLAG}=false --{_xla_flags.FLAG}=TRUE", "true"),
])
def test_user_setting_reads_xla_syntax(flags, value):
    assert _xla_flags.user_setting(flags) == value


def _child_env(**extra) -> dict:
    """The environment with the flag removed from XLA_FLAGS (the package must add it)."""
    env = dict(os.environ)
    flags = _xla_flags._FLAG_RE.sub(" ", env.get("XLA_FLAGS", "")).strip()
    if flags:
        env["XLA_FLAGS"] = flags
    else:
        env.pop("XLA_FLAGS", None)
    env.update(extra)
    return env


def _python(code: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=120)


def test_import_appends_flag_before_backends_start():
    env = _child_env(XLA_FLAGS="--xla_dump_hlo_as_text", REPRO_KEEP_XLA_FLAGS="")
    out = _python("import os, repro, jax; jax.devices(); "
                  "print(repro._xla_flags.STATUS, os.environ['XLA_FLAGS'])", env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["appended", "--xla_dump_hlo_as_text", _xla_flags.FLAG_SETTING]


def test_import_after_jax_backends_warns():
    env = _child_env(REPRO_KEEP_XLA_FLAGS="")
    out = _python("import warnings, jax; jax.devices(); warnings.simplefilter('always'); "
                  "import os, repro; print(repro._xla_flags.STATUS, 'XLA_FLAGS' in os.environ)", env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["too-late", "False"]
    assert "JAX created its backends before repro was imported" in out.stderr


# --------------------------------------------------------------------------- the env

def _cpu_seconds(pid: int) -> float | None:
    """CPU seconds (user + system, all threads) used so far by process `pid` (Linux /proc)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _spec(case) -> str:
    return ":".join(str(x) for x in case)


def _run_child(cases, env, idle_s=IDLE_S, wall_s=WALL_S, stop: threading.Event | None = None):
    """Run the cases in one child; returns (status, result rows, error or None).

    A deadlocked child sleeps in futex waits: it is declared stuck when it printed nothing
    and used less than 0.25 CPU seconds over `idle_s` (a compile keeps using CPU, so even
    on a machine with load 25 it is not mistaken for a deadlock); `wall_s` caps the run.
    Where `stop` is set (another child failed) the child is killed and an error returned.
    """
    args = [_spec(c) for c in cases]
    proc = subprocess.Popen([sys.executable, __file__, *args], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout] + [lines.put(None)],
                     daemon=True).start()
    rows, status, log, started = [], None, [], None
    t_start = time.monotonic()
    last = (time.monotonic(), _cpu_seconds(proc.pid) or 0.0)  # last sign of life
    try:
        while True:
            try:
                line = lines.get(timeout=5)
            except queue.Empty:
                if stop is not None and stop.is_set():
                    return status, rows, f"{started}: stopped (another child failed)"
                now, cpu = time.monotonic(), _cpu_seconds(proc.pid)
                if cpu is not None and cpu - last[1] >= 0.25:
                    last = (now, cpu)
                elif now - last[0] > (idle_s if cpu is not None else wall_s):
                    return status, rows, (f"{started}: no output and no CPU use for "
                                          f"{now - last[0]:.0f} s (deadlock)\n" + "".join(log[-20:]))
                if now - t_start > wall_s:
                    return status, rows, f"{started}: over {wall_s} s in all\n" + "".join(log[-20:])
                continue
            if line is None:
                break
            last = (time.monotonic(), _cpu_seconds(proc.pid) or last[1])
            log.append(line)
            if line.startswith("STATUS "):
                status = line.split()[1]
            elif line.startswith("START "):
                started = line.split()[1]
            elif line.startswith("ROW "):
                rows.append(json.loads(line[4:]))
        proc.wait(timeout=30)
        if proc.returncode != 0:
            return status, rows, f"child exited {proc.returncode}\n" + "".join(log[-30:])
        return status, rows, None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _run_children(groups, env):
    """Run each group of cases in its own child, all at once; a failure stops the others.

    Returns one (status, rows, error) per group, in order.
    """
    stop = threading.Event()
    results = [None] * len(groups)

    def one(i):
        results[i] = _run_child(groups[i], env, stop=stop)
        if results[i][2] is not None:
            stop.set()

    threads = [threading.Thread(target=one, args=(i,)) for i in range(len(groups))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return results


@pytest.mark.slow
def test_env_steps_on_cpu_for_every_cube_count():
    every = {(n, c, 64) for n in range(1, 10) for c in ("raw", "pd")}
    assert every <= {c[:3] for group in CASES for c in group}
    env = _child_env()
    t0 = time.perf_counter()
    results = _run_children(CASES, env)
    wall = time.perf_counter() - t0
    rows = [r for _, group_rows, _ in results for r in group_rows]
    print(f"\n{len(rows)} cases in {wall:.0f} s:",
          *(f"{r['case']} {r['seconds']:.0f}s (cpu {r['cpu_s']:.0f}s)" for r in rows))
    errors = [e for _, _, e in results if e is not None]
    # a child that hung names its case; one stopped because of it says so, and comes last
    errors.sort(key=lambda e: "stopped (another child failed)" in e)
    assert not errors, "\n\n".join(errors)
    for (status, group_rows, _), group in zip(results, CASES):
        if os.environ.get(_xla_flags.OPT_OUT_ENV, "") in ("", "0"):
            assert status == "appended"
        assert [r["case"] for r in group_rows] == [_spec(c) for c in group]
        for r in group_rows:
            assert r["finite"], r
            assert r["steps"] == [1] * r["num_envs"], r  # one decision counted per env


# --------------------------------------------------------------------------- child

def _child(args: list[str]) -> int:
    print("STATUS", _xla_flags.STATUS, os.environ.get("XLA_FLAGS", ""), flush=True)
    # XLA sizes its intra-op pool from the CPU affinity: 2 threads, as on the 2-core machine
    # where the deadlock was found, also on a larger host (set before JAX starts a backend)
    os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:POOL_THREADS])
    import jax
    import jax.numpy as jnp

    from repro import stacking

    for spec in args:
        n, control, b, *opt = spec.split(":")
        n, b = int(n), int(b)
        if opt not in ([], ["full"]):
            raise SystemExit(f"case {spec!r}: the optional fourth field must be 'full'")
        jax.config.update("jax_disable_most_optimizations", opt != ["full"])
        print("START", spec, flush=True)
        t0, c0 = time.perf_counter(), time.process_time()
        env = stacking.make(n, control, 5)
        k_reset, k_act = jax.random.split(jax.random.PRNGKey(n))
        state = jax.jit(jax.vmap(env.reset))(jax.random.split(k_reset, b))
        action = jax.random.uniform(k_act, (b, env.action_size), minval=-1.0, maxval=1.0)
        new = jax.jit(jax.vmap(env.step))(state, action)
        jax.block_until_ready(new)
        finite = bool(jnp.all(jnp.isfinite(new.obs)) & jnp.all(jnp.isfinite(new.reward)))
        row = {"case": spec, "num_envs": b, "seconds": time.perf_counter() - t0,
               "cpu_s": time.process_time() - c0,
               "finite": finite, "steps": [int(s) for s in new.info["steps"]]}
        print("ROW", json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(_child(sys.argv[1:]))
