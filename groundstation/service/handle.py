"""One configured vehicle as the service holds it (:class:`VehicleHandle`), and how two missions compare.

Shared by the fleet (which supervises the link and follows the telemetry, ``service/fleet.py``) and the
commands (``service/commands.py``): both import it, neither imports the other's module for it.
"""

from __future__ import annotations

import asyncio
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

from groundstation.links.base import VehicleLink
from groundstation.model import ROAZ_II, STORK_I, GeoPoint, Mission, VehicleProfile, VehicleState
from groundstation.planning.missions import nav_positions
from groundstation.service.codec import state_to_json
from groundstation.service.config import VehicleConfig
from groundstation.service.progress import MissionRun
from groundstation.service.states import LinkStatus

#: States kept per vehicle for the camera's pose interpolation (about 10 s of PX4 telemetry).
RECENT_STATES = 500


def default_profile(config: VehicleConfig) -> VehicleProfile:
    base = STORK_I if config.kind == "uav" else ROAZ_II
    home = None
    if config.home_lat_deg is not None and config.home_lon_deg is not None:
        home = GeoPoint(config.home_lat_deg, config.home_lon_deg, 0.0)
    return replace(base, vehicle_id=config.vehicle_id, home=home)


@dataclass(eq=False)
class VehicleHandle:
    config: VehicleConfig
    profile: VehicleProfile
    link: VehicleLink
    status: LinkStatus = LinkStatus.CONNECTING
    state: VehicleState | None = None
    last_seen: float = 0.0
    mission_id: int | None = None
    last_track: float = 0.0
    task: asyncio.Task[None] | None = field(default=None, repr=False)
    #: (time.monotonic(), state) of the last RECENT_STATES states: the camera's poses are interpolated in it.
    recent: deque[tuple[float, VehicleState]] = field(default_factory=lambda: deque(maxlen=RECENT_STATES),
                                                      repr=False)
    #: Fleet clock time of the last upload moved with the slick's drift (None: not moved).
    moved_at: float | None = None
    paused_at: float | None = None
    resumed_at: float | None = None
    moved_speed_mps: float = 0.0
    #: Held by every command from its state checks to its stored state change (service/commands.py).
    lock: asyncio.Lock = field(default_factory=asyncio.Lock, repr=False)
    #: What this service saw of the mission it started (None: none started, or it ended).
    run: MissionRun | None = None
    #: The command in progress, for the truth after a timeout (commands.py).
    pending: Any = field(default=None, repr=False)
    #: The vehicle's STATUSTEXT last seen (fleet._texts).
    last_text: str = ""
    #: Telemetry time since when the vehicle drives its uploaded mission with no start answered (None: it does not).
    unasked_since: float | None = None

    @property
    def vehicle_id(self) -> str:
        return self.config.vehicle_id

    def mode_heard_at(self) -> float:
        """When the vehicle's mode and arming were last heard: its link's last HEARTBEAT where the link says
        (the ASV link; a position report refreshes the state but not those), else its last telemetry."""
        heartbeat = getattr(self.link, "last_heartbeat", None)
        return float(heartbeat) if isinstance(heartbeat, (int, float)) and heartbeat > 0 else self.last_seen

    def to_api(self, now: float) -> dict[str, Any]:
        base = state_to_json(self.state) if self.state else {"vehicle_id": self.vehicle_id, "kind": self.config.kind}
        base.update(link=self.status.value, last_seen_s=(now - self.last_seen) if self.last_seen else None,
                    mission_id=self.mission_id)
        return base


def same_route(a: Mission, b: Mission, tol_deg: float = 1e-5) -> bool:
    """Whether two missions visit the same positions (a vehicle's copy may add / drop DO items)."""
    pa, pb = nav_positions(a.items), nav_positions(b.items)
    return len(pa) == len(pb) and all(abs(x[0] - y[0]) < tol_deg and abs(x[1] - y[1]) < tol_deg
                                      for x, y in zip(pa, pb))
