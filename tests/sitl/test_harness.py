"""The tier's own harness: a real PX4 starts, answers MAVSDK through the project's link, and stops by PID."""

from __future__ import annotations

import pytest

from groundstation.links.px4 import Px4Link


@pytest.mark.timeout(120)
async def test_real_px4_connects_and_reports_its_home(px4) -> None:
    link = Px4Link("uav1", px4.api_url)
    try:
        await link.connect(timeout_s=60)
        assert link.home is not None
        assert abs(link.home.lat_deg - px4.home[0]) < 1e-4 and abs(link.home.lon_deg - px4.home[1]) < 1e-4
    finally:
        await link.close()
    assert px4.alive(), "PX4 died while the link talked to it"
