"""Frozen value types shared by every stage (perception, planning, links, service).

Units are in the names. Positions inside the core are ENU metres in a
:class:`~groundstation.geo.LocalFrame`; :class:`MissionItem` is the only type
in WGS84, because it is what goes to a vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Literal

from shapely.geometry import LineString, MultiPolygon, Polygon

from groundstation.geo import LocalFrame


class MavCmd(IntEnum):
    """MAV_CMD numbers used by the project (MAVLink common.xml)."""

    NAV_WAYPOINT = 16
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_SET_MODE = 176
    DO_CHANGE_SPEED = 178
    DO_SET_SERVO = 183
    DO_SET_ACTUATOR = 187
    MISSION_START = 300
    COMPONENT_ARM_DISARM = 400
    REQUEST_MESSAGE = 512


class MavFrame(IntEnum):
    """MAV_FRAME numbers used in mission items."""

    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6


NAN = float("nan")


@dataclass(frozen=True)
class GeoPoint:
    """A WGS84 position; ``alt_m`` above the sea surface / home."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item, as the MAV_CMD's seven parameters.

    For navigation commands in a global frame ``param5`` is latitude (deg),
    ``param6`` longitude (deg) and ``param7`` altitude (m). For frame
    ``MISSION`` (2) they are plain parameters. Unused params are NaN.
    """

    command: int
    frame: int
    param1: float = NAN
    param2: float = NAN
    param3: float = NAN
    param4: float = NAN
    param5: float = NAN
    param6: float = NAN
    param7: float = NAN
    autocontinue: bool = True

    @property
    def is_global(self) -> bool:
        return self.frame in (MavFrame.GLOBAL, MavFrame.GLOBAL_RELATIVE_ALT,
                              MavFrame.GLOBAL_INT, MavFrame.GLOBAL_RELATIVE_ALT_INT)

    @property
    def lat_deg(self) -> float:
        return self.param5

    @property
    def lon_deg(self) -> float:
        return self.param6

    @property
    def alt_m(self) -> float:
        return self.param7

    def params(self) -> tuple[float, float, float, float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4,
                self.param5, self.param6, self.param7)


VehicleKind = Literal["uav", "asv"]


@dataclass(frozen=True)
class Mission:
    """What is uploaded to one vehicle. ``items`` excludes home (ArduPilot's seq 0 is added by the writer/link)."""

    vehicle_id: str
    kind: VehicleKind
    home: GeoPoint
    items: tuple[MissionItem, ...]

    def __len__(self) -> int:
        return len(self.items)


@dataclass(frozen=True)
class VehicleProfile:
    """Kinematic and payload limits of one vehicle. Defaults: STORK I (see :data:`STORK_I`)."""

    vehicle_id: str
    kind: VehicleKind
    cruise_speed_mps: float
    max_speed_mps: float
    accel_mps2: float
    climb_rate_mps: float = 0.0
    endurance_s: float = math.inf
    payload_kg: float = math.inf
    turn_radius_m: float = 0.0
    acceptance_radius_m: float = 1.0
    min_wp_spacing_m: float = 0.0
    max_altitude_m: float = 300.0
    max_range_m: float = math.inf
    home: GeoPoint | None = None


#: STORK I hexarotor (thesis table): cruise 5 m/s, max 10, climb 3 (max 6), 25 min, 4.9 kg.
STORK_I = VehicleProfile(
    vehicle_id="uav1", kind="uav", cruise_speed_mps=5.0, max_speed_mps=10.0, accel_mps2=2.0,
    climb_rate_mps=3.0, endurance_s=25 * 60.0, payload_kg=4.9, turn_radius_m=0.0,
    acceptance_radius_m=1.0, max_altitude_m=300.0, max_range_m=3000.0,
)

#: ROAZ II catamaran: cruise 2 m/s (max 5), 30 m waypoint spacing, 10 m acceptance, 10 h.
ROAZ_II = VehicleProfile(
    vehicle_id="asv1", kind="asv", cruise_speed_mps=2.0, max_speed_mps=5.0, accel_mps2=0.5,
    endurance_s=10 * 3600.0, payload_kg=300.0, turn_radius_m=10.0,
    acceptance_radius_m=10.0, min_wp_spacing_m=30.0, max_altitude_m=0.0, max_range_m=20000.0,
)


@dataclass(frozen=True)
class Spill:
    """One or more slick polygons (with holes) in ENU metres of ``frame``.

    ``confidence`` has one value in [0, 1] per polygon of ``geometry`` (empty = unknown).
    """

    geometry: MultiPolygon
    frame: LocalFrame
    name: str = ""
    confidence: tuple[float, ...] = ()
    source: str = ""

    @property
    def area_m2(self) -> float:
        return float(self.geometry.area)

    @property
    def polygons(self) -> tuple[Polygon, ...]:
        return tuple(self.geometry.geoms)


@dataclass(frozen=True)
class Waypoint:
    """A planned position in ENU metres; ``spray_on`` is the sprayer state on the leg that starts here.

    ``aim_deg`` (ASV): the sprinkler's bearing to the nearest oil relative to the heading
    of the leg that starts here, degrees clockwise, in (-180, 180].
    """

    east_m: float
    north_m: float
    alt_m: float = 0.0
    spray_on: bool = False
    aim_deg: float | None = None


@dataclass(frozen=True)
class CoverageParams:
    """UAV coverage parameters (eq. 4.1-4.2 for the swath)."""

    spray_height_m: float = 10.0
    nozzle_half_angle_deg: float = 30.0
    swath_width_m: float | None = None
    method: Literal["layers", "boustrophedon"] = "boustrophedon"
    application_rate_kg_per_ha: float = 5.0
    lead_m: float | None = None
    sweep_angle_deg: float | None = None
    #: Fraction of the oil area the boustrophedon must cover; below 1 its legs may stop short
    #: of the slick's extent where the strip beyond only sprays slivers (shorter route).
    coverage_target: float = 1.0
    #: Where each sortie launches: ``fixed`` = every sortie from the one launch point (a sortie out of
    #: reach is refused); ``vessel`` = from a support vessel that moves, between sorties, to the point
    #: nearest the next sortie's work at ``vessel_margin_m`` from the oil (into the oil only where that is
    #: out of reach); ``auto`` = fixed when it reaches all of the slick, else vessel.
    launch: Literal["fixed", "vessel", "auto"] = "fixed"
    vessel_margin_m: float = 50.0

    @property
    def swath_m(self) -> float:
        """Swath L = sqrt(2) * H * tan(theta), unless given directly."""
        if self.swath_width_m is not None:
            return float(self.swath_width_m)
        return math.sqrt(2.0) * self.spray_height_m * math.tan(math.radians(self.nozzle_half_angle_deg))


@dataclass(frozen=True)
class Sortie:
    """One flight from launch and back: its waypoints in flight order (launch and RTL excluded).

    ``launch_enu`` is where this sortie takes off and lands when it is not the UAV's launch point
    (a support vessel's station, :attr:`CoverageParams.launch`); None = the UAV's launch point.
    """

    waypoints: tuple[Waypoint, ...]
    product_kg: float
    duration_s: float
    length_m: float
    launch_enu: tuple[float, float] | None = None


@dataclass(frozen=True)
class CoveragePlan:
    """A UAV's spray coverage of (part of) a spill."""

    vehicle_id: str
    method: str
    swath_width_m: float
    sweep_angle_deg: float
    sorties: tuple[Sortie, ...]
    spray_legs: tuple[LineString, ...]
    swaths: MultiPolygon
    path: LineString
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def waypoints(self) -> tuple[Waypoint, ...]:
        return tuple(w for s in self.sorties for w in s.waypoints)


@dataclass(frozen=True)
class BorderParams:
    """ASV border-following parameters."""

    border_offset_m: float = 10.0
    spacing_m: float = 30.0
    method: Literal["I", "II", "III", "offset"] = "offset"
    tangential_force: float = 16.2
    clockwise: bool = True
    sprinkler_servo: int | None = None
    #: method I: number of interchangeable goals on the contour's extremes (the thesis used 8)
    n_goals: int = 8


@dataclass(frozen=True)
class BorderPlan:
    """An ASV loop around (part of) a spill."""

    vehicle_id: str
    method: str
    waypoints: tuple[Waypoint, ...]
    path: LineString
    completed: bool
    stalled: bool = False
    entered_oil: bool = False
    compute_time_s: float = 0.0
    note: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    """Everything planned for one spill: one entry per vehicle."""

    spill: Spill
    uav: tuple[CoveragePlan, ...]
    asv: tuple[BorderPlan, ...]
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class VehicleState:
    """One telemetry snapshot of a vehicle, as the links report it and the service stores it."""

    vehicle_id: str
    kind: VehicleKind
    time_s: float
    lat_deg: float = NAN
    lon_deg: float = NAN
    alt_m: float = NAN
    heading_deg: float = NAN
    ground_speed_mps: float = NAN
    roll_deg: float = NAN
    pitch_deg: float = NAN
    mode: str = "UNKNOWN"
    armed: bool = False
    battery_pct: float = NAN
    mission_current: int = -1
    mission_count: int = 0
    sprayer_on: bool = False
    link_ok: bool = True


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera with OpenCV lens distortion and its mounting on the vehicle.

    Defaults: the thesis' camera (eq. 5.1-5.3): fx = fy = 568.238 px, principal point
    (644, 482), 1288 x 964, no distortion, mounted looking straight down with the top of
    the image toward the nose (roll pi, pitch 0, yaw -pi/2 in the FLU body frame).
    ``distortion`` holds OpenCV's (k1, k2, p1, p2[, k3 ...]); empty = none.
    Frame conventions: :mod:`groundstation.perception.camera`.
    """

    width_px: int = 1288
    height_px: int = 964
    fx_px: float = 568.238
    fy_px: float = 568.238
    cx_px: float = 644.0
    cy_px: float = 482.0
    distortion: tuple[float, ...] = ()
    mount_roll_rad: float = math.pi
    mount_pitch_rad: float = 0.0
    mount_yaw_rad: float = -math.pi / 2.0


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is at ``time_s``: ENU metres (``alt_m`` above the sea surface)
    and the autopilot's attitude as PX4 reports it (NED: roll, pitch, yaw clockwise
    from north), in degrees.
    """

    east_m: float
    north_m: float
    alt_m: float
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    time_s: float = NAN
