"""The real-autopilot tier: every test here is marked ``sitl`` (and runs PX4 or ArduRover SITL).

Fixtures start a fresh autopilot per test module (``px4``) with a claimed instance number; a failed
test gets the autopilots' console tails in its report (section "autopilot console").
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

import sitl_support
from sitl_support import Px4Sitl, start_px4

#: Leixoes, where the project's scenarios are.
HOME = (41.1770, -8.7150)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.sitl)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()
    if report.failed:
        owners = {item.nodeid, item.module.__name__ if item.module else ""}
        for owner in owners:
            for pilot in sitl_support.RUNNING.get(owner, []):
                report.sections.append((f"autopilot console: {pilot.name} ({pilot.console})",
                                        pilot.console_tail(150)))


@pytest.fixture(scope="module")
def px4(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Px4Sitl]:
    """A fresh PX4 SITL for this test module, ready for takeoff, at ``HOME``, speed 4."""
    owner = request.module.__name__
    vehicle = start_px4(tmp_path_factory.mktemp("px4"), HOME, speed=4.0, owner=owner)
    try:
        yield vehicle
    finally:
        vehicle.stop()
        sitl_support.RUNNING.get(owner, []).remove(vehicle)
