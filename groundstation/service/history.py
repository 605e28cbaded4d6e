"""Read-only views of what happened: events since an id, missions with their progress, tracks."""

from __future__ import annotations

from typing import Any

from groundstation.planning.missions import nav_positions
from groundstation.service.codec import mission_from_json
from groundstation.service.store import Store


class History:
    def __init__(self, store: Store) -> None:
        self.store = store

    def events(self, since: int = 0, limit: int = 1000) -> list[dict[str, Any]]:
        return self.store.events.since(since, limit)

    def missions(self, plan_id: int | None = None, vehicle_id: str | None = None) -> list[dict[str, Any]]:
        return [mission_progress(r) for r in self.store.missions.list(plan_id=plan_id, vehicle_id=vehicle_id)]

    def mission(self, mission_id: int) -> dict[str, Any]:
        """One mission's progress and its waypoints [lat, lon]: as planned and, moved with the drift, as flown."""
        row = self.store.missions.get(mission_id)
        return {**mission_progress(row), "planned_waypoints": _waypoints(row["mission"]),
                "flown_waypoints": _waypoints(row["flown"]) if row.get("flown") else None}

    def track(self, vehicle_id: str, since: float = 0.0) -> list[dict[str, Any]]:
        return self.store.tracks.of(vehicle_id, since)


def mission_progress(row: dict[str, Any]) -> dict[str, Any]:
    count = max(1, int(row["count"]))
    done = 1.0 if row["status"] == "completed" else max(0, int(row["current"])) / count
    return {"id": row["id"], "plan_id": row["plan_id"], "vehicle_id": row["vehicle_id"], "kind": row["kind"],
            "status": row["status"], "progress": min(1.0, done), "current": row["current"], "count": row["count"],
            "updated": row["updated"], "moved_with_drift": row.get("flown") is not None}


def _waypoints(mission_json: dict[str, Any]) -> list[list[float]]:
    return [[lat, lon] for lat, lon in nav_positions(mission_from_json(mission_json).items)]
