"""The arrows of the ASV link and the shared mission protocol point one way (read from the source's imports).

Every import counts, also those inside functions and under ``if TYPE_CHECKING``.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "groundstation"


def imports_of(path: Path) -> set[str]:
    """The groundstation modules ``path`` imports (``from a import b`` counts as ``a`` and ``a.b``)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {name for name in found if name.startswith("groundstation")}


def layer(module: str) -> str:
    """``groundstation.links.asv`` -> ``links`` ('' for the package root)."""
    return module.split(".")[1] if "." in module else ""


def test_the_asv_links_parts_never_import_the_link() -> None:
    parts = sorted(p for p in (PACKAGE / "links").glob("asv_*.py"))
    assert len(parts) >= 8
    for part in parts:
        assert "groundstation.links.asv" not in imports_of(part), f"{part.name} imports the link back"


def test_the_mission_protocol_imports_only_the_pure_core() -> None:
    for path in (PACKAGE / "protocol").glob("*.py"):
        for name in imports_of(path):
            assert layer(name) in ("protocol", "model", "errors", "geo"), f"{path.name} imports {name}"


def test_the_link_and_the_mock_share_the_protocol_and_the_service_knows_no_mock() -> None:
    assert any(n.startswith("groundstation.protocol") for n in imports_of(PACKAGE / "links" / "asv_transfer.py"))
    assert any(n.startswith("groundstation.protocol") for n in imports_of(PACKAGE / "sim" / "asv_mission.py"))
    for path in (PACKAGE / "service").rglob("*.py"):
        bad = {n for n in imports_of(path) if layer(n) in ("sim", "demo", "commands")}
        assert not bad, f"{path.relative_to(PACKAGE)} imports {sorted(bad)}"
