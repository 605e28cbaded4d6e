"""Links for configured vehicles: a PX4 UAV over MAVSDK, an ArduPilot / PX4 boat over pymavlink.

The UAV's link runs in its own supervised process by default (``links/isolated.py``; ``isolated = false``
under the vehicle's ``[[vehicles]]`` runs it in the service's process): MAVSDK 4 runs in-process, and a
crash of it must not take the service and the other vehicle down.

URLs: UAV - any MAVSDK connection URL (``udpin://0.0.0.0:14540`` for PX4 SITL / a telemetry
radio bridge); ASV - ``udpin:HOST:PORT`` to listen like a GCS (default ``udpin:0.0.0.0:14541``)
or ``udpout:HOST:PORT`` to send to the boat first.
"""

from __future__ import annotations

from typing import Any

from groundstation.errors import InputError
from groundstation.service.config import VehicleConfig


def _host_port(text: str, url: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    try:
        return host or "0.0.0.0", int(port)
    except ValueError:
        raise InputError(f"vehicle URL {url!r} needs HOST:PORT, e.g. udpin:0.0.0.0:14541") from None


def make_link(vehicle: VehicleConfig) -> Any:
    if vehicle.kind == "uav":
        url = vehicle.url or "udpin://0.0.0.0:14540"
        if vehicle.isolated:
            from groundstation.links.isolated import IsolatedLink

            return IsolatedLink(vehicle.vehicle_id, "uav", "groundstation.links.px4:Px4Link",
                                {"vehicle_id": vehicle.vehicle_id, "url": url})
        from groundstation.links.px4 import Px4Link

        return Px4Link(vehicle.vehicle_id, url)
    from groundstation.links.asv import AsvLink, AsvLinkConfig
    from groundstation.links.asv_signing import signing_options

    url = vehicle.url or "udpin:0.0.0.0:14541"
    scheme, _, rest = url.partition(":")
    rest = rest.lstrip("/")
    extra = signing_options(vehicle.signing_key, vehicle.signing_key_file)
    if vehicle.pump_channel is not None:
        extra["pump_servo"] = vehicle.pump_channel
    if scheme == "udpin":
        return AsvLink(vehicle.vehicle_id, AsvLinkConfig(listen=_host_port(rest, url), **extra))
    if scheme == "udpout":
        return AsvLink(vehicle.vehicle_id, AsvLinkConfig(listen=("0.0.0.0", 0), remote=_host_port(rest, url), **extra))
    raise InputError(f"ASV URL {url!r}: use udpin:HOST:PORT (listen) or udpout:HOST:PORT (send to the boat)")
