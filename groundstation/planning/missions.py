"""Turn planned paths (ENU) into MAVLink mission items (WGS84) ready for a vehicle. Pure functions.

UAV (PX4): ``NAV_WAYPOINT`` (16) items in frame 6 (``GLOBAL_RELATIVE_ALT_INT``) with lat/lon/alt
in param5/6/7; the sprayer is switched with a DO item right after the waypoint where its state
changes: ``DO_SET_ACTUATOR`` (187, param1 = 1 on / 0 off, other params NaN) or ``DO_SET_SERVO``
(183, param1 = channel, param2 = PWM; not for PX4 v1.16, which refuses it as a mission item and as a
command: :func:`px4_sprayer_problem`). DO items always carry frame 2 (``MISSION``): PX4 rejects the
whole upload when a DO item has a global frame. Each sortie ends with the sprayer off and
``NAV_RETURN_TO_LAUNCH`` (20, frame 2).

ASV: ``NAV_WAYPOINT`` items around the loop in frame 3 (``GLOBAL_RELATIVE_ALT``, the convention of
``QGC WPL 110`` files for ArduPilot-style boats); when a sprinkler servo is configured each waypoint is
followed by ``DO_SET_SERVO`` aiming the sprinkler for the leg that starts there.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from groundstation.errors import PlanningError, SafetyError, SpacingError
from groundstation.geo import LocalFrame, geodesic_distance_m
from groundstation.model import (
    NAN, BorderPlan, CoveragePlan, GeoPoint, MavCmd, MavFrame, Mission, MissionItem, Plan, Sortie, Waypoint,
)

SprayerCommand = Literal["actuator", "servo"]
#: The sprayer commands PX4 v1.16 accepts in a mission (checked on PX4 v1.16 SITL: DO_SET_SERVO is UNSUPPORTED
#: as a mission item, so the whole upload is refused, and as a command).
PX4_SPRAYER_COMMANDS: frozenset[str] = frozenset({"actuator"})


def px4_sprayer_problem(command: str) -> str | None:
    """Why a PX4 UAV cannot fly missions with this sprayer command (what to do instead), or None."""
    if command in PX4_SPRAYER_COMMANDS:
        return None
    return ("PX4 v1.16 refuses DO_SET_SERVO (183) as a mission item (the whole upload is refused) and as a "
            "command; switch the sprayer with DO_SET_ACTUATOR (187) instead, its output set to 'Peripheral via "
            "Actuator Set 1' in PX4")

#: MAV_CMD numbers of navigation commands (those whose param5-7 are a position).
NAV_COMMANDS = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND})
#: Mission size limit we refuse to exceed (PX4's dataman holds 2000 items by default).
MAX_MISSION_ITEMS = 2000


@dataclass(frozen=True)
class SprayerConfig:
    """How the UAV's powder spreader is switched.

    ``actuator``: DO_SET_ACTUATOR param1 = ``on_value`` / ``off_value`` (PX4 "Peripheral via
    Actuator Set 1"). ``servo``: DO_SET_SERVO on ``servo_channel`` with ``pwm_on`` / ``pwm_off``.
    """

    command: SprayerCommand = "actuator"
    on_value: float = 1.0
    off_value: float = 0.0
    servo_channel: int = 9
    pwm_on_us: int = 1900
    pwm_off_us: int = 1100


@dataclass(frozen=True)
class SprinklerServo:
    """The ASV sprinkler's aiming servo: PWM ``centre_us`` points along the heading, +-``span_deg`` at the ends."""

    channel: int
    centre_us: int = 1500
    half_range_us: int = 500
    span_deg: float = 180.0

    def pwm_for(self, aim_deg: float) -> int:
        """PWM (us) for an aim in degrees clockwise from the heading, clamped to the servo's range."""
        fraction = max(-1.0, min(1.0, aim_deg / self.span_deg))
        return int(round(self.centre_us + fraction * self.half_range_us))


# ----------------------------------------------------------------------------- UAV


def uav_mission(plan: CoveragePlan, frame: LocalFrame, home: GeoPoint,
                sprayer: SprayerCommand | SprayerConfig = "actuator", sortie: int | None = None,
                takeoff_alt_m: float | None = None, alt_m: float | None = None) -> Mission:
    """The mission of one UAV: every sortie in flight order (``sortie=None``) or sortie ``sortie`` (0-based) alone.

    ``alt_m`` overrides the waypoints' own altitude (m above home); ``takeoff_alt_m`` adds a
    NAV_TAKEOFF at home at the start of each sortie (PX4 climbs by itself without one).
    """
    config = sprayer if isinstance(sprayer, SprayerConfig) else SprayerConfig(command=sprayer)
    if config.command not in ("actuator", "servo"):
        raise PlanningError(f"unknown sprayer command {config.command!r}; use 'actuator' or 'servo'")
    sorties = _select_sorties(plan.sorties, sortie, plan.vehicle_id)
    items: list[MissionItem] = []
    for one in sorties:
        items.extend(_sortie_items(one, frame, sortie_home(one, frame, home), config, takeoff_alt_m, alt_m))
    return Mission(vehicle_id=plan.vehicle_id, kind="uav", home=sortie_home(sorties[0], frame, home),
                   items=tuple(items))


def sortie_home(sortie: Sortie, frame: LocalFrame, home: GeoPoint) -> GeoPoint:
    """Where the sortie launches and lands: ``home``, or its own launch point (a support vessel's station)."""
    if sortie.launch_enu is None:
        return home
    lon, lat = frame.to_wgs84(*sortie.launch_enu)
    return GeoPoint(float(lat), float(lon), home.alt_m)


def _select_sorties(sorties: Sequence[Sortie], index: int | None, vehicle_id: str) -> Sequence[Sortie]:
    if not sorties:
        raise PlanningError(f"{vehicle_id}: the coverage plan has no sortie; nothing to fly")
    if index is None:
        return sorties
    if not 0 <= index < len(sorties):
        raise PlanningError(f"{vehicle_id}: sortie {index} does not exist; the plan has {len(sorties)} (0-based)")
    return sorties[index : index + 1]


def _sortie_items(sortie: Sortie, frame: LocalFrame, home: GeoPoint, config: SprayerConfig,
                  takeoff_alt_m: float | None, alt_m: float | None) -> list[MissionItem]:
    items: list[MissionItem] = []
    if takeoff_alt_m is not None:
        items.append(takeoff_item(home, takeoff_alt_m))
    spraying = False
    for waypoint, (lat, lon) in zip(sortie.waypoints, _latlon(sortie.waypoints, frame)):
        items.append(waypoint_item(lat, lon, _altitude(waypoint, alt_m)))
        if waypoint.spray_on != spraying:
            spraying = waypoint.spray_on
            items.append(sprayer_item(config, spraying))
    if spraying:
        items.append(sprayer_item(config, False))
    items.append(MissionItem(MavCmd.NAV_RETURN_TO_LAUNCH, MavFrame.MISSION))
    return items


def _altitude(waypoint: Waypoint, alt_m: float | None) -> float:
    altitude = waypoint.alt_m if alt_m is None else alt_m
    if not (math.isfinite(altitude) and altitude > 0.0):
        raise PlanningError(f"UAV waypoint altitude {altitude} m is not above the sea; give a spray height > 0")
    return float(altitude)


def _latlon(waypoints: Sequence[Waypoint], frame: LocalFrame) -> list[tuple[float, float]]:
    if not waypoints:
        return []
    lon, lat = frame.to_wgs84([w.east_m for w in waypoints], [w.north_m for w in waypoints])
    return list(zip(np.atleast_1d(lat).tolist(), np.atleast_1d(lon).tolist()))


def waypoint_item(lat_deg: float, lon_deg: float, alt_m: float, acceptance_radius_m: float = 0.0,
                  frame: int = MavFrame.GLOBAL_RELATIVE_ALT_INT) -> MissionItem:
    """NAV_WAYPOINT (frame 6 by default): hold 0 s, acceptance radius (0 = autopilot default), yaw unchanged (NaN)."""
    return MissionItem(MavCmd.NAV_WAYPOINT, frame, param1=0.0,
                       param2=float(acceptance_radius_m), param3=0.0, param4=NAN,
                       param5=float(lat_deg), param6=float(lon_deg), param7=float(alt_m))


def takeoff_item(home: GeoPoint, alt_m: float) -> MissionItem:
    """NAV_TAKEOFF above home to ``alt_m`` (m above home)."""
    if not (math.isfinite(alt_m) and alt_m > 0.0):
        raise PlanningError(f"takeoff altitude {alt_m} m must be > 0; give a positive --takeoff altitude")
    return MissionItem(MavCmd.NAV_TAKEOFF, MavFrame.GLOBAL_RELATIVE_ALT_INT, param1=0.0, param4=NAN,
                       param5=home.lat_deg, param6=home.lon_deg, param7=float(alt_m))


def sprayer_item(config: SprayerConfig, on: bool) -> MissionItem:
    """The DO item that switches the sprayer on or off (frame 2, never a global frame)."""
    if config.command == "servo":
        pwm = config.pwm_on_us if on else config.pwm_off_us
        return MissionItem(MavCmd.DO_SET_SERVO, MavFrame.MISSION, param1=float(config.servo_channel), param2=float(pwm))
    value = config.on_value if on else config.off_value
    return MissionItem(MavCmd.DO_SET_ACTUATOR, MavFrame.MISSION, param1=float(value))


# ----------------------------------------------------------------------------- ASV


def asv_mission(plan: BorderPlan, frame: LocalFrame, home: GeoPoint,
                sprinkler_servo: int | SprinklerServo | None = None,
                acceptance_radius_m: float = 0.0, close_loop: bool = True,
                pump_servo: int | None = None, pump_on_us: int = 1900, pump_off_us: int = 1100) -> Mission:
    """The ASV's loop as NAV_WAYPOINT items (+ DO_SET_SERVO aiming the sprinkler when a servo is configured).

    With ``close_loop`` (and a closed ``plan.path``) the first waypoint is repeated at the end, so the
    last leg of the loop is sailed (and sprayed) too. With ``pump_servo`` the pump is switched on
    (DO_SET_SERVO ``pump_on_us``) once the first waypoint is reached and off after the last one.
    """
    if not plan.waypoints:
        raise PlanningError(f"{plan.vehicle_id}: the border plan has no waypoint; nothing to follow")
    servo = SprinklerServo(sprinkler_servo) if isinstance(sprinkler_servo, int) else sprinkler_servo
    waypoints = _loop_waypoints(plan, close_loop)
    items: list[MissionItem] = []
    last_pwm: int | None = None
    for index, (waypoint, (lat, lon)) in enumerate(zip(waypoints, _latlon(waypoints, frame))):
        items.append(waypoint_item(lat, lon, 0.0, acceptance_radius_m, frame=MavFrame.GLOBAL_RELATIVE_ALT))
        if servo is not None and waypoint.aim_deg is not None:
            pwm = servo.pwm_for(waypoint.aim_deg)
            if pwm != last_pwm:
                items.append(_servo_item(servo.channel, pwm))
                last_pwm = pwm
        if pump_servo is not None and index == 0:
            items.append(_servo_item(pump_servo, pump_on_us))
    if pump_servo is not None:
        items.append(_servo_item(pump_servo, pump_off_us))
    return Mission(vehicle_id=plan.vehicle_id, kind="asv", home=home, items=tuple(items))


def _servo_item(channel: int, pwm_us: int) -> MissionItem:
    return MissionItem(MavCmd.DO_SET_SERVO, MavFrame.MISSION, param1=float(channel), param2=float(pwm_us))


def _loop_waypoints(plan: BorderPlan, close_loop: bool) -> tuple[Waypoint, ...]:
    first, last = plan.waypoints[0], plan.waypoints[-1]
    already_closed = math.hypot(first.east_m - last.east_m, first.north_m - last.north_m) < 1e-6
    if close_loop and plan.path.is_closed and len(plan.waypoints) > 2 and not already_closed:
        return (*plan.waypoints, first)
    return plan.waypoints


# ----------------------------------------------------------------------------- checks


def validate_mission(mission: Mission, min_spacing_m: float = 0.0, max_items: int = MAX_MISSION_ITEMS,
                     max_alt_m: float | None = None) -> None:
    """Raise if the mission must not be uploaded.

    Checks: at least one waypoint; at most ``max_items`` items; NAV items in a global frame with
    finite, in-range lat/lon/alt; DO / RTL items in frame 2; (ASV) consecutive waypoints at least
    ``min_spacing_m`` apart (:class:`SpacingError`); altitude <= ``max_alt_m`` when given.
    """
    label = f"{mission.vehicle_id} mission"
    if not any(i.command == MavCmd.NAV_WAYPOINT for i in mission.items):
        raise SafetyError(f"{label} has no waypoint; plan again before uploading")
    if len(mission.items) > max_items:
        raise SafetyError(f"{label} has {len(mission.items)} items, more than {max_items}; "
                          + (_asv_too_long(mission, max_items) if mission.kind == "asv"
                             else "split it into sorties or widen the swath"))
    for seq, item in enumerate(mission.items):
        _check_item(item, seq, label, max_alt_m)
    if min_spacing_m > 0.0:
        _check_spacing(nav_positions(mission.items), min_spacing_m, label)


def _asv_too_long(mission: Mission, max_items: int) -> str:
    """What makes an ASV loop fit in ``max_items``: a waypoint spacing that many fewer waypoints need, or a split.

    The items (waypoints and their DO items) scale with the number of waypoints, that is with the loop
    length over the mean gap; a spacing of mean gap x items / limit (5 % margin, whole metres) fits.
    """
    positions = nav_positions(mission.items)
    gaps = [geodesic_distance_m(lon1, lat1, lon2, lat2)
            for (lat1, lon1), (lat2, lon2) in zip(positions, positions[1:])]
    loop_m = sum(gaps)
    mean_gap_m = loop_m / max(len(gaps), 1)
    spacing_m = math.ceil(mean_gap_m * len(mission.items) / max_items * 1.05)
    return (f"widen the ASV's waypoint spacing (plan --asv-spacing-m, the profile's min_wp_spacing_m) to "
            f"{spacing_m} m so the {loop_m / 1000:.1f} km loop fits, or split the loop into missions of at most {max_items} items")


def _check_item(item: MissionItem, seq: int, label: str, max_alt_m: float | None) -> None:
    if item.command in NAV_COMMANDS:
        if not item.is_global:
            raise SafetyError(f"{label} item {seq}: MAV_CMD {item.command} needs a global frame, has frame {item.frame}")
        if not all(math.isfinite(v) for v in (item.lat_deg, item.lon_deg, item.alt_m)):
            raise SafetyError(f"{label} item {seq}: position is not finite ({item.lat_deg}, {item.lon_deg}, {item.alt_m})")
        if abs(item.lat_deg) > 90.0 or abs(item.lon_deg) > 180.0:
            raise SafetyError(f"{label} item {seq}: position out of range ({item.lat_deg}, {item.lon_deg})")
        if max_alt_m is not None and item.alt_m > max_alt_m:
            raise SafetyError(f"{label} item {seq}: altitude {item.alt_m:.1f} m above the limit {max_alt_m:.1f} m")
    elif item.frame != MavFrame.MISSION:
        raise SafetyError(f"{label} item {seq}: MAV_CMD {item.command} must use frame 2 (MISSION), has frame "
                          f"{item.frame}; PX4 rejects the whole upload otherwise")


def nav_positions(items: Iterable[MissionItem]) -> list[tuple[float, float]]:
    """(lat, lon) of every NAV_WAYPOINT, in order."""
    return [(i.lat_deg, i.lon_deg) for i in items if i.command == MavCmd.NAV_WAYPOINT]


def _check_spacing(positions: Sequence[tuple[float, float]], min_spacing_m: float, label: str) -> None:
    for k in range(1, len(positions)):
        (lat1, lon1), (lat2, lon2) = positions[k - 1], positions[k]
        gap_m = geodesic_distance_m(lon1, lat1, lon2, lat2)
        if gap_m < min_spacing_m:
            raise SpacingError(f"{label}: waypoints {k - 1} and {k} are {gap_m:.1f} m apart, less than "
                               f"{min_spacing_m:.0f} m; resample the path with a larger spacing")


# ----------------------------------------------------------------------------- launch points


@dataclass(frozen=True)
class LaunchPoint:
    """Where a vehicle starts, in ENU metres of the plan's frame; ``role`` is "uav_home" or "asv_start"."""

    vehicle_id: str
    role: str
    east_m: float
    north_m: float


def launch_points(plan: Plan) -> list[LaunchPoint]:
    """The launch point of every vehicle, from ``plan.params`` as :func:`planning.team.plan_operation` records them
    (``uav_launches_enu`` / ``asv_starts_enu``, in the order of ``plan.uav`` / ``plan.asv``)."""
    params = plan.params if isinstance(plan.params, dict) else {}
    points = []
    for plans, key, role in ((plan.uav, "uav_launches_enu", "uav_home"), (plan.asv, "asv_starts_enu", "asv_start")):
        for vehicle, xy in zip(plans, params.get(key, [])):
            points.append(LaunchPoint(vehicle.vehicle_id, role, float(xy[0]), float(xy[1])))
    return points
