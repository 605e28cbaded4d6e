"""Helpers shared by the test suite (import as ``from support import ...``; tests/ is on pytest's pythonpath).

Real data comes from ../shared (read-only); tests that need it skip when it is absent.
"""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path
from typing import Any

import pytest
from shapely.geometry import shape

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("GROUNDSTATION_SHARED", ROOT.parent / "shared"))
SCENARIOS = SHARED / "scenarios"
DATA = SHARED / "data"
ARTIFACTS = ROOT / "tests" / "artifacts"

SCENARIO_NAMES = ("thesis-blob", "geometric-forms", "u-shape", "slick-with-hole", "large-slick")


def shared_path(*parts: str) -> Path:
    """A path under ../shared, or skip the test with the reason."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared material not found: {path} (checkout without ../shared)")
    return path


def scenario_geometry_wgs84(name: str):
    data = json.loads(shared_path("scenarios", f"{name}.geojson").read_text())
    return shape(data["features"][0]["geometry"])


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    return _free_port(socket.SOCK_DGRAM)


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing is bound to right now."""
    return _free_port(socket.SOCK_STREAM)


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class GcsBase:
    """A bare ground station (our MAVLink endpoint, pymavlink underneath) talking to one mock vehicle;
    the mock vehicles' tests add their message helpers."""

    def __init__(self, endpoint: Any) -> None:
        self.ep = endpoint
        self.mav = endpoint.mav

    async def expect(self, types: str | tuple[str, ...], timeout_s: float = 2.0) -> object:
        return await self.ep.recv_match(types, timeout_s)
