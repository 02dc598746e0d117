"""Imports run one way, agent -> task -> backend -> vehicle (docs/spec.md; README, "Layout"):
nothing low imports something high, and no two uavland modules import each other, directly or
round a loop. Every import counts, also those inside functions (a lazy import is still a
dependency). The few known exceptions are listed, each with why, to be removed when fixed."""

from __future__ import annotations

import ast
import pathlib

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "uavland"

#: Layer of each module, by its longest dotted prefix listed here: a module may import modules of
#: its own layer or lower ones. The ROS plug spans layers: its backend side is a backend, its
#: policy node and trainer sit on the agents.
LAYERS = {
    "uavland.struct": 0, "uavland.vehicle": 0,
    "uavland.policy": 0,  # numpy only: runs on a companion computer without the rest
    "uavland.backends": 1, "uavland.backends.ros": 1,
    "uavland.safety": 1,  # numpy only: the envelope every plug (ROS, MAVLink) enforces
    "uavland.task": 2,
    "uavland": 2,  # the package itself: ENV_ID and its registration (imports the task only)
    "uavland.envs": 3, "uavland.evaluation": 3, "uavland.baselines": 3, "uavland.plotting": 3,
    "uavland.transfer": 3,  # the evaluation on MuJoCo or any backend
    "uavland.agents": 4, "uavland.backends.ros.policy_node": 4, "uavland.backends.mavlink.policy_node": 4,
    "uavland.experiments": 5, "uavland.backends.ros.training": 5,
    "uavland.cli": 6,
}  # fmt: skip

#: (importer, imported) pairs that break the layering today, each with why (none since issue 12, "Shape").
KNOWN_UPWARD: set[tuple[str, str]] = set()
#: Import cycles known today (sorted module lists), each with why.
KNOWN_CYCLES: set[tuple[str, ...]] = set()


def _modules() -> dict[str, pathlib.Path]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _imports(name: str, path: pathlib.Path, modules: dict) -> set[str]:
    """The uavland modules ``name`` imports (a ``from P import X`` of a submodule X counts as X)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            for alias in node.names:
                out.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base)
    return {m for m in out if m in modules and m != name}


def _layer(module: str) -> int:
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in LAYERS:
            return LAYERS[".".join(parts[:n])]
    raise AssertionError(f"{module} has no layer in LAYERS: add it")


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def test_nothing_low_imports_something_high():
    graph = _graph()
    upward = {(a, b) for a, deps in graph.items() for b in deps if _layer(b) > _layer(a)}
    new = sorted(upward - KNOWN_UPWARD)
    assert not new, "upward imports (importer -> imported, layers in LAYERS): " + ", ".join(
        f"{a} ({_layer(a)}) -> {b} ({_layer(b)})" for a, b in new
    )
    assert not KNOWN_UPWARD - upward, f"fixed, remove from KNOWN_UPWARD: {sorted(KNOWN_UPWARD - upward)}"


def _cycles(graph: dict[str, set[str]]) -> list[tuple[str, ...]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(tuple(sorted(component)))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    graph = _graph()
    # a package's __init__ importing its own submodules is how Python packages work, not a cycle
    graph = {a: {b for b in deps if not b.startswith(a + ".")} for a, deps in graph.items()}
    cycles = set(_cycles(graph))
    assert not cycles - KNOWN_CYCLES, f"import cycles: {sorted(cycles - KNOWN_CYCLES)}"
    assert not KNOWN_CYCLES - cycles, f"fixed, remove from KNOWN_CYCLES: {sorted(KNOWN_CYCLES - cycles)}"


def test_the_check_sees_an_upward_import_and_a_cycle():
    graph = {"uavland.vehicle.iris": {"uavland.agents.sac"}, "uavland.agents.sac": {"uavland.vehicle.iris"}}
    assert _layer("uavland.vehicle.iris") < _layer("uavland.agents.sac")
    assert _cycles(graph) == [("uavland.agents.sac", "uavland.vehicle.iris")]
