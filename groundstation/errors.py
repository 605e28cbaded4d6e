"""The project's error hierarchy.

Every error says what was wrong and, where it can, what the operator should do.
Library errors are translated at the edge (``raise X(msg) from exc``)::

    GroundStationError
    ├── InputError                  bad operator input (file, parameter, request)
    │   ├── SpillFormatError        unreadable / unknown slick file
    │   ├── GeometryError           empty, invalid, NaN or out-of-range geometry
    │   └── NotFoundError           a requested record (spill, plan, vehicle ...) does not exist
    ├── PlanningError               a plan cannot be made (swath wider than the slick ...)
    │   ├── SafetyError             a plan breaks a safety rule (operating area, altitude, range)
    │   └── UnreachableError        a sortie cannot reach part of the slick (carries the ENU point and numbers)
    ├── PerceptionError             a frame or pose that cannot be used
    │   └── PoseError               NaN pose, altitude <= 0, ray above the horizon
    ├── VideoError                  a stream that cannot be opened / stalled / corrupt
    ├── StateError                  not allowed in the current state (upload an unapproved plan ...)
    └── LinkError                   talking to a vehicle failed
        ├── LinkTimeout             the vehicle did not answer in time
        ├── MissionRejected         the vehicle refused a mission (carries its MISSION_ACK result)
        ├── CommandDenied           the vehicle refused a command (carries its COMMAND_ACK result)
        └── SpacingError            ASV waypoints closer than the allowed spacing
"""

from __future__ import annotations


class GroundStationError(Exception):
    """Base of every error this project raises on purpose."""


class InputError(GroundStationError, ValueError):
    """The operator gave something we cannot use."""


class SpillFormatError(InputError):
    """A slick file is missing, of an unknown format, or unreadable."""


class GeometryError(InputError):
    """A polygon is empty, invalid, not finite, or outside sane ranges."""


class NotFoundError(InputError):
    """A requested record (spill, plan, mission, vehicle) does not exist."""


class StateError(GroundStationError):
    """The operation is not allowed in the current state (e.g. uploading a plan not yet approved)."""


class PlanningError(GroundStationError):
    """No sensible plan exists for these inputs."""


class SafetyError(PlanningError):
    """A plan would break a safety rule; it must not be uploaded."""


class UnreachableError(PlanningError):
    """A UAV sortie cannot reach part of the slick and come back within its endurance.

    Raised by the pure sortie splitter in the plan's ENU metres; the caller that knows the frame
    rewords it in degrees. ``point_enu`` is the first point not reached, ``distance_m`` its distance from
    ``launch_enu``; ``needed_endurance_s`` (same reserve and climb) reaches every leg from there;
    ``reach_m`` is how far a sortie gets today, and a launch point within ``centre_within_m`` of
    ``centre_enu`` reaches every leg (< 0: none does).
    """

    def __init__(self, message: str, point_enu: tuple[float, float], launch_enu: tuple[float, float],
                 distance_m: float, endurance_s: float, needed_endurance_s: float, reach_m: float,
                 centre_enu: tuple[float, float], centre_within_m: float) -> None:
        super().__init__(message)
        self.point_enu, self.launch_enu, self.distance_m = point_enu, launch_enu, distance_m
        self.endurance_s, self.needed_endurance_s, self.reach_m = endurance_s, needed_endurance_s, reach_m
        self.centre_enu, self.centre_within_m = centre_enu, centre_within_m


class PerceptionError(GroundStationError):
    """A frame or its pose cannot be used."""


class PoseError(PerceptionError, ValueError):
    """A pose cannot georeference a pixel (NaN, altitude <= 0, ray above horizon)."""


class VideoError(GroundStationError):
    """A video source cannot be opened, stalled, or returned corrupt data."""


class LinkError(GroundStationError):
    """Talking to a vehicle failed."""

    def __init__(self, message: str, result: str | None = None) -> None:
        super().__init__(message)
        self.result = result


class LinkTimeout(LinkError):
    """The vehicle did not answer within the timeout."""


class MissionRejected(LinkError):
    """The vehicle refused the mission; ``result`` holds its MISSION_ACK / MAVSDK result."""


class CommandDenied(LinkError):
    """The vehicle refused a command; ``result`` holds its COMMAND_ACK / MAVSDK result."""


class SpacingError(LinkError, InputError):
    """ASV waypoints are closer together than the configured minimum spacing."""
