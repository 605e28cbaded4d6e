"""How the mock PX4 flies its mission, item by item, as PX4 v1.16's navigator does (measured on PX4 SITL).

* The current item (MISSION_CURRENT) is always a position item: once a waypoint is reached, the DO
  items after it run at once and the next waypoint becomes current, so MISSION_CURRENT skips DO
  items (0, 2, 4 ... for waypoint / DO / waypoint ...).
* MISSION_ITEM_REACHED names the last item done: the DO item's seq when DO items followed the
  waypoint, the waypoint's otherwise; PX4 repeats it (:mod:`~groundstation.sim.px4_telemetry`
  resends it once a simulated second while armed).
* A RETURN_TO_LAUNCH item becomes current and switches the mode to RTL; it is never reported
  reached. After landing PX4 disarms and the mode goes back to Mission; the current item stays at
  the RTL item (count - 1). Started again, PX4 goes on from there (straight into RTL).
* A mission without an RTL item ends at its last waypoint: reached, current stays there, the
  vehicle holds in Mission mode.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from groundstation.sim.px4_flight import Px4Mode, Target
from groundstation.sim.px4_items import StoredItem
from groundstation.sim.px4_vehicle import Px4Vehicle
from groundstation.sim.transport import DIALECT as mav

ALT_ACCEPT_M = 0.8         # NAV_MC_ALT_RAD


class MissionState(enum.IntEnum):
    """Where the mock is in its mission (its own bookkeeping; PX4 v1.16 sends 0 in MISSION_CURRENT)."""

    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


@dataclass
class MissionRun:
    """The mission being flown by one mock PX4."""

    v: Px4Vehicle
    state: MissionState = MissionState.NO_MISSION
    climb_first: bool = False
    hold_until_s: float = 0.0
    target: Target | None = None
    jumps_done: dict[int, int] = field(default_factory=dict)
    #: The item MISSION_ITEM_REACHED reports (repeated), None before the first.
    last_reached: int | None = None
    #: The RTL under way came from the mission's RTL item (after landing the mode goes back to Mission).
    rtl_from_mission: bool = False

    # ------------------------------------------------------------------ events
    def replaced(self) -> None:
        """A new mission was stored (the current item is the manager's)."""
        self.state = MissionState.NOT_STARTED if self.v.mission.mission else MissionState.NO_MISSION
        self.target, self.hold_until_s, self.last_reached = None, 0.0, None
        self.jumps_done.clear()

    def current_set(self) -> None:
        self.target = None
        if self.state == MissionState.COMPLETE:
            self.state = MissionState.NOT_STARTED

    def start(self) -> None:
        """Mission mode entered: go on from the current item (PX4 does not rewind a finished mission)."""
        if not self.v.mission.mission:
            self.state = MissionState.NO_MISSION
            return
        self.state = MissionState.ACTIVE
        self.target = None
        self.climb_first = self.v.landed

    # ------------------------------------------------------------------ flying
    def _current_item(self) -> StoredItem | None:
        items, seq = self.v.mission.mission, self.v.mission.current_seq
        return items[seq] if 0 <= seq < len(items) else None

    def setpoint(self) -> Target | None:
        """The setpoint in AUTO_MISSION; runs DO items and reached checks."""
        v = self.v
        if self.state != MissionState.ACTIVE:
            return v.hold
        item = self._current_item()
        if item is None:
            self._finish()
            return v.hold
        if not item.is_global:  # started on a DO item (or a jump landed on one)
            self._run_do_items(v.mission.current_seq)
            return v.hold if self.state != MissionState.ACTIVE or v.mode != Px4Mode.AUTO_MISSION else self.setpoint()
        return self._fly(item)

    def _fly(self, item: StoredItem) -> Target | None:
        v = self.v
        if self.target is None:
            self.target = self._nav_target(item)
        target = self.target
        if self.climb_first:  # started on the ground: climb straight up to the item's altitude first
            s = v.model.state
            if abs(s.up - target.up) > ALT_ACCEPT_M and item.command != mav.MAV_CMD_NAV_LAND:
                return Target(s.east, s.north, target.up, v.speed_mps)
            self.climb_first = False
        if not self._nav_reached(item, target):
            return target
        now = v.world.clock.now()
        if self.hold_until_s == 0.0 and item.param1 > 0 and item.command == mav.MAV_CMD_NAV_WAYPOINT:
            self.hold_until_s = now + item.param1
        if now < self.hold_until_s:
            return target
        self.target, self.hold_until_s = None, 0.0
        self._run_do_items(v.mission.current_seq + 1, reached=v.mission.current_seq)
        return target if self.state == MissionState.ACTIVE else v.hold

    def _run_do_items(self, seq: int, reached: int | None = None) -> None:
        """Run the DO items from ``seq`` on, up to the next position item, which becomes current."""
        v, items = self.v, self.v.mission.mission
        for _ in range(len(items) + 1):
            if seq >= len(items):
                self._report_reached(reached)
                self._finish()
                return
            item = items[seq]
            if item.is_global:
                break
            if item.command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._report_reached(reached)
                self._set_current(seq)
                self.state, self.rtl_from_mission = MissionState.COMPLETE, True
                v.start_rtl()
                v.set_mode(Px4Mode.AUTO_RTL)
                return
            if item.command == mav.MAV_CMD_DO_JUMP:
                jump_to = self._jump(seq, item)
                if jump_to is not None:
                    seq = jump_to
                    continue
            else:
                v.do_item(item)
            reached, seq = seq, seq + 1
        self._report_reached(reached)
        self._set_current(seq)

    def _set_current(self, seq: int) -> None:
        if seq != self.v.mission.current_seq:
            self.v.mission.set_current(seq)
            self.v.telemetry.send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    def _report_reached(self, seq: int | None) -> None:
        if seq is None:
            return
        self.last_reached = seq
        self.v.reached_log.append(seq)
        self.v.telemetry.send(mav.MAVLINK_MSG_ID_MISSION_ITEM_REACHED)

    def _jump(self, seq: int, item: StoredItem) -> int | None:
        done = self.jumps_done.get(seq, 0)
        target = int(item.param1) if math.isfinite(item.param1) else -1
        repeat = int(item.param2) if math.isfinite(item.param2) else 0
        if done >= repeat or not 0 <= target < len(self.v.mission.mission):
            return None
        self.jumps_done[seq] = done + 1
        return target

    def _finish(self) -> None:
        if self.state != MissionState.COMPLETE:
            self.state = MissionState.COMPLETE
            self.v.enter_hold_point()
            self.v.telemetry.send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    # ------------------------------------------------------------------ geometry
    def _item_enu_up(self, item: StoredItem) -> tuple[float, float, float]:
        v = self.v
        s = v.model.state
        east, north = v.to_enu(item.x, item.y) if math.isfinite(item.x) and math.isfinite(item.y) else (
            s.east, s.north)
        up = item.z if item.relative_alt else item.z - v.home_amsl_m
        return east, north, (up if math.isfinite(up) else s.up)

    def _nav_target(self, item: StoredItem) -> Target:
        east, north, up = self._item_enu_up(item)
        s, speed = self.v.model.state, self.v.speed_mps
        if item.command in (mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_VTOL_TAKEOFF):
            return Target(s.east, s.north, up, speed)
        if item.command == mav.MAV_CMD_NAV_LAND:
            return Target(east, north, 0.0, speed, descent_profile=True)
        return Target(east, north, up, speed)

    def _acceptance_radius(self, item: StoredItem) -> float:
        if item.command == mav.MAV_CMD_NAV_WAYPOINT and item.param2 > 0:
            return item.param2
        return self.v.params.get("NAV_ACC_RAD")

    def _nav_reached(self, item: StoredItem, target: Target) -> bool:
        s = self.v.model.state
        if item.command == mav.MAV_CMD_NAV_LAND:
            return self.v.landed
        if item.command == mav.MAV_CMD_NAV_LOITER_UNLIM:
            return False
        close = s.distance_to(target.east, target.north) <= self._acceptance_radius(item)
        return close and abs(s.up - target.up) <= ALT_ACCEPT_M
