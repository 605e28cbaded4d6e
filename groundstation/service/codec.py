"""JSON shapes of the service's records: missions, spills and vehicle states.

Plain conversions between the frozen model types and what the store and the API hold;
NaN becomes ``None`` on the way out and back on the way in.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, fields
from typing import Any

from shapely.geometry import MultiPolygon, mapping, shape

from groundstation.errors import InputError
from groundstation.geo import LocalFrame
from groundstation.model import NAN, GeoPoint, Mission, MissionItem, Spill, VehicleState

_PARAMS = tuple(f"param{i}" for i in range(1, 8))


class RawJSON(str):
    """Text that is already JSON (a stored GeoJSON column): :func:`dumps` splices it in unparsed."""


def dumps(data: Any) -> str:
    """``json.dumps`` that copies :class:`RawJSON` fragments as they are (no decode / re-encode)."""
    raws: list[str] = []

    def walk(value: Any) -> Any:
        if isinstance(value, RawJSON):
            raws.append(value)
            return f"\x00{len(raws) - 1}\x00"
        if isinstance(value, dict):
            return {k: walk(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [walk(v) for v in value]
        return value

    text = json.dumps(walk(data), ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    for i, raw in enumerate(raws):
        text = text.replace(f'"\\u0000{i}\\u0000"', raw, 1)
    return text


def _num(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _nan(value: float | None) -> float:
    return NAN if value is None else float(value)


def mission_to_json(mission: Mission) -> dict[str, Any]:
    return {
        "vehicle_id": mission.vehicle_id,
        "kind": mission.kind,
        "home": asdict(mission.home),
        "items": [{"command": int(i.command), "frame": int(i.frame), "autocontinue": i.autocontinue,
                   **{p: _num(getattr(i, p)) for p in _PARAMS}} for i in mission.items],
    }


def mission_from_json(data: dict[str, Any]) -> Mission:
    try:
        items = tuple(MissionItem(command=int(i["command"]), frame=int(i["frame"]),
                                  autocontinue=bool(i.get("autocontinue", True)),
                                  **{p: _nan(i.get(p)) for p in _PARAMS}) for i in data["items"])
        return Mission(vehicle_id=str(data["vehicle_id"]), kind=data["kind"], home=GeoPoint(**data["home"]),
                       items=items)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"a stored mission is malformed ({exc}); plan it again") from exc


def flown_mission(row: dict[str, Any]) -> Mission:
    """A stored mission row's mission as last uploaded: moved with the drift when it was, else as planned."""
    return mission_from_json(row.get("flown") or row["mission"])


def spill_geojson(spill: Spill) -> dict[str, Any]:
    """The spill as a WGS84 FeatureCollection with one ``slick`` feature."""
    wgs = spill.frame.geom_to_wgs84(spill.geometry)
    return {"type": "FeatureCollection", "features": [{
        "type": "Feature", "geometry": mapping(wgs),
        "properties": {"layer": "slick", "kind": "slick", "name": spill.name, "source": spill.source,
                       "area_m2": spill.area_m2, "confidence": list(spill.confidence)},
    }]}


def spill_from_row(row: dict[str, Any]) -> Spill:
    """A stored spill back in its own ENU frame."""
    frame = LocalFrame(row["frame_lat"], row["frame_lon"])
    feature = row["geojson"]["features"][0]
    geom = frame.geom_to_enu(shape(feature["geometry"]))
    if not isinstance(geom, MultiPolygon):
        geom = MultiPolygon([geom])
    return Spill(geometry=geom, frame=frame, name=row["name"], source=row["source"],
                 confidence=tuple(feature["properties"].get("confidence", ())))


def spill_to_api(row: dict[str, Any]) -> dict[str, Any]:
    return {k: row[k] for k in ("id", "name", "source", "area_m2", "created", "geojson")}


def state_to_json(state: VehicleState) -> dict[str, Any]:
    return {f.name: (_num(v) if isinstance(v := getattr(state, f.name), float) else v) for f in fields(state)}
