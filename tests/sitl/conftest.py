"""The real-autopilot tier: every test here is marked ``sitl`` (and runs PX4 or ArduRover SITL).

The fixtures (``px4``: a fresh PX4 SITL per test module, with a claimed instance number) and the hook that
attaches a failed test's autopilot console to its report are in tests/conftest.py, for every tier.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from sitl_support import fixed_ports


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.sitl)


@pytest.fixture
def the_fixed_ports(request: pytest.FixtureRequest) -> Iterator[None]:
    """PX4 instance 0 and ports 14540 / 14541 / 14550 for this test alone: ``make test`` runs the PX4 and the
    boat lanes side by side, and the two whole operations use these fixed ports."""
    with fixed_ports(request.node.nodeid):
        yield
