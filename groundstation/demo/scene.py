"""The demo's simulated scene: where the slick, the vehicles and the operator's report are, and the truth
the simulator keeps while the operation runs (the tracks, sampled from the mocks)."""

from __future__ import annotations

import argparse
import asyncio
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Polygon, shape

from groundstation.errors import InputError
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame
from groundstation.model import GeoPoint
from groundstation.sim.render import random_slick


@dataclass(frozen=True)
class Scenario:
    frame: LocalFrame
    slick_enu: Polygon
    uav_home: GeoPoint
    asv_home: GeoPoint
    reported: tuple[float, float]          # lat, lon the operator is told (not exact)
    drift_en_mps: tuple[float, float]


def make_scenario(args: argparse.Namespace) -> Scenario:
    frame = LocalFrame(LEIXOES_LAT, LEIXOES_LON)
    if args.slick:
        try:
            data = json.loads(Path(args.slick).read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read the demo slick {args.slick}: {exc}") from exc
        geom = shape(data["features"][0]["geometry"] if "features" in data else data)
        slick = frame.geom_to_enu(geom)
        if not isinstance(slick, Polygon):
            slick = max(slick.geoms, key=lambda p: p.area)
    else:
        slick = random_slick(np.random.default_rng(args.seed), (0.0, 0.0), args.radius_m, lobes=4)
    c = slick.centroid
    minx, miny, maxx, maxy = slick.bounds

    def geo(e: float, n: float) -> GeoPoint:
        lon, lat = frame.to_wgs84(e, n)
        return GeoPoint(float(lat), float(lon), 0.0)

    uav_home = geo(c.x - 30.0, miny - 60.0)
    asv_home = geo(c.x + 20.0, miny - 45.0)
    rep = geo(c.x + 8.0, c.y - 6.0)                 # the report is a few metres off
    drift = (float(args.drift_mps[0]), float(args.drift_mps[1]))        # EAST,NORTH m/s (demo/options.py)
    return Scenario(frame, slick, uav_home, asv_home, (rep.lat_deg, rep.lon_deg), drift)


@dataclass
class Truth:
    """What the simulator knows: the ASV's actual track (sampled) and when things happened."""

    asv_track: list[tuple[float, float, float]] = field(default_factory=list)   # sim t, east, north
    uav_track: list[tuple[float, float, float, float]] = field(default_factory=list)


async def sample_tracks(world: Any, uav: Any, asv: Any, truth: Truth, every_s: float = 0.05) -> None:
    while True:
        t = world.clock.now()
        truth.asv_track.append((t, asv.boat.east_m, asv.boat.north_m))
        s = uav.model.state
        truth.uav_track.append((t, s.east, s.north, s.up))
        await asyncio.sleep(every_s)
