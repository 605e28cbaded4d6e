"""Telemetry of the ASV link: MAVLink messages -> :class:`~groundstation.model.VehicleState` changes, and
the progress of *this* mission.

ArduRover 4.5.7 reports progress with ``MISSION_CURRENT`` (``seq``, ``total`` = items after home,
``mission_state`` 3 ACTIVE / 5 COMPLETE) and ``MISSION_ITEM_REACHED`` (NAV items only: a DO item runs
at once and is never current, so MISSION_CURRENT skips it). :class:`MissionProgress` takes them only
for the mission this link uploaded (its item count) and only once it was started, so a reached
message of a previous mission never counts.
"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import LinkError
from groundstation.links.asv_config import AsvLinkConfig
from groundstation.links.asv_wire import NAV_LAST, Message
from groundstation.model import MavCmd, Mission

log = logging.getLogger(__name__)

#: ArduRover's refusals while it is still starting (EKF not on GPS yet, home not set): worth waiting for.
STARTING_TEXTS = ("Gyros not healthy", "Accels not healthy", "Compass not healthy", "waiting for home",
                  "not using configured AHRS type", "inconsistent", "Battery 1 unhealthy", "Mode not armable",
                  "Flight mode change failed", "EKF")


def still_starting(reasons: list[str]) -> bool:
    """Whether every reason the boat gave is a boot-time one (and it gave some)."""
    return bool(reasons) and all(any(t in r for t in STARTING_TEXTS) for r in reasons)


MISSION_STATE_ACTIVE = mavlink.MISSION_STATE_ACTIVE
MISSION_STATE_COMPLETE = mavlink.MISSION_STATE_COMPLETE


@dataclass
class MissionProgress:
    """What the boat said about the mission this link uploaded (1-based item numbers, 0 = home)."""

    count: int = 0
    nav_items: tuple[int, ...] = ()
    started: bool = False
    current: int = -1
    state: int = 0
    reached: list[int] = field(default_factory=list)
    complete: bool = False
    ignored: int = 0            # progress messages that were not about this mission
    #: (channel, pwm) of the DO_SET_SERVO items after the last waypoint: ArduRover 4.5.7 runs only the first
    #: DO item after the last NAV item before "Mission Complete" (a pump-off there never happens).
    trailing_servos: tuple[tuple[int, int], ...] = ()

    @classmethod
    def of(cls, mission: Mission) -> MissionProgress:
        navs = tuple(n for n, item in enumerate(mission.items, start=1)
                     if item.command < NAV_LAST and item.command != MavCmd.NAV_RETURN_TO_LAUNCH)
        tail = mission.items[navs[-1]:] if navs else ()
        servos = tuple((int(i.param1), int(i.param2)) for i in tail if i.command == MavCmd.DO_SET_SERVO)
        return cls(count=len(mission.items), nav_items=navs, trailing_servos=servos)

    def on_current(self, msg: Message) -> bool:
        """Take a MISSION_CURRENT; True when it made the mission complete just now."""
        total = getattr(msg, "total", 0)
        if self.count == 0 or (total not in (0, 65535) and total != self.count):
            self.ignored += 1
            return False
        self.current = int(msg.seq)
        self.state = int(getattr(msg, "mission_state", 0))
        if self.state == MISSION_STATE_ACTIVE:
            self.started = True
        return self._complete_if(self.started and self.state == MISSION_STATE_COMPLETE)

    def on_reached(self, msg: Message) -> bool:
        """Take a MISSION_ITEM_REACHED; True when it made the mission complete just now."""
        seq = int(msg.seq)
        if not self.started or not 1 <= seq <= self.count:
            self.ignored += 1
            return False
        if seq not in self.reached:
            self.reached.append(seq)
        return False

    def on_text(self, text: str) -> bool:
        return self._complete_if(self.started and text.startswith("Mission Complete"))

    def _complete_if(self, condition: bool) -> bool:
        if condition and not self.complete:
            self.complete = True
            return True
        return False

    @property
    def all_reached(self) -> bool:
        return bool(self.nav_items) and set(self.nav_items) <= set(self.reached)


def on_position(msg: Message) -> dict[str, Any]:
    changes = {"lat_deg": msg.lat / 1e7, "lon_deg": msg.lon / 1e7, "alt_m": msg.relative_alt / 1000.0,
               "ground_speed_mps": math.hypot(msg.vx, msg.vy) / 100.0}
    if msg.hdg != 65535:
        changes["heading_deg"] = msg.hdg / 100.0
    if msg.lat == 0 and msg.lon == 0:  # no fix
        changes.update(lat_deg=math.nan, lon_deg=math.nan)
    return changes


def on_attitude(msg: Message) -> dict[str, Any]:
    return {"roll_deg": math.degrees(msg.roll), "pitch_deg": math.degrees(msg.pitch)}


def on_hud(msg: Message) -> dict[str, Any]:
    return {"ground_speed_mps": float(msg.groundspeed), "heading_deg": float(msg.heading)}


def on_sys_status(msg: Message) -> dict[str, Any]:
    return {"battery_pct": float(msg.battery_remaining)} if msg.battery_remaining >= 0 else {}


def on_battery(msg: Message) -> dict[str, Any]:
    return {"battery_pct": float(msg.battery_remaining)} if msg.battery_remaining >= 0 else {}


def on_mission_current(msg: Message) -> dict[str, Any]:
    changes: dict[str, Any] = {"mission_current": int(msg.seq)}
    total = getattr(msg, "total", 0)
    if total == 65535:          # UINT16_MAX: no mission on the vehicle (0: field not supported)
        changes["mission_count"] = 0
    elif total:
        changes["mission_count"] = int(total)
    return changes


class LoopEnd(Protocol):
    """What the end of the loop needs of the link: its config, this mission's progress, three commands."""

    vehicle_id: str
    config: AsvLinkConfig
    progress: MissionProgress
    finish_note: str
    finished: asyncio.Event

    async def set_servo(self, channel: int, pwm_us: int) -> None: ...

    async def set_mode(self, mode: str) -> None: ...

    async def disarm(self) -> None: ...


async def finish_loop(link: LoopEnd) -> None:
    """ArduRover stays armed in AUTO after "Mission Complete": run the trailing servo items it skipped (the pump
    off), then HOLD + disarm, or say the boat is handed over (``on_complete``)."""
    notes = []
    try:
        for channel, pwm in link.progress.trailing_servos:
            await link.set_servo(channel, pwm)
        if link.progress.trailing_servos:
            notes.append(f"servo items after the last waypoint sent as commands ({len(link.progress.trailing_servos)})")
        if link.config.on_complete == "handover":
            notes.append("the boat is left ARMED in AUTO, station-keeping at the last waypoint; the operator "
                         "has it (on_complete = handover)")
        else:
            await link.set_mode("HOLD")
            await link.disarm()
            notes.append("the ground station put the boat in HOLD and disarmed it")
    except LinkError as exc:
        notes.append(f"but the end-of-loop commands failed ({exc}): the boat may still be armed in AUTO with the "
                     "pump on: take it over")
    link.finish_note = "loop complete: " + "; ".join(notes)
    log.warning("%s: %s", link.vehicle_id, link.finish_note)
    link.finished.set()
