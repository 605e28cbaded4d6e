"""The operation on the dashboard (issue #14), against the real demo process (the service with its
operation pipeline in auto mode, the mock UAV and ASV, the mock camera stream).

Opened after the operation completed, the page shows its state and its mission report (read from
GET /api/operation: also without a token, so without the WebSocket) and the sprayed area on the
map, and again after a reload; the Survey action sends the UAV and the survey shows as its mission.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from test_dashboard import ROOT, wait_for
from test_demo import DemoProcess

pytestmark = [pytest.mark.browser, pytest.mark.e2e, pytest.mark.timeout(900)]

ARTIFACTS = ROOT / "out" / "test-artifacts"


@pytest.fixture(scope="module")
def finished_demo(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DemoProcess]:
    """The demo, once its operation has completed (the service keeps running after it)."""
    process = DemoProcess(tmp_path_factory.mktemp("demo") / "data")
    try:
        process.wait_announced(180)
        deadline = time.monotonic() + 720
        state = None
        with httpx.Client(base_url=process.url, timeout=30) as client:
            while time.monotonic() < deadline and process.proc.poll() is None:
                state = client.get("/api/operation").json()["state"]
                if state in ("completed", "failed"):
                    break
                time.sleep(1.0)    # no page is open yet: nothing waits on this thread
        tail = "\n".join(process.lines[-20:])
        assert state == "completed", f"the demo's operation did not complete (last state {state!r}):\n{tail}"
        yield process
    finally:
        process.stop()


def _shot(page: Any, tmp_path: Path, name: str) -> None:
    shot = tmp_path / name
    page.screenshot(path=str(shot))
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shutil.copy(shot, ARTIFACTS / name)


def _shows_the_completed_operation(page: Any, what: str) -> None:
    pill = page.locator("#operation-status")
    wait_for(page, lambda: pill.is_visible() and pill.get_attribute("data-state") == "completed", 60,
             f"the completed operation in the top bar ({what})")
    assert "completed" in pill.inner_text()
    card = page.locator("#operation-report")
    wait_for(page, lambda: card.is_visible() and card.get_attribute("data-final") == "true", 60,
             f"the mission report card ({what})")
    text = card.inner_text()
    for needed in ("Mission report", "uav1 coverage", "asv1 clearance", "Product", "Completed at", "Missions took",
                   "uav1 mission", "asv1 mission"):
        assert needed in text, f"{what}: {needed!r} missing from the report card:\n{text}"
    assert "completed" in page.locator("#operation-line").inner_text()
    # the sprayed area, from the vehicles' stored tracks
    wait_for(page, lambda: page.evaluate("window.groundstation.map.summary().sprayed") > 0, 60,
             f"the sprayed area on the map ({what})")


def test_opened_and_reloaded_after_the_operation_the_page_shows_it_completed_with_its_report(
        finished_demo: DemoProcess, watched_page: Any, tmp_path: Path) -> None:
    page, watch = watched_page
    api = httpx.get(f"{finished_demo.url}/api/operation", timeout=30).json()
    assert api["report"]["final"] is True and api["report"]["planned"]["uav"], api["report"]
    # read-only (no token, so no WebSocket): the state can only come from GET /api/operation
    page.goto(finished_demo.url + "/")
    page.locator("#token-dialog").wait_for(state="visible", timeout=30_000)
    page.locator("#token-cancel").click()
    _shows_the_completed_operation(page, "read-only")
    assert "no token" in page.locator("#live-status").inner_text()
    # with the token, and after a reload
    page.goto(f"{finished_demo.url}/?token={finished_demo.token}")
    _shows_the_completed_operation(page, "with the token")
    page.reload()
    _shows_the_completed_operation(page, "after a reload")
    _shot(page, tmp_path, "dashboard-after-the-operation.png")
    assert watch.outside == [] and watch.page_errors == [] and watch.console_errors == [], watch


def test_the_survey_action_sends_the_uav_and_shows_the_survey_as_its_mission(
        finished_demo: DemoProcess, watched_page: Any, tmp_path: Path) -> None:
    page, watch = watched_page
    target = httpx.get(f"{finished_demo.url}/api/operation", timeout=30).json()["target"]
    page.goto(f"{finished_demo.url}/?token={finished_demo.token}")
    page.locator("#survey-form").wait_for(state="visible", timeout=60_000)
    page.fill("#survey-lat", f"{target[0]:.6f}")
    page.fill("#survey-lon", f"{target[1]:.6f}")
    page.locator("#survey-button").click()
    dialog = page.locator("#confirm-dialog")
    dialog.wait_for(state="visible", timeout=10_000)
    question = page.locator("#confirm-text").inner_text()
    assert "survey" in question and f"{target[0]:.5f}" in question, question
    page.locator("#confirm-ok").click()
    answer = page.locator("#survey-answer")
    wait_for(page, lambda: answer.inner_text() not in ("", "sending…"), 120, "the survey's answer")
    assert "survey sent" in answer.inner_text() and "answer-ok" in (answer.get_attribute("class") or ""), \
        answer.inner_text()
    # the service's own view, then the page's: the UAV flies the survey, shown as its mission
    wait_for(page, lambda: httpx.get(f"{finished_demo.url}/api/operation", timeout=30).json()["state"]
             in ("surveying", "mapping"), 60, "the operation surveying")
    row = page.locator('#missions .mission-survey[data-vehicle="uav1"]')
    wait_for(page, lambda: row.count() == 1, 60, "the survey mission row")
    assert "survey" in row.inner_text()
    assert "No mission uploaded" not in page.locator("#missions").inner_text()
    wait_for(page, lambda: page.locator("#operation-status").get_attribute("data-state") in ("surveying", "mapping"),
             60, "the top bar saying the operation surveys")
    wait_for(page, lambda: page.evaluate("window.groundstation.map.summary().survey") == 1, 60,
             "the surveyed position on the map")
    _shot(page, tmp_path, "dashboard-surveying.png")
    assert watch.outside == [] and watch.page_errors == [] and watch.console_errors == [], watch


def test_a_held_operation_shows_its_reason_in_the_top_bar(finished_demo: DemoProcess, watched_page: Any) -> None:
    """The pill's text for a held operation, from the dashboard's own module in the real browser."""
    page, _ = watched_page
    page.goto(f"{finished_demo.url}/?token={finished_demo.token}")
    page.locator("#operation-status").wait_for(state="visible", timeout=60_000)
    shown = page.evaluate("""async () => {
        const m = await import('/src/operation.js');
        const pill = document.createElement('span');
        const held = 'mission 7 (uav1) was uploaded but not started';
        m.renderOperationPill(pill, {state: 'running', plan_id: 3, held});
        return [pill.hidden, pill.textContent, pill.className];
    }""")
    assert shown[0] is False
    assert shown[1] == "operation: running (plan #3) - held: mission 7 (uav1) was uploaded but not started"
    assert "pill-warn" in shown[2]
