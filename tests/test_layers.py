"""The package is layered: no module of src/repro imports, directly or through others, a
module that imports it back (at module level or inside a function: both are arrows), and
function-local imports do not stand in for a layering. The only ones left keep a command
from importing what it does not need (listed in ALLOWED_LOCAL with the reason)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

ALLOWED_LOCAL = {
    # The command line checks a request before anything heavy is imported: the train, eval,
    # render, campaign and bench commands import JAX (and render MuJoCo, after setting
    # MUJOCO_GL) only once their arguments are known to be good.
    ("repro.cli", "repro.driver.training"), ("repro.cli", "repro.registry.config"),
    ("repro.cli", "repro.driver.policy"), ("repro.cli", "repro.gpu.campaign"), ("repro.cli", "repro.bench.throughput"),
    # Asks whether JAX already initialised its backends, without importing JAX itself (the
    # module runs before JAX is imported, to set XLA_FLAGS).
    ("repro._xla_flags", "jax._src"),
    # The run folder keeps its checkpoint, whose format imports JAX; the folder is a light
    # module (the Snakefile reads it), and only a training process asks for a checkpoint.
    ("repro.runs.folder", "repro.runs.checkpoint"),
    # An optional dependency (an .mp4 needs imageio with ffmpeg; a .gif only pillow).
    ("repro.driver.policy", "imageio.v3"),
    # MJX's Warp implementation is optional (the `warp` extra, a CUDA machine): the module
    # checks it imports, and reads its types, only when a task asks for backend mjx_warp.
    ("repro.stacking.warp", "warp"), ("repro.stacking.warp", "mujoco.mjx.warp"),
    ("repro.stacking.warp", "mujoco.mjx.third_party.mujoco_warp._src.types"),
}
"""(module, imported) pairs allowed inside a function."""

LIGHT = ("repro.cli", "repro.contracts", "repro.runs.done_rule", "repro.pipeline.run_plan",
         "repro.runs.run_request", "repro.runs.preflight", "repro.gpu.archive", "repro.gpu.calibration",
         "repro.registry.experiments", "repro.registry.figures", "repro.pipeline.captions", "repro.agents.agent_config",
         "repro.task", "repro.runs.formats", "repro.runs.folder",
         "repro.pipeline.status")
"""Modules the Snakefile, the fast commands and the GPU slot wrapper import: no JAX, MuJoCo,
flax or pandas behind them."""


def modules(src: Path = SRC, package: str | None = None) -> dict[str, Path]:
    out = {}
    for path in sorted((src / package if package else src).rglob("*.py")):
        parts = path.relative_to(src).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _targets(name: str, is_package: bool, node, known: dict) -> list[str]:
    """The known modules an import statement of module `name` loads (its own name first
    resolved for relative imports; `from pkg import mod` is the module pkg.mod)."""
    if isinstance(node, ast.Import):
        found = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            parts = name.split(".") if is_package else name.split(".")[:-1]
            parts = parts[:len(parts) - (node.level - 1)]
            base = ".".join(parts + ([node.module] if node.module else []))
        found = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
    out = []
    for target in found:
        while target and target not in known:
            target = target.rpartition(".")[0]
        if target and target != name:
            out.append(target)
    return out


def import_graph(src: Path = SRC, package: str | None = None
                 ) -> tuple[dict[str, set[str]], list[tuple[str, str, int]]]:
    """(module -> the package modules it imports anywhere in it, and every import inside a
    function or class body as (module, imported name, line)); `package`: only that folder of
    `src`."""
    known = modules(src, package)
    graph: dict[str, set[str]] = {name: set() for name in known}
    local = []
    for name, path in known.items():
        tree = ast.parse(path.read_text(), str(path))
        top = set()
        for stmt in tree.body:  # module level, including under if / try
            if not isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                top.update(id(n) for n in ast.walk(stmt))
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            graph[name].update(_targets(name, path.name == "__init__.py", node, known))
            if id(node) not in top:
                for alias in node.names:
                    what = alias.name if isinstance(node, ast.Import) else (node.module or "")
                    targets = _targets(name, path.name == "__init__.py", node, known)
                    local.append((name, targets[0] if targets else what, node.lineno))
    return graph, local


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles: one path per strongly connected component of two or more
    modules (or a module importing itself), as a -> b -> ... -> a."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph[v]:
                found.append(_path(graph, set(component)))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return found


def _path(graph: dict[str, set[str]], component: set[str]) -> list[str]:
    """A circle through the component, from its first module back to it (breadth first)."""
    start = min(component)
    previous = {start: None}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v] & component):
            if w == start:
                path = [v]
                while previous[path[-1]] is not None:
                    path.append(previous[path[-1]])
                return [start] + path[::-1][1:] + [start] if len(path) > 1 or v != start else [start, start]
            if w not in previous:
                previous[w] = v
                queue.append(w)
    return sorted(component)  # pragma: no cover - a component always has a circle


def test_no_import_circle():
    graph, _ = import_graph()
    assert len(graph) > 40 and "repro.runs.done_rule" in graph["repro.runs.folder"]  # it sees the package
    found = cycles(graph)
    assert not found, "import circles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_function_local_imports_are_the_listed_ones():
    _, local = import_graph()
    unlisted = sorted({(m, t) for m, t, _ in local} - ALLOWED_LOCAL)
    where = [f"{m} imports {t} inside a function (line {line})" for m, t, line in local
             if (m, t) in unlisted]
    assert not where, "\n".join(where)


def test_the_cycle_finder_finds_a_circle(tmp_path):
    """The test above can fail: a circle through a function-local import is found."""
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from pkg import b\n")
    (package / "b.py").write_text("def f():\n    from pkg.c import g\n")
    (package / "c.py").write_text("import pkg.a as a\n\ndef g():\n    pass\n")
    (package / "d.py").write_text("from . import a\n")
    graph, local = import_graph(tmp_path)
    assert cycles(graph) == [["pkg.a", "pkg.b", "pkg.c", "pkg.a"]]
    assert local == [("pkg.b", "pkg.c", 2)]


def test_the_light_modules_import_no_jax():
    code = ("import sys\n" + "".join(f"import {m}\n" for m in LIGHT)
            + "print(sorted({m.split('.')[0] for m in sys.modules} & {'jax', 'jaxlib', 'mujoco', "
              "'flax', 'pandas', 'optax'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert out.strip() == "[]", out


def test_the_env_layer_imports_only_the_task_and_the_contracts():
    """repro.stacking sits below the agents, the registry and the drivers: of the package
    it imports only itself, repro.task and repro.contracts."""
    graph, _ = import_graph()
    allowed = {"repro.task", "repro.contracts"}
    for module, imported in graph.items():
        if module == "repro.stacking" or module.startswith("repro.stacking."):
            outside = {m for m in imported if not m.startswith("repro.stacking")} - allowed
            assert not outside, f"{module} imports {sorted(outside)}"
    assert graph["repro.task"] <= {"repro.contracts"}


def stage_of(module: str) -> tuple[int, str] | None:
    """(index in repro.LAYERS, the stage's name) of a package module; None if it has none."""
    import repro

    found = None
    for index, names in enumerate(repro.LAYERS):
        for name in names:
            if module == name or (name != "repro" and module.startswith(name + ".")):
                found = (index, name)
    return found


def _folders(index: int) -> bool:
    """Whether an entry of repro.LAYERS is stage folders side by side (gpu and bench), which
    do not import each other; an entry of single modules (the base) imports itself freely."""
    import repro

    return all((SRC / Path(*name.split("."))).is_dir() for name in repro.LAYERS[index])


def layer_violations(graph: dict[str, set[str]]) -> list[str]:
    """Imports that climb: a module importing one of a later entry of repro.LAYERS, or of
    another stage of its own entry."""
    out = []
    for module, imported in sorted(graph.items()):
        mine = stage_of(module)
        if mine is None:
            out.append(f"{module} is in no stage of repro.LAYERS")
            continue
        for target in sorted(imported):
            theirs = stage_of(target)
            if theirs is None or theirs[0] > mine[0] or (theirs[0] == mine[0] and theirs[1] != mine[1]
                                                         and _folders(mine[0])):
                out.append(f"{module} ({mine[1]}) imports {target} "
                           f"({theirs[1] if theirs else 'no stage'})")
    return out


def test_every_import_goes_down_the_stages():
    graph, _ = import_graph()
    assert "repro.runs.done_rule" in graph and "repro.registry.experiments" in graph["repro.runs.done_rule"]
    assert layer_violations(graph) == []


def test_a_climbing_import_is_found():
    """The test above can fail: the run folder importing the driver, or gpu importing bench."""
    graph = {"repro.runs.done_rule": {"repro.driver.training", "repro.contracts"},
             "repro.gpu.campaign": {"repro.bench.throughput", "repro.pipeline.run_plan"},
             "repro.driver.training": {"repro.runs.done_rule"}}
    assert layer_violations(graph) == [
        "repro.gpu.campaign (repro.gpu) imports repro.bench.throughput (repro.bench)",
        "repro.runs.done_rule (repro.runs) imports repro.driver.training (repro.driver)"]


def test_the_top_of_the_package_is_its_stages_and_a_few_base_modules():
    top = sorted(p.name for p in (SRC / "repro").glob("*.py"))
    assert len(top) <= 8, top


def test_paper_checks_has_no_import_circle():
    graph, _ = import_graph(SRC.parent, "paper_checks")
    assert "paper_checks.data" in graph["paper_checks.claims"]  # it sees the package
    found = cycles(graph)
    assert not found, "import circles:\n" + "\n".join(" -> ".join(c) for c in found)
