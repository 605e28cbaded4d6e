"""What the mock PX4 does every physics step, as PX4's navigator and commander do between messages.

* The mode's setpoint: the mission's (:mod:`~groundstation.sim.px4_run`), Takeoff (climb to the
  takeoff altitude, then Hold), RTL in three phases (climb to ``RTL_RETURN_ALT``, return above home,
  land), Land (descend where it is), Hold (the point it entered Hold at).
* The multicopter model (:mod:`~groundstation.sim.px4_flight`) flown to it, in steps of at most
  ``physics_dt_s`` simulated seconds.
* Landing detection; after ``COM_DISARM_LAND`` on the ground PX4 disarms ("Landing detected",
  "Disarmed by landing"); a landing that ended the mission goes back to Mission mode, a Land to Hold.
* The sprayer's product into the world's spray log and dose map, and the battery's drain.
* Failsafes: GPS lost in an auto mode -> Land; critical battery -> Land; low battery -> RTL (once).
"""

from __future__ import annotations

import enum
import math

from groundstation.sim.px4_flight import Px4Mode, Target
from groundstation.sim.px4_run import ALT_ACCEPT_M
from groundstation.sim.px4_vehicle import Px4Vehicle
from groundstation.sim.transport import DIALECT as mav

LANDED_DISARM_S = 2.0      # COM_DISARM_LAND


class RtlPhase(enum.Enum):
    CLIMB = "climb"
    RETURN = "return"
    LAND = "land"


class Px4Navigator:
    """The physics step of one mock PX4, and what only it keeps: the RTL phase, since when it is on the
    ground, whether the low-battery RTL was done."""

    def __init__(self, vehicle: Px4Vehicle) -> None:
        self.v = vehicle
        self.rtl_phase = RtlPhase.CLIMB
        self.landed_since_s: float | None = None
        self.low_battery_acted = False
        self.sim_last = 0.0

    def on_armed(self) -> None:
        self.landed_since_s = None
        self.low_battery_acted = False

    def start_rtl(self) -> None:
        """RTL begins: climb first, return at once if high enough, land if on the ground."""
        v = self.v
        rtl_alt = v.params.get("RTL_RETURN_ALT")
        if v.landed:
            self.rtl_phase = RtlPhase.LAND
        elif v.model.state.up < rtl_alt - ALT_ACCEPT_M:
            self.rtl_phase = RtlPhase.CLIMB
        else:
            self.rtl_phase = RtlPhase.RETURN

    def advance(self) -> None:
        """Fly from the last step's simulated time to the clock's now."""
        v = self.v
        now = v.world.clock.now()
        elapsed, self.sim_last = now - self.sim_last, now
        steps = max(1, math.ceil(elapsed / v.config.physics_dt_s))
        for _ in range(steps):
            self._step(elapsed / steps)

    def _step(self, dt: float) -> None:
        v = self.v
        if dt <= 0:
            return
        target = self._mode_target() if v.armed else None
        if v.armed:
            v.model.step(dt, target, v.world.wind)
        self._update_landed(target)
        self._spray(dt)
        self._drain_battery(dt)
        self._failsafes()

    def _mode_target(self) -> Target | None:
        v = self.v
        s = v.model.state
        if v.mode == Px4Mode.AUTO_MISSION:
            return v.run.setpoint()
        if v.mode == Px4Mode.AUTO_TAKEOFF:
            return self._takeoff_target()
        if v.mode == Px4Mode.AUTO_RTL:
            return self._rtl_target()
        if v.mode == Px4Mode.AUTO_LAND:
            return Target(s.east, s.north, 0.0, v.speed_mps, descent_profile=True)
        return v.hold

    def _takeoff_target(self) -> Target | None:
        v = self.v
        target = v.hold
        if target is not None and abs(v.model.state.up - target.up) <= 0.3:
            v.enter_hold_point()
            v.set_mode(Px4Mode.AUTO_LOITER)
        return target

    def _rtl_target(self) -> Target:
        v = self.v
        s, (he, hn) = v.model.state, v.home_enu
        rtl_alt = max(v.params.get("RTL_RETURN_ALT"), 0.0)
        if self.rtl_phase == RtlPhase.CLIMB:
            if s.up >= rtl_alt - ALT_ACCEPT_M:
                self.rtl_phase = RtlPhase.RETURN
            return Target(s.east, s.north, rtl_alt, v.speed_mps)
        if self.rtl_phase == RtlPhase.RETURN:
            if s.distance_to(he, hn) <= v.params.get("NAV_ACC_RAD"):
                self.rtl_phase = RtlPhase.LAND
            return Target(he, hn, s.up, v.speed_mps)
        return Target(he, hn, 0.0, v.speed_mps, descent_profile=True)

    def _update_landed(self, target: Target | None) -> None:
        v = self.v
        s = v.model.state
        climbing = target is not None and target.up > 0.05
        was_landed = v.landed
        v.landed = s.up <= 0.05 and not climbing
        if v.landed and not was_landed:
            self.landed_since_s = v.world.clock.now()
        if v.landed and v.armed and self.landed_since_s is not None and not climbing:
            if v.world.clock.now() - self.landed_since_s >= LANDED_DISARM_S:
                s.up, s.vu = 0.0, 0.0  # on the ground (the descent's last step may leave 1e-19 m)
                self._disarm_after_landing()
        if not v.landed:
            self.landed_since_s = None

    def _disarm_after_landing(self) -> None:
        """PX4 disarms; a landing that ended the mission (its RTL item) goes back to Mission, a LAND to Hold."""
        v = self.v
        v.statustext(mav.MAV_SEVERITY_INFO, "Landing detected")
        v.disarm()
        v.statustext(mav.MAV_SEVERITY_INFO, "Disarmed by landing")
        if v.run.rtl_from_mission and v.mode in (Px4Mode.AUTO_RTL, Px4Mode.AUTO_LAND):
            v.run.rtl_from_mission = False
            v.set_mode(Px4Mode.AUTO_MISSION)
        elif v.mode == Px4Mode.AUTO_LAND:
            v.enter_hold_point()
            v.set_mode(Px4Mode.AUTO_LOITER)

    def _drain_battery(self, dt: float) -> None:
        v = self.v
        if not v.armed:
            return
        load = 0.02 if v.landed else v.model.power_factor(v.world.wind)
        v.battery_pct = max(0.0, v.battery_pct - 100.0 * load * dt / v.config.profile.endurance_s)

    def _failsafes(self) -> None:
        v = self.v
        if not v.armed or v.landed:
            return
        if v.faults.gps_lost and v.mode.is_auto and v.mode != Px4Mode.AUTO_LAND:
            v.statustext(mav.MAV_SEVERITY_CRITICAL, "Failsafe activated: no global position, landing")
            v.set_mode(Px4Mode.AUTO_LAND)
        elif v.battery_pct <= v.config.critical_battery_land_pct and v.mode != Px4Mode.AUTO_LAND:
            v.statustext(mav.MAV_SEVERITY_EMERGENCY, "Critical battery level! Landing")
            v.set_mode(Px4Mode.AUTO_LAND)
        elif (v.battery_pct <= v.config.low_battery_rtl_pct and not self.low_battery_acted
              and v.mode not in (Px4Mode.AUTO_RTL, Px4Mode.AUTO_LAND)):
            self.low_battery_acted = True
            v.statustext(mav.MAV_SEVERITY_CRITICAL, "Low battery level! Returning to launch")
            self.start_rtl()
            v.set_mode(Px4Mode.AUTO_RTL)

    def _spray(self, dt: float) -> None:
        v = self.v
        if not (v.sprayer_on and v.armed and not v.landed and v.payload_kg > 0):
            return
        kg = min(v.config.flow_kg_per_s * dt, v.payload_kg)
        v.payload_kg -= kg
        s = v.model.state
        v.world.drop(v.config.vehicle_id, s.east, s.north, s.up, v.swath_width_m(), kg)
