"""The dashboard in the middle of the real demo: ``python -m groundstation.demo`` (the
service in auto mode, the mock UAV and ASV, the mock camera stream) in its own process.

The page must show, with no console error and no request leaving 127.0.0.1: the slick, both
plans, both routes as moved with the drift, both vehicles moving with their tracks, the camera frame with the detection overlay and
its footprint, and the sprayed area growing. The screenshot is the README's picture
(``GROUNDSTATION_DOCS_IMG=1`` also writes it to docs/img/dashboard.png).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytestmark = [pytest.mark.browser, pytest.mark.e2e, pytest.mark.timeout(600)]

ROOT = Path(__file__).resolve().parents[2]
ANNOUNCE = re.compile(r"demo: service on (http://127\.0\.0\.1:\d+) \(token (\S+)\)")


class DemoProcess:
    def __init__(self, data_dir: Path) -> None:
        self.lines: list[str] = []
        self.url = ""
        self.token = ""
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "groundstation.demo", "--no-browser", "--port", "0",
             "--speed", "8", "--timeout", "900", "--data-dir", str(data_dir)],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.announced = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line.rstrip())
            if (m := ANNOUNCE.search(line)) and not self.announced.is_set():
                self.url, self.token = m.group(1), m.group(2)
                self.announced.set()

    def wait_announced(self, timeout_s: float) -> None:
        if not self.announced.wait(timeout_s):
            tail = "\n".join(self.lines[-30:])
            raise AssertionError(f"the demo did not announce its URL in {timeout_s} s:\n{tail}")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DemoProcess]:
    process = DemoProcess(tmp_path_factory.mktemp("demo") / "data")
    try:
        process.wait_announced(120)
        yield process
    finally:
        process.stop()


def _summary(page: Any) -> dict[str, Any]:
    return page.evaluate("window.groundstation.map.summary()")  # type: ignore[no-any-return]


def _wait(page: Any, predicate: Any, timeout_s: float, what: str, demo: DemoProcess) -> Any:
    deadline = time.monotonic() + timeout_s
    value = None
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        if demo.proc.poll() is not None:
            break
        page.wait_for_timeout(500)
    tail = "\n".join(demo.lines[-15:])
    raise AssertionError(f"waited {timeout_s} s for {what}; last {value!r}; demo log:\n{tail}")


def test_the_dashboard_in_the_middle_of_the_demo(demo: DemoProcess, watched_page: Any, artifacts: Path) -> None:
    page, watch = watched_page
    page.goto(f"{demo.url}/?token={demo.token}", wait_until="domcontentloaded")
    page.wait_for_function("window.groundstation && window.groundstation.map", timeout=15000)
    page.wait_for_function("document.querySelector('#live-status').textContent.includes('connected')",
                           timeout=15000)

    # The camera: the MJPEG stream with the detection overlay, and its footprint on the map.
    _wait(page, lambda: page.locator("#camera-img").is_visible(), 90, "a camera frame", demo)
    _wait(page, lambda: _summary(page)["footprint"] > 0, 60, "the camera footprint", demo)
    # The pipeline climbs, maps, plans and (auto) approves, uploads and starts both vehicles.
    drawn = _wait(page, lambda: (s := _summary(page))["slick"] and s["spray_leg"] and s["uav_path"]
                  and s["asv_path"] and s["asv_waypoint"] and s, 240, "the slick and both plans", demo)
    assert drawn["tiles"] is False and drawn["grid_step_m"] > 0
    _wait(page, lambda: page.locator('#missions .mission[data-status="running"]').count() >= 2, 120,
          "both missions running", demo)
    # The slick drifts (0.1 m/s): both routes went up moved onto it, and the map draws them as uploaded.
    _wait(page, lambda: _summary(page)["moved_route"] >= 2, 30, "both routes moved with the drift", demo)
    _wait(page, lambda: _summary(page)["predicted_slick"] >= 1, 30, "the slick where it has drifted to", demo)
    first = {v: (p["lat"], p["lng"]) for v, p in _summary(page)["vehicle_positions"].items()}
    assert set(first) == {"uav1", "asv1"}
    _wait(page, lambda: all((p["lat"], p["lng"]) != first[v]
                            for v, p in _summary(page)["vehicle_positions"].items()), 60, "both moving", demo)
    # The sprayed area grows while the vehicles spray.
    # (The ASV sprays once on its loop, after its transit: allow for a loaded machine.)
    sprayed = _wait(page, lambda: _summary(page)["sprayed"], 240, "a sprayed area", demo)
    _wait(page, lambda: _summary(page)["sprayed"] > sprayed, 90, "the sprayed area growing", demo)

    page.wait_for_timeout(4000)
    docs = os.environ.get("GROUNDSTATION_DOCS_IMG") == "1"
    if docs:  # the README's picture: well into the work (half the ASV's loop done)
        bar = page.locator('#missions .mission[data-vehicle="asv1"] .bar')
        _wait(page, lambda: int(bar.first.get_attribute("aria-valuenow") or 0) >= 50, 120, "half the loop", demo)
    shot = artifacts / "dashboard-demo-live.png"
    page.screenshot(path=str(shot))
    if docs:
        shutil.copyfile(shot, ROOT / "docs" / "img" / "dashboard.png")

    # Detect: the latest fused detection becomes a new spill, the answer says which.
    page.locator("#detect-button").click()
    page.locator("#confirm-ok").click()
    _wait(page, lambda: "detected slick #" in page.locator("#slick-answer").inner_text(), 30, "the detection", demo)
    assert "answer-ok" in (page.locator("#slick-answer").get_attribute("class") or "")

    assert watch.outside == [], f"requests left 127.0.0.1: {watch.outside}"
    assert watch.page_errors == [], watch.page_errors
    assert watch.console_errors == [], watch.console_errors
