"""What the vehicle's telemetry says about the mission this service started: progress, end, failsafes.

A :class:`MissionRun` is made when the service starts a mission it uploaded (its id, item count
and the vehicle's kind) and sees every later telemetry state. It judges only from what it saw
since the start, so a new mission is never judged from the previous one's ``mission_current``
(sortie 2 of 25 items "completed" at once because the vehicle still said 32 from sortie 1):

* a state is about this mission only when the vehicle's item count is this mission's (or unknown);
* progress counts once the vehicle was seen at an item before the end (``low_seen``);
* a UAV sortie is completed the way PX4 ends one: the current item reached the RTL item
  (``count - 1``; the project's older mock says ``count``), after it was seen flying this run,
  and the vehicle is now disarmed (landed). PX4 then puts the mode back to Mission; that is
  not required, so an autopilot that stays in RTL / LAND once disarmed ends the same way;
* an ASV mission is completed when the current item passes the last one (ArduPilot counts the
  home item 0, so the last item's seq is ``count``), after it was seen armed and under way.

Failsafes (:meth:`MissionRun.failsafes`) are what the vehicle did that this service did not
command: an RTL / LAND / HOLD it switched to by itself before the end, a disarm in flight, a
position that went away (GPS lost), a battery below ``low_battery_pct``, a geofence breach the vehicle
reported in a STATUSTEXT (:meth:`MissionRun.vehicle_text`). Pure: no I/O here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from groundstation.model import VehicleState

#: Modes in which a vehicle is flying / driving a mission, by the names the links report.
MISSION_MODES = frozenset({"MISSION", "AUTO"})
#: Modes a vehicle may switch to by itself (a failsafe) that stop the mission.
FAILSAFE_MODES = frozenset({"RETURN_TO_LAUNCH", "RTL", "LAND", "HOLD", "SMART_RTL", "LOITER"})
#: Above this relative altitude (m) a UAV counts as flying.
AIRBORNE_M = 1.0
#: At or below this battery level (%) it is an alert, and no mission is started or resumed.
LOW_BATTERY_PCT = 20.0


@dataclass(frozen=True)
class Failsafe:
    """Something the vehicle did by itself; ``interrupts``: the mission cannot go on as planned."""

    kind: str            # "mode", "disarm", "gps", "battery"
    message: str
    interrupts: bool


@dataclass
class MissionRun:
    """What this service saw of one mission since it started it (see the module's docstring)."""

    mission_id: int
    count: int
    kind: str
    low_battery_pct: float = LOW_BATTERY_PCT
    armed_seen: bool = False
    flying_seen: bool = False
    low_seen: bool = False
    current: int = -1
    #: The mode this service last commanded (``None``: the mission itself); a switch to it is no failsafe.
    commanded_mode: str | None = None
    #: Telemetry seconds a self-chosen mode must last before it is called a failsafe.
    settle_s: float = 3.0
    _suspect: tuple[str, float, int] | None = field(default=None, repr=False)
    #: Made after a restart / reconnect for a mission stored as running: the first state decides (catch_up).
    recovering: bool = False
    _first_at: float | None = field(default=None, repr=False)
    _last: VehicleState | None = field(default=None, repr=False)
    _reported: set[str] = field(default_factory=set, repr=False)

    @property
    def end_index(self) -> int:
        """The current item at which the vehicle has done its last mission item (see the module's docstring)."""
        return self.count - 1 if self.kind == "uav" else self.count

    def about_this_mission(self, state: VehicleState) -> bool:
        return state.mission_count in (0, self.count) and 0 <= state.mission_current <= self.count

    def observe(self, state: VehicleState) -> bool:
        """Take one telemetry state; True when the mission has now ended as planned (completed)."""
        if state.armed:
            self.armed_seen = True
            if self.kind != "uav" or (math.isfinite(state.alt_m) and state.alt_m > AIRBORNE_M):
                self.flying_seen = True
        if self.about_this_mission(state):
            if state.mission_current < self.end_index:
                self.low_seen = True
            if self.low_seen:
                self.current = state.mission_current
        return self.finished(state)

    def finished(self, state: VehicleState) -> bool:
        at_end = self.low_seen and self.current >= self.end_index
        if not (at_end and self.flying_seen):
            return False
        return not state.armed if self.kind == "uav" else True

    def catch_up(self, state: VehicleState, stored_current: int) -> tuple[str, str] | None:
        """After a restart: the first state of a mission stored as running says how it went while nobody
        watched. ``("completed" | "interrupted", why)``, or None when it goes on (followed from here);
        ``("wait", why)`` until the telemetry is complete (mode, item) for ``settle_s``.
        Nothing counts as flown that the vehicle does not show: a UAV is done only when it is disarmed at its
        RTL item (PX4 keeps the current item there after landing); disarmed before it, the sortie stopped."""
        if self._first_at is None:
            self._first_at = state.time_s
        if state.mode == "UNKNOWN" or state.mission_current < 0 or state.time_s - self._first_at < self.settle_s:
            return "wait", "the vehicle's telemetry is not complete yet"   # a link's first states lack fields
        self.recovering = False
        ours = self.about_this_mission(state)
        current = state.mission_current if ours else -1
        if self.kind == "uav" and not state.armed:
            if current >= self.end_index:
                self.current = current
                return "completed", (f"ended while the service was down: the vehicle is landed and disarmed at its "
                                     f"RTL item ({current} of {self.count})")
            return "interrupted", (f"the vehicle is disarmed on the ground at item {current} of {self.count}: the "
                                   "sortie stopped while the service was down; not counted as flown")
        if self.kind != "uav" and current >= self.end_index:
            self.current = current
            return "completed", f"ended while the service was down (at item {current} of {self.count})"
        self.armed_seen = state.armed
        self.flying_seen = state.armed and (self.kind != "uav" or (math.isfinite(state.alt_m) and state.alt_m > AIRBORNE_M))
        self.low_seen = 0 <= current < self.end_index or 0 <= stored_current < self.end_index
        self.current = max(current, stored_current)
        self._last = state
        return None

    def vehicle_text(self, text: str) -> list[Failsafe]:
        """A STATUSTEXT the vehicle sent while this mission ran: a geofence breach is an alert (once per run);
        the action the vehicle then takes (RTL / LAND / HOLD) is a mode failsafe of its own."""
        if not fence_breach(text) or "geofence" in self._reported:
            return []
        self._reported.add("geofence")
        return [Failsafe("geofence", f"breached its geofence (vehicle says {text!r})", False)]

    @property
    def fence_breached(self) -> bool:
        return "geofence" in self._reported

    @property
    def progress(self) -> float:
        return min(1.0, max(0, self.current) / max(1, self.count))

    def failsafes(self, state: VehicleState) -> list[Failsafe]:
        """What the vehicle did by itself since the last state (each kind reported once per run).

        A switch to RTL / LAND / HOLD is held back for ``settle_s`` of telemetry time: the mission's own
        RTL item may show its mode before its item number, and is no failsafe once the item arrives."""
        last, self._last = self._last, state
        found: list[Failsafe] = []
        if last is None:
            return found
        ending = self.low_seen and self.current >= self.end_index
        flying_modes = MISSION_MODES | {self.commanded_mode}
        if state.mode != last.mode and state.mode in FAILSAFE_MODES and state.mode != self.commanded_mode \
                and last.mode in flying_modes and last.armed and not ending:
            self._suspect = (state.mode, state.time_s, self.current)
        landed = last.armed and not state.armed
        if self._suspect is not None:
            mode, since, at = self._suspect
            if not ending and state.mode != mode and state.mode in FAILSAFE_MODES and \
                    state.mode != self.commanded_mode:
                mode = state.mode              # one failsafe going on (PX4: Hold for COM_FAIL_ACT_T, then RTL)
                self._suspect = (mode, since, at)
            if ending or (state.mode != mode and not landed):
                self._suspect = None
            elif state.time_s - since >= self.settle_s or landed:    # it landed in the mode it chose
                self._suspect = None
                found.append(Failsafe("mode", f"switched to {mode} by itself at item {at} of {self.count} "
                                              "(not commanded by this ground station)", True))
        if landed and not ending and not found and "mode" not in self._reported:
            if self.kind == "uav" and math.isfinite(last.alt_m) and last.alt_m > AIRBORNE_M:
                found.append(Failsafe("disarm", f"disarmed in flight at {last.alt_m:.1f} m, item {self.current} "
                                                f"of {self.count}", True))
            elif self.kind != "uav" and last.mode in MISSION_MODES:
                found.append(Failsafe("disarm", f"disarmed while driving its mission (mode {last.mode}), item "
                                                f"{self.current} of {self.count}", True))
        had_fix = math.isfinite(last.lat_deg) and math.isfinite(last.lon_deg)
        if had_fix and not (math.isfinite(state.lat_deg) and math.isfinite(state.lon_deg)):
            found.append(Failsafe("gps", "lost its position (no GPS fix)", False))
        if math.isfinite(state.battery_pct) and state.battery_pct <= self.low_battery_pct and (
                not math.isfinite(last.battery_pct) or last.battery_pct > self.low_battery_pct):
            found.append(Failsafe("battery", f"battery low: {state.battery_pct:.0f} % "
                                             f"(alert at {self.low_battery_pct:.0f} %)", False))
        fresh = [f for f in found if f.kind not in self._reported]
        self._reported.update(f.kind for f in fresh)
        return fresh


def fence_breach(text: str) -> bool:
    """Whether a vehicle's STATUSTEXT reports a geofence breach: PX4 v1.16's health check says "Geofence:
    exceeding maximum distance to Home" (or "... altitude above Home", "... approaching or outside geofence")
    and then takes GF_ACTION; ArduPilot says "Fence Breached" / "Fence breach"."""
    low = text.lower()
    return "geofence" in low and "requires" not in low or "fence breach" in low


def unfit_to_go(state: VehicleState | None, resuming: bool) -> str | None:
    """Why the vehicle's own state says a mission should not be started (no position) or resumed (no position,
    battery low: the vehicle's own failsafe brought it back) now; None: nothing. Arming on a low battery is
    the autopilot's to refuse (PX4: "Arming denied: low battery")."""
    if state is None:
        return None
    if not (math.isfinite(state.lat_deg) and math.isfinite(state.lon_deg)):
        return "it has no position (no GPS fix): it cannot fly or drive a mission"
    if resuming and math.isfinite(state.battery_pct) and state.battery_pct <= LOW_BATTERY_PCT:
        return (f"its battery is at {state.battery_pct:.0f} % (at or below {LOW_BATTERY_PCT:.0f} %): bring it back "
                "and recharge it")
    return None


def on_the_ground(state: VehicleState | None) -> bool:
    """A UAV that is disarmed (PX4 disarms after landing): it cannot resume or hold a mission."""
    return state is not None and not state.armed
