"""What one mock PX4 is told when it starts (:class:`Px4Config`) and the faults it can be given (:class:`Px4Faults`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from groundstation.geo import LEIXOES_LAT, LEIXOES_LON
from groundstation.model import STORK_I, GeoPoint, VehicleProfile
from groundstation.sim.px4_mission import MissionFaults
from groundstation.sim.transport import Address, LinkFaults


@dataclass
class Px4Faults:
    """Faults on demand; every field can change while the mock runs.

    ``command_results``: MAV_CMD -> MAV_RESULT answered instead of executing (e.g. deny arming:
    ``{400: MAV_RESULT_DENIED}``); ``ignore_commands``: MAV_CMDs never answered; ``gps_lost``:
    no fix, no global position (PX4 lands when flying in an auto mode, refuses to arm);
    ``link`` and ``mission``: see :class:`LinkFaults` and :class:`MissionFaults`.
    """

    command_results: dict[int, int] = field(default_factory=dict)
    ignore_commands: set[int] = field(default_factory=set)
    gps_lost: bool = False
    link: LinkFaults = field(default_factory=LinkFaults)
    mission: MissionFaults = field(default_factory=MissionFaults)


@dataclass(frozen=True)
class Px4Config:
    """Identity, addresses and vehicle of one mock PX4. ``bind`` port 0 = any free port (PX4 SITL: 14580)."""

    vehicle_id: str = "uav1"
    system_id: int = 1
    component_id: int = 1
    target: Address = ("127.0.0.1", 14540)
    bind: Address = ("127.0.0.1", 0)
    home: GeoPoint = GeoPoint(LEIXOES_LAT, LEIXOES_LON, 0.0)
    profile: VehicleProfile = STORK_I
    signing_key: bytes | None = None
    battery_pct: float = 100.0
    low_battery_rtl_pct: float = 15.0
    critical_battery_land_pct: float = 5.0
    flow_kg_per_s: float = 0.05
    nozzle_half_angle_deg: float = 30.0
    sprayer_actuator: int = 1
    #: Telemetry: each stream at most this many messages per wall second (PX4's rates are kept up to it).
    max_stream_hz: float = 200.0
    #: Send "Preflight: GPS Vertical Pos Drift too high" once at start, the transient text PX4 can give
    #: while its EKF settles (a client must not quote it as the reason of a later refusal).
    startup_gps_drift_text: bool = True
    physics_dt_s: float = 0.1
