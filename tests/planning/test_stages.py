"""The planning core's stage order, read from the imports (every import counts, also inside functions).

Within ``planning/coverage/`` and ``planning/border/`` each stage imports only the stages listed
before it (the order the packages' docstrings give); no stage imports its own package's
``__init__``, ``planning.team`` or the other package; ``team.py`` composes them, on top.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

PLANNING = Path(__file__).resolve().parents[2] / "groundstation" / "planning"
#: The stages bottom-up: a stage may import only those before it.
COVERAGE = ("legs", "inputs", "swaths", "layers", "cells", "objectives", "routing", "angle", "trim", "turns",
            "target", "boustrophedon", "sorties", "plan")
BORDER = ("oil", "walk", "placement", "aim", "offset", "potential_fields", "plan", "asv_team")


def planning_imports(path: Path) -> set[str]:
    """Dotted ``groundstation.planning...`` modules (or names) a file imports, absolute or relative."""
    package = "groundstation.planning." + path.parent.name
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return {name for name in found if name.startswith("groundstation.planning")}


@pytest.mark.parametrize("package, order", [("coverage", COVERAGE), ("border", BORDER)])
def test_every_stage_imports_only_the_stages_below_it(package: str, order: tuple[str, ...]) -> None:
    folder = PLANNING / package
    assert sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__") == sorted(order)
    prefix = f"groundstation.planning.{package}"
    other = "border" if package == "coverage" else "coverage"
    for rank, stage in enumerate(order):
        imports = planning_imports(folder / f"{stage}.py")
        used = {name[len(prefix) + 1:].split(".")[0] for name in imports if name.startswith(prefix + ".")}
        later = used & set(order[rank:])
        assert not later, f"{package}/{stage}.py imports {sorted(later)}, listed at or after it"
        assert prefix not in imports, f"{package}/{stage}.py imports its own package's __init__"
        assert not any(n.startswith(("groundstation.planning.team", f"groundstation.planning.{other}",
                                     "groundstation.planning.contour")) for n in imports), \
            f"{package}/{stage}.py imports team, contour or {other}"


def test_team_is_on_top_and_nothing_in_the_stages_imports_it() -> None:
    importers = [p for p in PLANNING.rglob("*.py") if p.name != "team.py"
                 and any(n.startswith("groundstation.planning.team") for n in planning_imports(p))]
    assert importers == []
    team = planning_imports(PLANNING / "team.py")
    assert any(n.startswith("groundstation.planning.coverage.") for n in team)
    assert any(n.startswith("groundstation.planning.border") for n in team)


def test_the_old_addresses_still_resolve_to_the_same_objects() -> None:
    coverage = importlib.import_module("groundstation.planning.coverage")
    contour = importlib.import_module("groundstation.planning.contour")
    border = importlib.import_module("groundstation.planning.border")
    team = importlib.import_module("groundstation.planning.team")
    for name in coverage.__all__:
        assert getattr(coverage, name) is not None, name
    assert set(contour.__all__) == set(border.__all__)
    assert all(getattr(contour, n) is getattr(border, n) for n in border.__all__)
    from groundstation.planning.coverage.plan import plan_from_legs
    from groundstation.planning.coverage.sorties import split_sorties
    assert team.plan_from_legs is plan_from_legs and team.split_sorties is split_sorties
