"""Shared fixtures. Helpers live in tests/support.py (``from support import ...``); the real autopilots in
tests/sitl_support.py."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings

import sitl_support
from sitl_support import Px4Sitl, start_px4
from support import ARTIFACTS, DATA, ROOT, SCENARIO_NAMES, SCENARIOS, SHARED, scenario_geometry_wgs84, shared_path

# Under CI the property tests draw the same examples every run (a red CI is then reproducible and a green one
# stays green); locally they explore new examples each run. `HYPOTHESIS_PROFILE=explore` forces exploring.
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "explore"))

__all__ = ["ARTIFACTS", "DATA", "ROOT", "SCENARIO_NAMES", "SCENARIOS", "SHARED", "scenario_geometry_wgs84", "shared_path"]


@pytest.fixture
def shared() -> Path:
    if not SHARED.exists():
        pytest.skip(f"shared material not found at {SHARED}")
    return SHARED


@pytest.fixture
def artifacts() -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS


# A failed test that ran a real autopilot (tests/sitl_support.py) gets its console tail in the report.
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


#: Leixoes, where the project's scenarios are: the real autopilots' home in the tests.
SITL_HOME = (41.1770, -8.7150)


@pytest.fixture(scope="module")
def px4(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Px4Sitl]:
    """A fresh PX4 SITL for this test module, ready for takeoff, at ``SITL_HOME``, speed 4."""
    owner = request.module.__name__
    vehicle = start_px4(tmp_path_factory.mktemp("px4"), SITL_HOME, speed=4.0, owner=owner)
    try:
        yield vehicle
    finally:
        vehicle.stop()
        sitl_support.RUNNING.get(owner, []).remove(vehicle)
