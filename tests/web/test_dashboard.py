"""The operator's dashboard in real headless Chromium against the real service and the mock vehicles.

Acceptance of issue #6: the page loads with no console errors and no request leaving
127.0.0.1 (no tile URL), shows the slick, both plans and both vehicles moving; plan ->
approve -> upload -> start through the UI changes the vehicles' state as read back over
the API; an upload the vehicle refuses shows the vehicle's reason; screenshots are kept
in tests/artifacts/.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]

ROOT = Path(__file__).resolve().parents[2]


def summary(page: Any) -> dict[str, Any]:
    return page.evaluate("window.groundstation.map.summary()")  # type: ignore[no-any-return]


def wait_for(page: Any, predicate: Callable[[], Any], timeout_s: float, what: str, every_s: float = 0.25) -> Any:
    """Poll ``predicate``; wait through the page, never time.sleep: the route that guards against
    requests leaving 127.0.0.1 is answered by this thread, so a sleeping test stalls the page."""
    deadline = time.monotonic() + timeout_s
    last: Any = None
    while time.monotonic() < deadline:
        last = predicate()
        if last:
            return last
        page.wait_for_timeout(every_s * 1000)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}; last value: {last!r}")


def confirm(page: Any, button: Any) -> str:
    """Press an action's button, check the confirmation dialog appears, confirm it; return its question."""
    button.click()
    dialog = page.locator("#confirm-dialog")
    dialog.wait_for(state="visible", timeout=5000)
    question = page.locator("#confirm-text").inner_text()
    page.locator("#confirm-ok").click()
    dialog.wait_for(state="hidden", timeout=5000)
    return question  # type: ignore[no-any-return]


def answer_of(page: Any, selector: str, timeout_s: float = 60, before: str | None = None) -> tuple[str, str]:
    """Wait until the answer line under an action says something new (not ``before``, not 'sending…')."""
    node = page.locator(selector)

    def done() -> tuple[str, str] | None:
        text = node.inner_text()
        fresh = text and text not in ("sending…", before)
        return (text, node.get_attribute("class") or "") if fresh else None

    return wait_for(page, done, timeout_s, f"an answer in {selector}")  # type: ignore[no-any-return]


def act(page: Any, button: Any, answer: str, timeout_s: float = 60) -> tuple[str, str, str]:
    """Confirm an action and wait for its new answer: (question, answer text, answer class)."""
    shown = page.locator(answer).inner_text()
    question = confirm(page, button)
    text, cls = answer_of(page, answer, timeout_s, before=shown)
    return question, text, cls


def assert_clean(watch: Any) -> None:
    assert watch.outside == [], f"requests left 127.0.0.1: {watch.outside}"
    assert watch.page_errors == [], f"page errors: {watch.page_errors}"
    assert watch.console_errors == [], f"console errors: {watch.console_errors}"
    assert any(url.endswith("/api/ws") for url in watch.requests), "the page never opened the WebSocket"
    # the token travels in headers and the WebSocket's first message, never in an API URL (URLs are logged)
    assert not [url for url in watch.requests if "/api/" in url and "token=" in url], watch.requests


def open_dashboard(page: Any, system: Any) -> None:
    page.goto(f"{system.url}/?token={system.token}", wait_until="domcontentloaded")
    page.wait_for_function("window.groundstation && window.groundstation.map", timeout=15000)
    # The token is kept for the tab and removed from the address bar.
    assert "token=" not in page.url
    assert page.evaluate("sessionStorage.getItem('groundstation.token')") == system.token
    page.wait_for_function("document.querySelector('#live-status').textContent.includes('connected')",
                           timeout=15000)


def vehicle_positions(page: Any) -> dict[str, tuple[float, float]]:
    return {vid: (p["lat"], p["lng"]) for vid, p in summary(page)["vehicle_positions"].items()}


def test_dashboard_shows_the_operation_offline_with_no_console_errors(demo_running: Any, watched_page: Any,
                                                                     artifacts: Path) -> None:
    page, watch = watched_page
    system = demo_running
    open_dashboard(page, system)

    drawn = wait_for(page, lambda: (s := summary(page))["slick"] and s["spray_leg"] and s["uav_path"]
                     and s["asv_path"] and s["asv_waypoint"] and len(s["vehicle_positions"]) == 2 and s,
                     60, "the slick, both plans and both vehicles on the map")
    # Offline by default: no tile layer, the sea with a metric grid and a scale bar instead.
    assert drawn["tiles"] is False and drawn["grid_step_m"] > 0
    assert page.locator(".leaflet-control-scale-line").first.is_visible()
    assert page.locator(".leaflet-tile").count() == 0
    # ASV waypoint numbers are on the map as labels 1..N (or 0..N-1).
    labels = page.locator(".wp-label").all_inner_texts()
    assert len(labels) >= 3 and all(t.isdigit() for t in labels)

    # Both vehicles move: their icons change position and their tracks grow.
    first = vehicle_positions(page)
    wait_for(page, lambda: all(vehicle_positions(page)[v] != first[v] for v in first), 60, "both vehicles moving")
    tracks = summary(page)["vehicle_positions"]
    assert all(t["track_points"] >= 2 for t in tracks.values())
    # The panels show both vehicles' state and the missions' progress.
    for vid in first:
        card = page.locator(f'.vehicle-card[data-vehicle="{vid}"]')
        assert card.locator('[data-field="link"]').inner_text().startswith("link connected")
        assert card.locator('[data-field="mode"]').inner_text() not in ("", "–")
    assert page.locator("#missions .mission .bar").count() >= 2
    assert page.locator("#events li").count() >= 1

    page.wait_for_timeout(1500)  # let the sprayed area and the camera catch up for the picture
    page.screenshot(path=str(artifacts / "dashboard-demo.png"))
    assert_clean(watch)


def _state(system: Any, vehicle_id: str) -> dict[str, Any]:
    return system.get(f"/api/vehicles/{vehicle_id}")  # type: ignore[no-any-return]


def test_plan_approve_upload_start_through_the_ui_moves_the_vehicles(manual_system: Any, watched_page: Any,
                                                                     artifacts: Path, tmp_path: Path) -> None:
    page, watch = watched_page
    system = manual_system
    open_dashboard(page, system)
    wait_for(page, lambda: len(summary(page)["vehicle_positions"]) == 2, 60, "both vehicles on the map")
    before = {vid: _state(system, vid) for vid in system.vehicle_ids}
    assert not any(s["armed"] for s in before.values())

    # Upload a slick file through the form.
    page.set_input_files("#spill-file", str(system.slick_file))
    question, text, cls = act(page, page.get_by_role("button", name="Upload slick"), "#slick-answer")
    assert system.slick_file.name in question
    assert "answer-ok" in cls, text
    spill_id = int(re.search(r"slick #(\d+)", text).group(1))  # type: ignore[union-attr]
    assert system.get(f"/api/spills/{spill_id}")["id"] == spill_id
    wait_for(page, lambda: summary(page)["slick"], 20, "the uploaded slick on the map")

    # Plan with the form: swath by spray height and nozzle angle, the ASV's offset and spacing.
    page.fill('input[name="spray_height_m"]', "12")
    page.fill('input[name="nozzle_half_angle_deg"]', "30")
    assert page.input_value('input[name="swath_width_m"]') == "9.80"  # sqrt(2) * 12 * tan(30 deg)
    page.fill('input[name="border_offset_m"]', "12")
    page.fill('input[name="asv_spacing_m"]', "35")
    question, text, cls = act(page, page.locator("#plan-button"), "#plan-answer", 120)
    assert f"slick #{spill_id}" in question and "offset 12 m" in question
    assert "answer-ok" in cls, text
    plan_id = int(re.search(r"plan #(\d+) draft", text).group(1))  # type: ignore[union-attr]
    plan = system.get(f"/api/plans/{plan_id}")
    assert plan["status"] == "draft" and plan["params"]["spray_height_m"] == 12
    assert plan["params"]["asv_spacing_m"] == 35 and plan["params"]["border_offset_m"] == 12
    wait_for(page, lambda: (s := summary(page))["spray_leg"] and s["asv_path"], 20, "the new plan on the map")
    report = page.locator("#plan-report").inner_text()
    assert report.startswith(f"Plan #{plan_id} (draft): uav1 ") and "asv1 " in report, report
    downloads = page.locator("#downloads a")
    assert {a.get_attribute("data-format") for a in downloads.all()} >= {"plan", "waypoints", "geojson", "kml"}
    # The files download: the UAV's QGroundControl .plan, the ASV's WPL 110 and the GeoJSON.
    for name, check in (("uav1 .plan", lambda t: json.loads(t)["fileType"] == "Plan"),
                        ("asv1 .waypoints", lambda t: t.startswith("QGC WPL 110")),
                        ("GeoJSON", lambda t: json.loads(t)["type"] == "FeatureCollection")):
        with page.expect_download() as download:
            page.get_by_role("link", name=name, exact=True).click()
        text = Path(download.value.path()).read_text()
        assert check(text), (name, text[:200])

    # Approve with the keyboard: focus the button, Enter opens the dialog, Enter confirms.
    shown = page.locator("#plan-answer").inner_text()
    page.locator("#approve-button").focus()
    page.keyboard.press("Enter")
    page.locator("#confirm-dialog").wait_for(state="visible")
    page.keyboard.press("Enter")
    text, cls = answer_of(page, "#plan-answer", before=shown)
    assert text == f"plan #{plan_id} approved", text
    assert system.get(f"/api/plans/{plan_id}")["status"] == "approved"

    for vid in system.vehicle_ids:
        card = page.locator(f'.vehicle-card[data-vehicle="{vid}"]')
        question, text, cls = act(page, card.locator('[data-command="upload"]'),
                                  f'.vehicle-card[data-vehicle="{vid}"] [data-field="answer"]', 120)
        assert f"plan #{plan_id}" in question and vid in question
        assert "answer-ok" in cls and text.startswith("upload:"), text
    for vid in system.vehicle_ids:
        assert _state(system, vid)["mission_count"] > 0
    for vid in system.vehicle_ids:
        card = page.locator(f'.vehicle-card[data-vehicle="{vid}"]')
        _, text, cls = act(page, card.locator('[data-command="start"]'),
                           f'.vehicle-card[data-vehicle="{vid}"] [data-field="answer"]', 60)
        assert "answer-ok" in cls and text.startswith("start:"), text

    # Read back over the API: both armed and in their mission modes, missions running.
    after = wait_for(page, lambda: (s := {vid: _state(system, vid) for vid in system.vehicle_ids})
                     and all(v["armed"] for v in s.values()) and s, 30, "both vehicles armed")
    for vid, s in after.items():
        assert s["mode"] != before[vid]["mode"], (vid, s["mode"])
    missions = [m for m in system.get("/api/missions") if m["plan_id"] == plan_id]
    running = {m["vehicle_id"] for m in missions if m["status"] == "running"}
    assert running == set(system.vehicle_ids), missions  # the UAV's first sortie and the ASV's loop

    # ... and the page shows them armed and moving.
    first = vehicle_positions(page)
    wait_for(page, lambda: all(vehicle_positions(page)[v] != first[v] for v in first), 60, "both vehicles moving")
    for vid in system.vehicle_ids:
        armed = page.locator(f'.vehicle-card[data-vehicle="{vid}"] [data-field="armed"]')
        wait_for(page, lambda: armed.inner_text() == "ARMED", 10, f"{vid} shown ARMED")
    page.screenshot(path=str(artifacts / "dashboard-started.png"))

    # Pause the UAV and send the ASV home, from their cards; the API reads the new modes back.
    modes = {vid: _state(system, vid)["mode"] for vid in system.vehicle_ids}
    for vid, command in (("uav1", "pause"), ("asv1", "rtl")):
        _, text, cls = act(page, page.locator(f'.vehicle-card[data-vehicle="{vid}"] [data-command="{command}"]'),
                           f'.vehicle-card[data-vehicle="{vid}"] [data-field="answer"]', 60)
        assert "answer-ok" in cls and text.startswith(f"{command}:"), text
    wait_for(page, lambda: all(_state(system, vid)["mode"] != modes[vid] for vid in system.vehicle_ids), 20,
             "both vehicles out of their mission modes")
    assert "RTL" in _state(system, "asv1")["mode"] or "RETURN" in _state(system, "asv1")["mode"]
    assert_clean(watch)


def test_an_upload_the_vehicle_refuses_shows_its_reason(manual_system: Any, watched_page: Any,
                                                        artifacts: Path) -> None:
    page, watch = watched_page
    system = manual_system
    plan_id = system.approved_plan()
    open_dashboard(page, system)
    wait_for(page, lambda: page.locator(f'#plan-select option[value="{plan_id}"]').count(), 20, "the plan listed")
    page.select_option("#plan-select", str(plan_id))

    card = page.locator('.vehicle-card[data-vehicle="asv1"]')
    # Cancel in the confirmation sends nothing.
    card.locator('[data-command="upload"]').click()
    page.locator("#confirm-cancel").click()
    wait_for(page, lambda: card.locator('[data-field="answer"]').inner_text() == "cancelled", 5, "cancelled")
    page.wait_for_timeout(1000)
    assert _state(system, "asv1")["mission_count"] == 0

    reason = system.refuse_uploads("asv1")
    _, text, cls = act(page, card.locator('[data-command="upload"]'),
                       '.vehicle-card[data-vehicle="asv1"] [data-field="answer"]', 120)
    assert "answer-error" in cls, text
    assert reason in text, f"the vehicle's reason {reason!r} is not in the answer {text!r}"
    # The same reason is in the event log, and the vehicle holds no mission.
    wait_for(page, lambda: any(reason in t for t in page.locator("#events li").all_inner_texts()), 10,
             "the refusal in the event log")
    assert _state(system, "asv1")["mission_count"] == 0
    card.screenshot(path=str(artifacts / "dashboard-refused.png"))
    # A refused upload is an error answer the page handles: the only console noise allowed
    # would be the browser's own line for the failed request, which we do not accept either.
    watch.console_errors = [e for e in watch.console_errors if "status of 502" not in e]
    assert_clean(watch)


def test_a_tile_url_is_the_only_thing_that_leaves_loopback_and_the_page_works_by_keyboard(
        manual_system: Any, watched_page: Any) -> None:
    """The offline guard itself: with a tile URL the page asks that host (blocked here) and nothing
    else; emptying it goes back offline; then the page by keyboard alone."""
    page, watch = watched_page
    page.goto(f"{manual_system.url}/?tiles=http://tiles.invalid/{{z}}/{{x}}/{{y}}.png", wait_until="domcontentloaded")
    try:
        page.wait_for_function("window.groundstation && window.groundstation.map.summary().tiles", timeout=15000)
        # No token in this tab: the page asks for it; Esc leaves it read-only (polling, no WebSocket).
        page.locator("#token-dialog").wait_for(state="visible", timeout=5000)
        page.keyboard.press("Escape")
        page.locator("#token-dialog").wait_for(state="hidden", timeout=5000)
        assert "no token" in page.locator("#live-status").inner_text()
        wait_for(page, lambda: watch.outside, 15, "a tile request")
        assert all(url.startswith("http://tiles.invalid/") for url in watch.outside), watch.outside
        assert "tiles=" not in page.url
        # Emptying the URL under "Map tiles" goes back offline, and stays so after a reload.
        page.locator("#tiles-settings summary").click()
        page.fill("#tiles-url", "")
        page.locator("#tiles-form button").click()
        assert summary(page)["tiles"] is False
        page.reload(wait_until="domcontentloaded")
        page.wait_for_function("window.groundstation && window.groundstation.map", timeout=15000)
        assert summary(page)["tiles"] is False
        # Keyboard only: Esc the token dialog, Tab to "Skip to actions", Enter, Tab: the first action.
        page.locator("#token-dialog").wait_for(state="visible", timeout=5000)
        page.keyboard.press("Escape")
        page.keyboard.press("Tab")
        assert page.evaluate("document.activeElement.textContent") == "Skip to actions"
        page.keyboard.press("Enter")
        page.keyboard.press("Tab")
        assert page.evaluate("document.activeElement.id") == "detect-button"
        page.keyboard.press("Enter")
        page.locator("#confirm-dialog").wait_for(state="visible", timeout=5000)
        assert page.evaluate("document.activeElement.id") == "confirm-ok"
        page.keyboard.press("Escape")
        page.locator("#confirm-dialog").wait_for(state="hidden", timeout=5000)
        wait_for(page, lambda: page.locator("#slick-answer").inner_text() == "cancelled", 5, "cancelled")
    finally:
        page.evaluate("localStorage.clear()")


def _u_shape_ring() -> list[list[float]]:
    data = json.loads((ROOT / "missions" / "u-shape.geojson").read_text())
    return data["features"][0]["geometry"]["coordinates"][0]  # type: ignore[no-any-return]


def write_kml(path: Path, ring: list[list[float]]) -> Path:
    coords = " ".join(f"{lon},{lat},0" for lon, lat in ring)
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?><kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
        f"<Placemark><name>u-shape</name><Polygon><outerBoundaryIs><LinearRing><coordinates>{coords}"
        "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></Document></kml>")
    return path


def write_zipped_shapefile(path: Path, ring: list[list[float]]) -> Path:
    import zipfile

    import shapefile  # pyshp

    base = path.with_suffix("")
    with shapefile.Writer(str(base), shapeType=shapefile.POLYGON) as w:
        w.field("name", "C")
        w.poly([list(reversed(ring))])  # shapefile outer rings run clockwise
        w.record("u-shape")
    base.with_suffix(".prj").write_text(
        'GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,298.257223563]],'
        'PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]]')
    with zipfile.ZipFile(path, "w") as z:
        for ext in (".shp", ".shx", ".dbf", ".prj"):
            z.write(base.with_suffix(ext), base.with_suffix(ext).name)
    return path


def test_slick_files_in_kml_and_zipped_shapefile_upload_through_the_form(manual_system: Any, watched_page: Any,
                                                                        tmp_path: Path) -> None:
    ring = _u_shape_ring()
    files = (write_kml(tmp_path / "u-shape.kml", ring), write_zipped_shapefile(tmp_path / "u-shape.zip", ring))
    page, watch = watched_page
    open_dashboard(page, manual_system)
    ids = []
    for path in files:
        page.set_input_files("#spill-file", str(path))
        _, text, cls = act(page, page.get_by_role("button", name="Upload slick"), "#slick-answer")
        assert "answer-ok" in cls and f"from {path.name}" in text, text
        ids.append(int(re.search(r"slick #(\d+)", text).group(1)))  # type: ignore[union-attr]
    stored = {s["id"]: s for s in manual_system.get("/api/spills")}
    assert set(ids) <= set(stored)
    areas = [stored[i]["area_m2"] for i in ids]
    assert abs(areas[0] - areas[1]) < 0.01 * areas[0], areas  # the same U read from both formats
    wait_for(page, lambda: all(page.locator(f'#spill-select option[value="{i}"]').count() for i in ids), 10,
             "both slicks in the list")
    # A file the service cannot read is refused with its reason, shown under the form.
    junk = tmp_path / "not-a-slick.geojson"
    junk.write_text("{ this is not json")
    page.set_input_files("#spill-file", str(junk))
    _, text, cls = act(page, page.get_by_role("button", name="Upload slick"), "#slick-answer")
    assert "answer-error" in cls and text.startswith("error 4"), text
    watch.console_errors = [e for e in watch.console_errors if "status of 400" not in e and "status of 422" not in e]
    assert_clean(watch)


def test_the_token_is_asked_for_sent_and_asked_again_when_refused(manual_system: Any, watched_page: Any) -> None:
    page, watch = watched_page
    page.goto(f"{manual_system.url}/", wait_until="domcontentloaded")
    dialog = page.locator("#token-dialog")
    dialog.wait_for(state="visible", timeout=10000)
    page.fill("#token-input", "not-the-token")
    page.locator("#token-ok").click()
    # A wrong token: the WebSocket is refused and the first command comes back 401/403 with
    # the service's sentence, and the page asks for the token again.
    card = page.locator('.vehicle-card[data-vehicle="uav1"]')
    wait_for(page, lambda: card.count(), 20, "the UAV's card")
    _, text, cls = act(page, card.locator('[data-command="pause"]'),
                       '.vehicle-card[data-vehicle="uav1"] [data-field="answer"]')
    assert "answer-error" in cls and text.startswith("refused:"), text
    dialog.wait_for(state="visible", timeout=5000)
    page.fill("#token-input", manual_system.token)
    page.keyboard.press("Enter")
    dialog.wait_for(state="hidden", timeout=5000)
    page.wait_for_function("document.querySelector('#live-status').textContent.includes('connected')",
                           timeout=15000)
    assert page.evaluate("sessionStorage.getItem('groundstation.token')") == manual_system.token
    # The right token is sent as Bearer: the vehicle's own answer comes back this time.
    _, text, _ = act(page, card.locator('[data-command="pause"]'),
                     '.vehicle-card[data-vehicle="uav1"] [data-field="answer"]')
    assert not text.startswith("refused:"), text
    # The browser's own lines for the refused requests (403 WebSocket, 401/403 fetch) are expected, and so is
    # the 409 of the authorised pause: the UAV flies no mission, so the service refuses it before asking it.
    watch.console_errors = [e for e in watch.console_errors
                            if not re.search(r"status of 40[139]|Unexpected response code: 403", e)]
    assert watch.outside == [] and watch.page_errors == [] and watch.console_errors == [], watch
