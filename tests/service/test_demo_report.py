"""The demo's truth measures on hand-made logs (so a wrong measure cannot pass the e2e test)."""

from __future__ import annotations

import math

from shapely.geometry import box

from groundstation.demo.report import asv_clearance, loop_closed, uav_coverage
from groundstation.sim.world import World


def test_coverage_counts_only_the_sprayed_part_in_the_slick_frame() -> None:
    world = World()
    slick = box(0, 0, 40, 20)
    for x in range(0, 21, 2):                # the west half, 4 m squares
        for y in range(0, 21, 2):
            world.spray.drops.append(_drop(x, y, t=0.0))
    assert 0.45 < uav_coverage(world, slick, (0.0, 0.0)) < 0.6
    # each 4 m square holds 0.01 kg = 6.25e-4 kg/m2 (more where squares overlap)
    assert uav_coverage(world, slick, (0.0, 0.0), min_kg_per_m2=1e-3) < uav_coverage(world, slick, (0.0, 0.0))
    assert uav_coverage(world, slick, (0.0, 0.0), min_kg_per_m2=1.0) == 0.0
    # the same drops 100 s later, with the slick drifting 0.2 m/s east: they land 20 m west of it
    world.spray.drops[:] = [_drop(d.east_m, d.north_m, t=100.0) for d in world.spray.drops]
    assert uav_coverage(world, slick, (0.2, 0.0)) < 0.1     # only the 2 m the squares overhang


def test_clearance_is_negative_inside_and_loop_needs_every_waypoint() -> None:
    slick = box(0, 0, 10, 10)
    outside = [(0.0, -5.0, 5.0), (1.0, 15.0, 5.0)]
    assert math.isclose(asv_clearance(outside, slick, (0, 0), 0.0), 5.0)
    assert asv_clearance([*outside, (2.0, 5.0, 5.0)], slick, (0, 0), 0.0) < 0
    loop = [(0.0, -20.0), (30.0, 0.0), (0.0, 30.0)]
    track = [(t, e, n) for t, (e, n) in enumerate([*loop, loop[0]])]
    assert loop_closed(track, loop, 5.0, 0.0)
    assert not loop_closed(track[:-1], loop, 5.0, 0.0)        # never came back
    assert not loop_closed([track[0], track[2], track[3]], loop, 5.0, 0.0)
    # a loop moved with the drift ends at its own last waypoint (the first, moved on), not back at the first
    moved_on = (0.0, -10.0)
    assert not loop_closed(track, loop, 5.0, 0.0, closing=moved_on)
    assert loop_closed([*track, (4.0, *moved_on)], loop, 5.0, 0.0, closing=moved_on)


def _drop(e: float, n: float, t: float):  # type: ignore[no-untyped-def]
    from groundstation.sim.world import SprayDrop

    return SprayDrop("uav1", t, e, n, 4.0, 0.01)
