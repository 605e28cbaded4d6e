"""The vehicle cards' safety lines in real headless Chromium (issues #16 and #17): a boat whose GCS failsafe
is off gets a warning on its card; a signed link shows its counters, and forged packets sent to the service
are counted there."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavlink_forge import MAX_TIMESTAMP, WRONG_KEY, pack
from test_dashboard import assert_clean, open_dashboard, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]

WARNING = "GCS failsafe off: a lost link will not hold the boat"
KEY = bytes(range(7, 39))
SCENARIO = Path(__file__).resolve().parents[2] / "missions" / "thesis-blob.geojson"


def _card(page: Any, vehicle_id: str) -> Any:
    return page.locator(f'.vehicle-card[data-vehicle="{vehicle_id}"]')


def test_a_boat_without_gcs_failsafe_gets_a_warning_on_its_card(manual_system: Any, watched_page: Any,
                                                               artifacts: Path) -> None:
    page, watch = watched_page
    open_dashboard(page, manual_system)
    warning = _card(page, "asv1").locator('[data-field="failsafe"]')
    warning.wait_for(state="visible", timeout=60_000)      # read from the boat on connect, then polled
    assert warning.inner_text() == WARNING
    assert "safety-warning" in (warning.get_attribute("class") or "")
    assert "FS_GCS_ENABLE 0" in (warning.get_attribute("title") or "")
    assert _card(page, "asv1").get_attribute("data-failsafe") == "off"
    # the UAV's link knows no GCS failsafe: nothing shown; an unsigned boat shows no signing counters
    assert _card(page, "uav1").locator('[data-field="failsafe"]').is_hidden()
    assert _card(page, "asv1").locator('[data-field="signing"]').is_hidden()
    assert manual_system.get("/api/vehicles/asv1")["safety"]["gcs_failsafe"]["warning"] == WARNING
    _card(page, "asv1").screenshot(path=str(artifacts / "dashboard-gcs-failsafe-off.png"))
    assert_clean(watch)


@pytest.fixture
def signed_system(tmp_path: Path) -> Iterator[Any]:
    """The service and mocks with a signed ASV link and the boat's GCS failsafe on (FS_GCS_ENABLE 1, Hold)."""
    from dashboard_system import MockSystem, write_slick

    with MockSystem(tmp_path / "data", write_slick(tmp_path / "thesis-blob.geojson", SCENARIO),
                    asv_signing_key=KEY, asv_params={"FS_GCS_ENABLE": 1}) as system:
        yield system


def test_a_signed_boat_shows_its_signing_counters_and_forged_packets_are_counted(signed_system: Any,
                                                                                 watched_page: Any) -> None:
    page, watch = watched_page
    open_dashboard(page, signed_system)
    card = _card(page, "asv1")
    failsafe = card.locator('[data-field="failsafe"]')
    failsafe.wait_for(state="visible", timeout=60_000)
    assert failsafe.inner_text().startswith("GCS failsafe on: Hold after 5 s")
    assert "safety-warning" not in (failsafe.get_attribute("class") or "")
    signing = card.locator('[data-field="signing"]')
    signing.wait_for(state="visible", timeout=30_000)
    assert "refused 0 unsigned, 0 wrongly signed" in signing.inner_text()

    heartbeat = mavlink.MAVLink_heartbeat_message(11, 3, 0, 0, 4, 3)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
        for _ in range(3):
            attacker.sendto(pack(heartbeat, 2, 1), signed_system.asv_address)                           # unsigned
            attacker.sendto(pack(heartbeat, 2, 1, WRONG_KEY, MAX_TIMESTAMP), signed_system.asv_address)  # wrong key
    counts = wait_for(page, lambda: (s := signed_system.get("/api/vehicles/asv1")["safety"]["signing"])["unsigned"]
                      >= 3 and s["bad_signature"] >= 3 and s, 30, "the forged packets counted by the service")
    expected = f"refused {counts['unsigned']} unsigned, {counts['bad_signature']} wrongly signed"
    text = wait_for(page, lambda: expected in (t := signing.inner_text()) and t, 30, f"{expected!r} on the card")
    assert text.startswith("Signed link: ") and " good · refused " in text
    assert "safety-refused" in (signing.get_attribute("class") or "")
    assert_clean(watch)
