"""Refusals that say what would work: a slick out of a sortie's reach (in degrees), an ASV loop over the item limit."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest
from shapely.geometry import Point, box

from groundstation.errors import SafetyError, UnreachableError
from groundstation.geo import leixoes
from groundstation.model import ROAZ_II, STORK_I, BorderParams, CoverageParams, GeoPoint, Spill
from groundstation.planning.metrics import as_multipolygon
from groundstation.planning.missions import asv_mission, uav_mission, validate_mission
from groundstation.planning.team import plan_operation

FRAME = leixoes()
#: 40 m wide, 3 km long, from 100 m north of the launch point: its far end is out of a 25 min sortie's reach
LONG = Spill(geometry=as_multipolygon(box(-20.0, 0.0, 20.0, 3000.0)), frame=FRAME, name="long")
LAUNCH = (0.0, -100.0)
DEGREES = re.compile(r"at (-?\d+\.\d{5}),(-?\d+\.\d{5}) \(lat,lon\), (\d+\.\d\d) km from its launch point "
                     r"(-?\d+\.\d{5}),(-?\d+\.\d{5})")


def _plan(spill: Spill, uav=STORK_I, asvs=(), spacing_m: float = 30.0):
    return plan_operation(spill, [uav], list(asvs), CoverageParams(), BorderParams(spacing_m=spacing_m), [LAUNCH],
                          [LAUNCH] * len(asvs))


def test_an_unreachable_slick_is_refused_in_degrees_with_an_endurance_that_works() -> None:
    with pytest.raises(UnreachableError) as caught:
        _plan(LONG)
    exc, message = caught.value, str(caught.value)
    assert "ENU" not in message and "(25 min, reserve included)" in message
    where = DEGREES.search(message)
    assert where, message
    lon, lat = FRAME.to_wgs84(*exc.point_enu)
    assert (float(where[1]), float(where[2])) == pytest.approx((float(lat), float(lon)), abs=1e-5)
    lon0, lat0 = FRAME.to_wgs84(*LAUNCH)
    assert (float(where[4]), float(where[5])) == pytest.approx((float(lat0), float(lon0)), abs=1e-5)
    assert float(where[3]) == pytest.approx(math.dist(exc.point_enu, LAUNCH) / 1000, abs=0.006)
    assert exc.point_enu[1] > 2000.0  # the far part of the slick, not its near edge
    minutes = int(re.search(r"a UAV with (\d+) min endurance \(same reserve and climb\) reaches the whole slick",
                            message)[1])
    assert minutes > 25
    plan = _plan(LONG, dataclasses.replace(STORK_I, endurance_s=minutes * 60.0))
    assert plan.uav[0].metrics["coverage"] >= 0.99 and len(plan.uav[0].sorties) > 1
    where = re.search(r", or launch closer: within (\d+\.\d\d) km of (-?\d+\.\d{5}),(-?\d+\.\d{5}) \(the middle of its "
                      r"spray legs\) to reach all of it; or launch each sortie from a support vessel near its work "
                      r"\(launch 'vessel'\)$", message)
    assert where, message
    east, north = FRAME.to_enu(float(where[3]), float(where[2]))
    assert math.dist((float(east), float(north)), (0.0, 1500.0)) < 30.0  # the middle of the 3 km slick
    within_m = float(where[1]) * 1000
    assert 0 < within_m < 1000  # 25 min: 1.76 km out with a full load and back; the slick 1.5 km a half
    launch = (float(east), float(north) - within_m)  # as far from the middle as it says
    plan = plan_operation(LONG, [STORK_I], [], CoverageParams(), BorderParams(), [launch], [])
    assert plan.uav[0].metrics["coverage"] >= 0.99


def test_a_slick_no_launch_point_reaches_says_so() -> None:
    longer = Spill(geometry=as_multipolygon(box(-20.0, 0.0, 20.0, 6000.0)), frame=FRAME, name="longer")
    with pytest.raises(UnreachableError, match="; no launch closer to the slick reaches all of it at this endurance; "
                                              "or launch each sortie from a support vessel"):
        _plan(longer)


def test_asv_over_the_item_limit_is_told_a_spacing_that_fits() -> None:
    disc = Spill(geometry=as_multipolygon(Point(0.0, 600.0).buffer(400.0)), frame=FRAME, name="disc")
    plan = _plan(disc, asvs=[ROAZ_II])
    mission = asv_mission(plan.asv[0], FRAME, _home())
    limit = len(mission.items) // 2
    with pytest.raises(SafetyError) as caught:
        validate_mission(mission, min_spacing_m=29.97, max_items=limit)
    message = str(caught.value)
    assert "swath" not in message and "sorties" not in message  # the UAV's advice is not for a boat
    spacing = int(re.search(r"widen the ASV's waypoint spacing \(plan --asv-spacing-m, the profile's "
                            r"min_wp_spacing_m\) to (\d+) m so the (\d+\.\d) km loop fits, or split the loop",
                            message)[1])
    assert spacing > 30
    wider = asv_mission(_plan(disc, asvs=[ROAZ_II], spacing_m=spacing).asv[0], FRAME, _home())
    validate_mission(wider, min_spacing_m=spacing * 0.999, max_items=limit)  # the advice works


def test_uav_over_the_item_limit_keeps_the_uav_advice() -> None:
    small = Spill(geometry=as_multipolygon(box(-20.0, 0.0, 20.0, 300.0)), frame=FRAME, name="small")
    mission = uav_mission(_plan(small).uav[0], FRAME, _home())
    with pytest.raises(SafetyError, match="split it into sorties or widen the swath"):
        validate_mission(mission, max_items=3)


def _home() -> GeoPoint:
    lon, lat = FRAME.to_wgs84(*LAUNCH)
    return GeoPoint(float(lat), float(lon), 0.0)
