"""The dashboard with a team (issue #13): two mock PX4 UAVs and two mock ArduPilot ASVs behind the real service,
in real headless Chromium. Every vehicle has its card, its marker and its planned route on the map, each in a
colour of its own; the plan panel shows the team's capacity (time to treat, hectares a day) from the plan."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from dashboard_system import MockSystem, _started, write_slick
from support import free_udp_port
from test_dashboard import act, assert_clean, open_dashboard, summary, wait_for

from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame
from groundstation.model import GeoPoint

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]

SCENARIO = Path(__file__).resolve().parents[2] / "missions" / "thesis-blob.geojson"
TEAM = ("uav1", "uav2", "asv1", "asv2")
#: Where each mock starts (degrees from Leixoes' origin): south of the blob, spread apart.
HOMES = {"uav1": (-0.0012, -0.0010), "uav2": (-0.0012, 0.0010), "asv1": (-0.0014, -0.0004),
         "asv2": (-0.0014, 0.0004)}


class TeamSystem(MockSystem):
    """The real service with uav1, uav2 (MockPX4) and asv1, asv2 (MockASV), each on its own UDP port."""

    vehicle_ids = TEAM

    async def _start(self) -> None:
        from groundstation.links.asv import AsvLink, AsvLinkConfig
        from groundstation.links.px4 import Px4Link
        from groundstation.service.app import build_services, create_app
        from groundstation.service.config import config_from_mapping
        from groundstation.service.server import running
        from groundstation.sim.asv import MockASV
        from groundstation.sim.px4 import MockPX4, Px4Config
        from groundstation.sim.world import SimClock, World

        stack = contextlib.AsyncExitStack()
        self._stack = stack
        world = World(frame=LocalFrame(LEIXOES_LAT, LEIXOES_LON), clock=SimClock(4.0))
        self.mocks: dict[str, Any] = {}
        links: dict[str, Any] = {}
        vehicles = []
        for vid in TEAM:
            port = free_udp_port()
            home = GeoPoint(LEIXOES_LAT + HOMES[vid][0], LEIXOES_LON + HOMES[vid][1], 0.0)
            if vid.startswith("uav"):
                mock: Any = MockPX4(world=world, config=replace(Px4Config(), vehicle_id=vid, home=home,
                                                                target=("127.0.0.1", port)))
                links[vid] = Px4Link(vid, f"udpin://127.0.0.1:{port}")
                vehicles.append({"vehicle_id": vid, "kind": "uav", "url": f"udpin://127.0.0.1:{port}"})
            else:
                mock = MockASV(target=("127.0.0.1", port), home=home, world=world)
                links[vid] = AsvLink(vid, AsvLinkConfig(listen=("127.0.0.1", port)))
                vehicles.append({"vehicle_id": vid, "kind": "asv", "url": f"udpin:127.0.0.1:{port}"})
            self.mocks[vid] = await stack.enter_async_context(_started(mock))
        self.uav, self.asv = self.mocks["uav1"], self.mocks["asv1"]
        config = config_from_mapping({"data_dir": str(self.data_dir), "token": self.token, "auto": False,
                                      "vehicles": vehicles})
        services = build_services(config, link_factory=lambda v: links[v.vehicle_id], env={})
        server = await stack.enter_async_context(running(create_app(services)))
        self.url = server.url
        await self._until_connected()


@pytest.fixture
def team_system(tmp_path: Path) -> Iterator[TeamSystem]:
    with TeamSystem(tmp_path / "data", write_slick(tmp_path / "thesis-blob.geojson", SCENARIO)) as system:
        yield system


def test_the_dashboard_shows_every_vehicle_of_a_team_and_the_plans_capacity(
        team_system: TeamSystem, watched_page: Any, artifacts: Path) -> None:
    page, watch = watched_page
    system = team_system
    open_dashboard(page, system)

    # four cards (UAVs first), four markers, a colour each
    cards = page.locator(".vehicle-card")
    wait_for(page, lambda: cards.count() == 4, 30, "four vehicle cards")
    assert [c.get_attribute("data-vehicle") for c in cards.all()] == list(TEAM)
    card_colours = {c.get_attribute("data-vehicle"): c.get_attribute("data-colour") for c in cards.all()}
    assert len(set(card_colours.values())) == 4, card_colours
    for vid in TEAM:
        link = page.locator(f'.vehicle-card[data-vehicle="{vid}"] [data-field="link"]')
        wait_for(page, lambda: "connected" in link.inner_text(), 30, f"{vid} connected on its card")
    wait_for(page, lambda: set(summary(page)["vehicle_positions"]) == set(TEAM), 60, "four vehicles on the map")
    for vid, colour in card_colours.items():     # each marker drawn in its card's colour
        assert page.locator(f'.vehicle-icon:has(.vehicle-tag:text-is("{vid}")) g[fill="{colour}"]').count() == 1, vid

    # plan through the form, with a working day of 8 h
    page.set_input_files("#spill-file", str(system.slick_file))
    _, text, cls = act(page, page.get_by_role("button", name="Upload slick"), "#slick-answer")
    assert "answer-ok" in cls, text
    wait_for(page, lambda: summary(page)["slick"], 20, "the slick on the map")
    page.fill('input[name="operating_hours_per_day"]', "8")
    _, text, cls = act(page, page.locator("#plan-button"), "#plan-answer", 180)
    assert "answer-ok" in cls, text
    plan_id = int(re.search(r"plan #(\d+) draft", text).group(1))  # type: ignore[union-attr]
    plan = system.get(f"/api/plans/{plan_id}")
    assert {m["vehicle_id"] for m in plan["missions"]} == set(TEAM)

    # each vehicle's route on the map, in its own colour, drawn as SVG paths of that colour
    routes = wait_for(page, lambda: (r := summary(page)["routes"]) and set(r) == set(TEAM) and r, 20,
                      "four vehicles' routes on the map")
    assert all(r["features"] >= 1 for r in routes.values()), routes
    assert {r["layer"] for vid, r in routes.items()} == {"uav_path", "asv_path"}
    assert len({r["colour"] for r in routes.values()}) == 4, routes
    for vid, route in routes.items():
        assert page.locator(f'#map path[stroke="{route["colour"]}"]').count() >= 1, (vid, route)

    # the plan panel says the team's capacity, as the service computed it
    capacity = plan["report"]["capacity"]
    assert capacity["operating_hours_per_day"] == 8
    line = page.locator("#plan-capacity").inner_text()
    assert "time to treat" in line and "ha a day" in line, line
    assert f"time to treat {capacity['time_to_treat_h']:.2f} h" in line, (line, capacity)
    assert f"{capacity['hectares_per_day']:.1f} ha a day" in line and "8 h day" in line, (line, capacity)
    assert "(4 vehicles)" in line and f"{capacity['sorties']} sorties" in line, line

    # approve and upload to every vehicle through its card: each card then shows its own mission's size
    system.post(f"/api/plans/{plan_id}/approve", {})
    for vid in TEAM:
        card = f'.vehicle-card[data-vehicle="{vid}"]'
        _, text, cls = act(page, page.locator(f'{card} [data-command="upload"]'), f"{card} [data-field=answer]", 120)
        assert "answer-ok" in cls and text.startswith("upload:"), text
    rows = {m["vehicle_id"]: m for m in system.get("/api/missions")
            if m["plan_id"] == plan_id and m["status"] == "uploaded"}
    assert set(rows) == set(TEAM), rows
    for vid in TEAM:
        shown = page.locator(f'.vehicle-card[data-vehicle="{vid}"] [data-field="mission"]')
        wait_for(page, lambda: shown.inner_text().endswith(f"/ {rows[vid]['count']}"), 30, f"{vid}'s mission size")
    # the mission progress lists the plan's mission of each vehicle as uploaded
    progress = page.locator('#missions .mission[data-status="uploaded"]')
    wait_for(page, lambda: {r.get_attribute("data-vehicle") for r in progress.all()} == set(TEAM), 30,
             "each vehicle's mission in the progress panel")
    page.screenshot(path=str(artifacts / "dashboard-team.png"))
    assert_clean(watch)
