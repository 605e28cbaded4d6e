"""The planner's missions flown by the mock PX4 through Px4Link (MAVSDK 4) on real loopback UDP: coverage-target
turns and a drifting slick (split from test_px4.py, which keeps the link's protocol tests)."""

from __future__ import annotations

import asyncio
import math
from dataclasses import replace

import numpy as np
import pytest
import shapely

from test_px4 import HOME, vehicle_and_link
from groundstation.model import STORK_I, GeoPoint
from groundstation.sim.world import Vector2


def _sprayed_chains(plan: object) -> list[list[tuple[float, float]]]:
    """Every continuously sprayed stretch of a coverage plan's sorties, as ENU polylines."""
    chains: list[list[tuple[float, float]]] = []
    for sortie in plan.sorties:  # type: ignore[attr-defined]
        spraying = False
        for wp in sortie.waypoints:
            if spraying:
                chains[-1].append((wp.east_m, wp.north_m))
            elif wp.spray_on:
                chains.append([(wp.east_m, wp.north_m)])
            spraying = wp.spray_on
    return chains


async def _fly_coverage_plan(coverage_target: float) -> dict[str, float]:
    """Plan a 140 x 70 m elliptic slick 90 m north of home, fly it on the mock PX4 through MAVSDK and
    measure the flight: switch pairs against the planned sprayed chains, the track's deviation from
    them, the mock's dose coverage and the coverage of the flown track under the plan's footprint model
    (flat ends, round joins, width L)."""
    from shapely import affinity
    from shapely.geometry import LineString, MultiPolygon, Point

    from groundstation.model import CoverageParams, Spill
    from groundstation.planning.coverage import plan_coverage
    from groundstation.planning.missions import uav_mission

    profile = replace(STORK_I, endurance_s=4 * 3600.0, payload_kg=50.0)
    mock, link = await vehicle_and_link(speed=100.0, profile=profile)
    try:
        slick = affinity.translate(affinity.scale(Point(0, 0).buffer(1.0, quad_segs=32), 70.0, 35.0), 0.0, 90.0)
        plan = plan_coverage(Spill(MultiPolygon([slick]), mock.frame), profile,
                             CoverageParams(coverage_target=coverage_target), (0.0, 0.0))
        assert len(plan.sorties) == 1
        chains = _sprayed_chains(plan)
        mission = uav_mission(plan, mock.frame, HOME)
        await link.upload_mission(mission)
        await link.arm()
        await link.takeoff(10.0)
        await link.start_mission()
        async with asyncio.timeout(90):
            async for progress in link.mission_progress():
                # As PX4 ends a sortie: the current item stays at its RTL item, the last one.
                if progress.mission_count == len(mission.items) and progress.mission_current >= len(mission.items) - 1:
                    break
        segments = mock.world.spray.segments("uav1")
        assert len(segments) == len(chains)  # the sprayer switches only at the ends of the chains
        tolerance = STORK_I.acceptance_radius_m + 0.05
        drops = [d for d in mock.world.spray.drops if d.vehicle_id == "uav1"]
        deviations, tracks = [], []
        for (on, off), chain in zip(segments, chains):
            assert off is not None
            assert math.dist((on.east_m, on.north_m), chain[0]) <= tolerance
            assert math.dist((off.east_m, off.north_m), chain[-1]) <= tolerance
            track = [(on.east_m, on.north_m)] + [(d.east_m, d.north_m) for d in drops
                                                 if on.time_s <= d.time_s <= off.time_s] + [(off.east_m, off.north_m)]
            deviations += [LineString(chain).distance(Point(p)) for p in track]
            tracks.append(LineString(track).buffer(plan.swath_width_m / 2, cap_style="flat", join_style="round"))
        flown = shapely.union_all(tracks)
        return {"planned": plan.metrics["coverage"], "chains": len(chains), "legs": len(plan.spray_legs),
                "flown": flown.intersection(slick).area / slick.area, "dose": mock.world.dose.coverage_of(slick),
                "deviation_p95_m": float(np.percentile(deviations, 95)), "deviation_max_m": max(deviations)}
    finally:
        await link.close()
        await mock.stop()


@pytest.mark.timeout(180)
async def test_coverage_target_mission_keeps_the_sprayer_on_through_the_tip_turns() -> None:
    """A coverage-target plan (sprayer on through the turns at the tips) flown by the mock PX4: one switch
    pair per sprayed chain, the track follows each chain through its turns as closely as the default plan's
    track follows its legs (95 % of points within about 1.6 m; corners cut by about 2 m), the product lands on >= 99.5 % of the slick, and the flown track covers as much under the plan's
    own footprint model as the default plan's flown track does (the mock's cross-track error opens thin
    slivers between strips in both: about 4 % here)."""
    turns = await _fly_coverage_plan(0.995)
    default = await _fly_coverage_plan(1.0)
    print(f"sprayed turns {turns}\ndefault {default}")
    assert turns["planned"] >= 0.995 and turns["chains"] < turns["legs"]  # turns flown with the sprayer on
    assert default["chains"] == default["legs"]
    assert turns["deviation_p95_m"] <= default["deviation_p95_m"] + 0.5 and turns["deviation_max_m"] <= 3.0
    assert turns["dose"] >= 0.995 and default["dose"] >= 0.995
    assert turns["flown"] >= default["flown"] - 0.005


async def _fly_drifting_slick(compensate: bool) -> dict[str, float]:
    """A 140 x 70 m ellipse drifting at 0.3 m/s toward the north-east, planned as seen 60 s before the
    UAV (hovering at the spray height over home) starts: the coverage, measured in the slick's own frame
    from the mock's spray log, with the mission moved by planning/drift.py or flown as planned."""
    from shapely import affinity
    from shapely.geometry import MultiPolygon, Point

    from groundstation.model import CoverageParams, Spill
    from groundstation.planning.coverage import plan_coverage
    from groundstation.planning.drift import Drift, compensate_mission
    from groundstation.planning.missions import uav_mission
    from groundstation.sim.world import DoseMap

    drift = Drift(0.3 * math.sin(math.radians(45)), 0.3 * math.cos(math.radians(45)))
    profile = replace(STORK_I, endurance_s=4 * 3600.0, payload_kg=50.0)
    # speed 50, not 100: on a busy machine the mock's wall-clock jitter at 100x moved the flown track by metres
    mock, link = await vehicle_and_link(speed=50.0, profile=profile, current=Vector2(drift.east_mps, drift.north_mps))
    try:
        slick0 = affinity.translate(affinity.scale(Point(0, 0).buffer(1.0, quad_segs=32), 70.0, 35.0), 0.0, 90.0)
        seen_s = mock.world.clock.now() - 60.0          # the slick was seen 60 s ago, where slick_at() put it
        seen = affinity.translate(slick0, drift.east_mps * seen_s, drift.north_mps * seen_s)
        plan = plan_coverage(Spill(MultiPolygon([seen]), mock.frame), profile, CoverageParams(), (0.0, 0.0))
        mission = uav_mission(plan, mock.frame, HOME)
        await link.arm()
        await link.takeoff(10.0)
        async with asyncio.timeout(30):
            while mock.model.state.up < 9.5:
                await asyncio.sleep(0.01)
        comp = None
        # The start is planned 300 simulated s (6 wall s) ahead, when the upload is surely done, and made
        # then: at speed 100 a busy machine's upload would otherwise shift the start by tens of metres of drift.
        start_at = mock.world.clock.now() + 300.0
        if compensate:
            start = mock.position_wgs84()
            comp = compensate_mission(mission, mock.frame, drift, start_at - seen_s, profile,
                                      start=GeoPoint(start.lat_deg, start.lon_deg, mock.model.state.up))
            mission = comp.mission
        await link.upload_mission(mission)
        assert mock.world.clock.now() < start_at, "the upload took longer than the planned start delay"
        async with asyncio.timeout(30):
            while mock.world.clock.now() < start_at:
                await asyncio.sleep(0.002)
        await link.start_mission()
        async with asyncio.timeout(90):
            async for progress in link.mission_progress():
                # As PX4 ends a sortie: the current item stays at its RTL item, the last one.
                if progress.mission_count == len(mission.items) and progress.mission_current >= len(mission.items) - 1:
                    break
        dose = DoseMap(half_size_m=400.0, cell_m=0.5)
        for d in mock.world.spray.drops:       # each drop moved back into the slick's frame at t = 0
            dose.deposit(d.east_m - drift.east_mps * d.time_s, d.north_m - drift.north_mps * d.time_s, d.width_m, d.kg)
        return {"coverage": dose.coverage_of(slick0), "last_shift_m": comp.shift_m[-1] if comp else 0.0,
                "flight_s": comp.eta_s[-1] if comp else 0.0}
    finally:
        await link.close()
        await mock.stop()


@pytest.mark.timeout(180)
async def test_mission_moved_with_the_drift_covers_the_drifting_slick() -> None:
    """Flown by the mock PX4 over a slick drifting at 0.3 m/s: as planned it lands on the sea where the slick
    was; moved by compensate_mission() it covers the slick where it is (as the non-drifting case does)."""
    moved = await _fly_drifting_slick(compensate=True)
    still = await _fly_drifting_slick(compensate=False)
    print(f"moved {moved}\nas planned {still}")
    assert moved["last_shift_m"] > 60.0          # the drift over the flight is larger than the slick's half-width
    assert moved["coverage"] >= 0.99
    assert still["coverage"] < 0.6
