"""The package's layout rules (issue #15), measured from the imports themselves.

Every import counts, also those inside functions and under ``if TYPE_CHECKING:``: a file that
needs another at run time or to be read is coupled to it. The rules:

- no import cycle between files;
- the pure core (``planning/``, ``perception/``, ``io/``, ``model.py``, ``geo.py``, ``errors.py``)
  imports nothing from ``service/``, ``links/``, ``sim/`` or ``commands/``;
- ``links/`` imports nothing from ``service/``, ``sim/`` or ``commands/``;
- ``service/`` imports nothing from ``sim/`` or ``commands/``;
- no file in ``groundstation/`` is over 500 lines.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "groundstation"
MAX_LINES = 500
CORE = ("planning", "perception", "io", "model", "geo", "errors")
RULES = [
    ("the pure core", CORE, ("service", "links", "sim", "commands")),
    ("links/", ("links",), ("service", "sim", "commands")),
    ("service/", ("service",), ("sim", "commands")),
]


def modules(package: Path = PACKAGE) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` under the package."""
    found = {}
    for path in package.rglob("*.py"):
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


def import_graph(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (``from pkg import name`` counts as ``pkg.name``
    when that is a module, else as ``pkg``)."""
    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                deps.update(r for a in node.names if (r := resolve(a.name)))
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                for alias in node.names:
                    full = f"{source}.{alias.name}"
                    target = full if full in mods else resolve(source)
                    if target:
                        deps.add(target)
        deps.discard(name)
        graph[name] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def violations(graph: dict[str, set[str]]) -> list[str]:
    found = []
    for module, deps in sorted(graph.items()):
        for label, sources, forbidden in RULES:
            if room(module) in sources:
                found += [f"{module} -> {dep} ({label} must not import {room(dep)}/)"
                          for dep in sorted(deps) if room(dep) in forbidden]
    return found


GRAPH = import_graph(modules())


def test_the_checker_sees_a_cycle_and_a_forbidden_arrow() -> None:
    graph = {"groundstation.planning.a": {"groundstation.planning.b"},
             "groundstation.planning.b": {"groundstation.planning.a", "groundstation.service.x"},
             "groundstation.service.x": set()}
    assert cycles(graph) == [["groundstation.planning.a", "groundstation.planning.b"]]
    assert violations(graph) == ["groundstation.planning.b -> groundstation.service.x "
                                 "(the pure core must not import service/)"]


def test_the_graph_sees_imports_inside_functions() -> None:
    # service/wiring.py imports the links inside its factory functions
    assert any(room(dep) == "links" for dep in GRAPH["groundstation.service.wiring"])


def test_no_import_cycle_between_files() -> None:
    found = cycles(GRAPH)
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


@pytest.mark.parametrize("label", [rule[0] for rule in RULES])
def test_layer_rule(label: str) -> None:
    found = [v for v in violations(GRAPH) if f"({label} " in v]
    assert not found, "\n".join(found)


def test_no_file_over_500_lines() -> None:
    long = {str(p.relative_to(PACKAGE.parent)): n for p in modules().values()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"files over {MAX_LINES} lines: {long}"


def test_test_modules_outside_packages_have_unique_names() -> None:
    """pytest imports a test file outside a package by its bare name (rootdir-relative with
    pythonpath = tests): two tests/*/test_x.py without __init__.py stop the whole run at collection
    (tests/planning/test_progress.py and tests/service/test_progress.py did)."""
    tests = Path(__file__).resolve().parent
    seen: dict[str, list[str]] = {}
    for path in tests.rglob("test_*.py"):
        if not (path.parent / "__init__.py").exists():
            seen.setdefault(path.name, []).append(str(path.relative_to(tests)))
    clashes = {name: paths for name, paths in seen.items() if len(paths) > 1}
    assert not clashes, f"rename one of each (or add __init__.py): {clashes}"


def test_every_cpu_heavy_test_runs_in_a_lane_of_make_test() -> None:
    """``make test``'s core lane skips ``cpu_heavy`` tests; the SITL lane runs only the files it lists,
    so a cpu_heavy test in any other file would never run (scripts/test_lanes.py)."""
    import importlib.util
    import re

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("test_lanes", root / "scripts" / "test_lanes.py")
    assert spec is not None and spec.loader is not None
    lanes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(lanes)
    marked = {str(p.relative_to(root)) for p in (root / "tests").rglob("test_*.py")
              if re.search(r"^\s*@pytest\.mark\.cpu_heavy\b", p.read_text(), re.M)}
    assert marked and marked <= set(lanes.HEAVY_FILES), sorted(marked - set(lanes.HEAVY_FILES))
    commands = lanes.lanes([])
    assert "not cpu_heavy" in " ".join(commands["core"]) and "cpu_heavy" in " ".join(commands["sitl"])
    assert all(f in commands["sitl"] for f in lanes.HEAVY_FILES)
