"""PX4 telemetry through MAVSDK as :class:`~groundstation.model.VehicleState` changes.

PX4 streams densely on its API link (SITL at ``--speed 4``: ATTITUDE about 340 Hz, GLOBAL_POSITION_INT
about 170 Hz, measured); MAVSDK delivers every message to Python through one bounded callback queue and
drops callbacks ("a subscriber is not keeping up") when Python cannot keep up. :data:`RATES_HZ` are the
rates the service needs, set with ``telemetry.set_rate_*`` right after connecting (PX4 counts them in
simulated time, so SITL at speed N sends N times as many per wall second); every stream is consumed by
its own task into one queue, so none waits on another.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import AsyncIterator, Callable
from typing import Any

log = logging.getLogger(__name__)

#: set_rate_<name>: rate (Hz) the service needs. Position feeds the camera poses and the track.
RATES_HZ = {"position": 10.0, "attitude_euler": 10.0, "velocity_ned": 10.0, "battery": 1.0}

MODE_NAMES = {0: "UNKNOWN", 1: "READY", 2: "TAKEOFF", 3: "HOLD", 4: "MISSION", 5: "RETURN_TO_LAUNCH",
              6: "LAND", 7: "OFFBOARD", 8: "FOLLOW_ME", 9: "MANUAL", 10: "ALTCTL", 11: "POSCTL",
              12: "ACRO", 13: "STABILIZED", 14: "RATTITUDE"}


async def set_rates(telemetry: Any, vehicle_id: str, timeout_s: float = 5.0) -> list[str]:
    """Ask the vehicle for :data:`RATES_HZ`; the names it did not confirm (logged, not fatal)."""
    async def one(name: str, rate: float) -> str | None:
        try:
            await asyncio.wait_for(getattr(telemetry, f"set_rate_{name}")(rate), timeout_s)
        except Exception as exc:  # a vehicle that refuses a rate still streams at its own
            log.warning("%s: set_rate_%s(%g) failed: %s", vehicle_id, name, rate, exc)
            return name
        return None

    results = await asyncio.gather(*(one(name, rate) for name, rate in RATES_HZ.items()))  # together: one wait
    return [name for name in results if name is not None]


def position(p: Any) -> dict[str, Any]:
    return {"lat_deg": p.latitude_deg, "lon_deg": p.longitude_deg, "alt_m": p.relative_altitude_m}


def mode(flight_mode: Any) -> dict[str, Any]:
    return {"mode": MODE_NAMES.get(int(flight_mode), str(flight_mode))}


def armed(is_armed: Any) -> dict[str, Any]:
    return {"armed": bool(is_armed)}


def battery(b: Any) -> dict[str, Any]:
    return {"battery_pct": b.remaining_percent}


def attitude(a: Any) -> dict[str, Any]:
    return {"roll_deg": a.roll_deg, "pitch_deg": a.pitch_deg, "heading_deg": a.yaw_deg % 360.0}


def velocity(v: Any) -> dict[str, Any]:
    return {"ground_speed_mps": math.hypot(v.north_m_s, v.east_m_s)}


def progress(p: Any) -> dict[str, Any]:
    return {"mission_current": p.current, "mission_count": p.total}


def connected(c: Any) -> dict[str, Any]:
    return {"link_ok": bool(c)}


#: (plugin, subscription, what a message changes in the VehicleState)
FEEDS: tuple[tuple[str, str, Callable[[Any], dict[str, Any]]], ...] = (
    ("telemetry", "subscribe_position", position),
    ("telemetry", "subscribe_flight_mode", mode),
    ("telemetry", "subscribe_armed", armed),
    ("telemetry", "subscribe_battery", battery),
    ("telemetry", "subscribe_attitude_euler", attitude),
    ("telemetry", "subscribe_velocity_ned", velocity),
    ("mission", "subscribe_mission_progress", progress),
    ("system", "is_connected_state", connected),
)
#: Changes that yield a state at once (besides every position update).
EVENTS = frozenset({"lat_deg", "link_ok", "mode", "armed", "mission_current", "mission_count"})


async def feed(stream: AsyncIterator[Any], convert: Callable[[Any], dict[str, Any]],
               out: asyncio.Queue[dict[str, Any]]) -> None:
    async for message in stream:
        out.put_nowait(convert(message))


def start_feeds(plugins: dict[str, Any], out: asyncio.Queue[dict[str, Any]], name: str) -> list[asyncio.Task[None]]:
    return [asyncio.create_task(feed(getattr(plugins[plugin], sub)(), convert, out), name=f"{name}-{sub}")
            for plugin, sub, convert in FEEDS]
