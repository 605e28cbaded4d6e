"""What the parts of the mock PX4 see of the vehicle: one :class:`Px4Vehicle` protocol.

:class:`~groundstation.sim.px4.MockPX4` composes its parts - the command handlers
(:mod:`~groundstation.sim.px4_commands`), the mission run (:mod:`~groundstation.sim.px4_run`), the
physics step (:mod:`~groundstation.sim.px4_navigator`) and the telemetry streams
(:mod:`~groundstation.sim.px4_telemetry`) - and hands each itself. The parts know it only through
this protocol, so the arrows point one way: the vehicle imports its parts, no part imports the vehicle.
"""

from __future__ import annotations

from typing import Protocol

from groundstation.model import GeoPoint
from groundstation.sim.px4_config import Px4Config, Px4Faults
from groundstation.sim.px4_flight import Multicopter, Px4Mode, Target
from groundstation.sim.px4_items import StoredItem
from groundstation.sim.px4_mission import Px4MissionManager
from groundstation.sim.px4_params import Px4Params
from groundstation.sim.transport import MavlinkEndpoint
from groundstation.sim.world import World


class TelemetrySink(Protocol):
    """The vehicle's telemetry streams, as the other parts use them."""

    def send(self, msg_id: int) -> None: ...

    def knows(self, msg_id: int) -> bool: ...

    def set_interval(self, msg_id: int, interval_us: float) -> None: ...


class MissionProgress(Protocol):
    """The mission being flown, as the physics step and the telemetry use it."""

    last_reached: int | None
    rtl_from_mission: bool

    def setpoint(self) -> Target | None: ...


class Px4Vehicle(Protocol):
    """One mock PX4's state and the actions its parts ask of it."""

    config: Px4Config
    faults: Px4Faults
    world: World
    endpoint: MavlinkEndpoint
    mission: Px4MissionManager
    model: Multicopter
    params: Px4Params
    mode: Px4Mode
    armed: bool
    landed: bool
    sprayer_on: bool
    battery_pct: float
    payload_kg: float
    speed_mps: float
    hold: Target | None
    takeoff_alt_m: float | None
    home_enu: tuple[float, float]
    reached_log: list[int]
    commands_received: list[int]

    @property
    def home_amsl_m(self) -> float: ...

    @property
    def telemetry(self) -> TelemetrySink: ...

    @property
    def run(self) -> MissionProgress: ...

    # -- geometry
    def to_enu(self, lat: float, lon: float) -> tuple[float, float]: ...

    def position_wgs84(self) -> GeoPoint: ...

    # -- messages out
    def statustext(self, severity: int, text: str, tab: bool = True) -> None: ...

    def hold_texts(self) -> None: ...

    def release_texts(self) -> None: ...

    def landed_state(self) -> int: ...

    # -- arming and modes
    def arm_refusal(self) -> str | None: ...

    def arm(self, force: bool = False, announce: str = ...) -> int: ...

    def disarm(self, force: bool = False) -> int: ...

    def request_mode(self, mode: Px4Mode) -> int: ...

    def set_mode(self, mode: Px4Mode) -> None: ...

    def mission_valid(self) -> bool: ...

    def enter_hold_point(self) -> None: ...

    def start_rtl(self) -> None: ...

    # -- mission items and the sprayer
    def do_item(self, item: StoredItem) -> None: ...

    def apply_actuators(self, params: tuple[float, ...]) -> None: ...

    def swath_width_m(self) -> float: ...
