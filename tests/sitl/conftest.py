"""The real-autopilot tier: every test here is marked ``sitl`` (and runs PX4 or ArduRover SITL).

The fixtures (``px4``: a fresh PX4 SITL per test module, with a claimed instance number) and the hook that
attaches a failed test's autopilot console to its report are in tests/conftest.py, for every tier.
"""

from __future__ import annotations

from pathlib import Path

import pytest


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.sitl)
