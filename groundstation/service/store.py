"""SQLite persistence: spills, plans, missions, uploads, events, downsampled tracks and the operation.

One file, WAL journal, numbered schema migrations (``PRAGMA user_version``) applied at open.
Every write commits before it returns, so whatever the service has acknowledged survives a
``kill -9``. The store keeps no state of its own besides the connection; each resource has a
small repository sharing it (``store.spills``, ``store.plans`` ...). Rows come back as plain dicts.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from groundstation.errors import InputError, NotFoundError
from groundstation.service.codec import RawJSON

#: Migration n brings the schema from version n to n + 1. Append only; never edit a released one.
MIGRATIONS: tuple[str, ...] = (
    """
    CREATE TABLE spills (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        name TEXT NOT NULL, source TEXT NOT NULL, created REAL NOT NULL,
        frame_lat REAL NOT NULL, frame_lon REAL NOT NULL, area_m2 REAL NOT NULL,
        geojson TEXT NOT NULL
    );
    CREATE TABLE plans (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        spill_id INTEGER NOT NULL REFERENCES spills(id),
        status TEXT NOT NULL, created REAL NOT NULL, updated REAL NOT NULL,
        params TEXT NOT NULL, geojson TEXT NOT NULL, report TEXT NOT NULL
    );
    CREATE TABLE missions (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        plan_id INTEGER NOT NULL REFERENCES plans(id),
        vehicle_id TEXT NOT NULL, kind TEXT NOT NULL, status TEXT NOT NULL,
        current INTEGER NOT NULL DEFAULT -1, count INTEGER NOT NULL,
        mission TEXT NOT NULL, created REAL NOT NULL, updated REAL NOT NULL
    );
    CREATE INDEX missions_vehicle ON missions(vehicle_id, id);
    CREATE TABLE uploads (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        mission_id INTEGER NOT NULL REFERENCES missions(id),
        vehicle_id TEXT NOT NULL, time REAL NOT NULL, who TEXT NOT NULL,
        ok INTEGER NOT NULL, message TEXT NOT NULL
    );
    CREATE TABLE events (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        time REAL NOT NULL, kind TEXT NOT NULL, vehicle_id TEXT, message TEXT NOT NULL,
        who TEXT, data TEXT
    );
    CREATE TABLE tracks (
        vehicle_id TEXT NOT NULL, time REAL NOT NULL,
        lat REAL NOT NULL, lon REAL NOT NULL, alt REAL NOT NULL, sprayer INTEGER NOT NULL
    );
    CREATE INDEX tracks_vehicle ON tracks(vehicle_id, time);
    """,
    # 2: the KML export is made with the plan (it needs the planner's objects, which are not stored)
    """
    ALTER TABLE plans ADD COLUMN kml TEXT NOT NULL DEFAULT '';
    """,
    # 3: the mission as last uploaded, when it differs from the plan's (moved with the slick's drift)
    """
    ALTER TABLE missions ADD COLUMN flown TEXT;
    """,
    # 4: the operation's state machine (one row), so a restart continues it
    """
    CREATE TABLE operation (
        id INTEGER PRIMARY KEY CHECK (id = 1),
        state TEXT NOT NULL, updated REAL NOT NULL, data TEXT NOT NULL
    );
    """,
)


class Database:
    """The SQLite connection, migrated at open; thread-safe through one lock."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if str(path) != ":memory:":
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self._conn = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None)
        self._conn.row_factory = sqlite3.Row
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=NORMAL")
        self._conn.execute("PRAGMA foreign_keys=ON")
        self._conn.execute("PRAGMA busy_timeout=5000")
        self.migrate()

    @property
    def schema_version(self) -> int:
        return int(self._conn.execute("PRAGMA user_version").fetchone()[0])

    def migrate(self) -> None:
        with self._lock:
            version = self.schema_version
            if version > len(MIGRATIONS):
                raise InputError(f"database {self.path} has schema version {version}, newer than this "
                                 f"program ({len(MIGRATIONS)}); upgrade groundstation or use another data dir")
            for n in range(version, len(MIGRATIONS)):
                self._conn.executescript(f"BEGIN; {MIGRATIONS[n]}; PRAGMA user_version = {n + 1}; COMMIT;")

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._conn.execute("BEGIN IMMEDIATE")
            try:
                yield self._conn
            except BaseException:
                self._conn.execute("ROLLBACK")
                raise
            self._conn.execute("COMMIT")

    def query(self, sql: str, args: Sequence[Any] = ()) -> list[dict[str, Any]]:
        with self._lock:
            return [dict(r) for r in self._conn.execute(sql, args).fetchall()]

    def insert(self, sql: str, args: Sequence[Any]) -> int:
        with self.transaction() as conn:
            return int(conn.execute(sql, args).lastrowid or 0)

    def execute(self, sql: str, args: Sequence[Any] = ()) -> int:
        with self.transaction() as conn:
            return int(conn.execute(sql, args).rowcount)

    def close(self) -> None:
        with self._lock:
            self._conn.close()


def _json_fields(row: dict[str, Any], *names: str, raw: tuple[str, ...] = ()) -> dict[str, Any]:
    """Decode JSON columns; those in ``raw`` stay text, marked :class:`RawJSON` for the API's encoder."""
    for name in names:
        if row.get(name) is not None:
            row[name] = RawJSON(row[name]) if name in raw else json.loads(row[name])
    return row


def _one(rows: list[dict[str, Any]], what: str, key: object) -> dict[str, Any]:
    if not rows:
        raise NotFoundError(f"{what} {key} does not exist")
    return rows[0]


class Spills:
    def __init__(self, db: Database) -> None:
        self.db = db

    def add(self, name: str, source: str, frame_lat: float, frame_lon: float, area_m2: float,
            geojson: dict[str, Any]) -> int:
        return self.db.insert(
            "INSERT INTO spills(name, source, created, frame_lat, frame_lon, area_m2, geojson) VALUES (?,?,?,?,?,?,?)",
            (name, source, time.time(), frame_lat, frame_lon, area_m2, json.dumps(geojson)))

    def get(self, spill_id: int, raw: bool = False) -> dict[str, Any]:
        return _json_fields(_one(self.db.query("SELECT * FROM spills WHERE id=?", (spill_id,)), "spill", spill_id),
                            "geojson", raw=("geojson",) if raw else ())

    def list(self, raw: bool = False) -> list[dict[str, Any]]:
        return [_json_fields(r, "geojson", raw=("geojson",) if raw else ())
                for r in self.db.query("SELECT * FROM spills ORDER BY id")]


class Plans:
    def __init__(self, db: Database) -> None:
        self.db = db

    def add(self, spill_id: int, status: str, params: dict[str, Any], geojson: dict[str, Any],
            report: dict[str, Any], missions: Sequence[tuple[str, str, int, dict[str, Any]]], kml: str = "") -> int:
        """One plan and its per-vehicle missions ``(vehicle_id, kind, count, mission_json)`` in one transaction."""
        now = time.time()
        with self.db.transaction() as conn:
            plan_id = int(conn.execute(
                "INSERT INTO plans(spill_id, status, created, updated, params, geojson, report, kml)"
                " VALUES (?,?,?,?,?,?,?,?)",
                (spill_id, status, now, now, json.dumps(params), json.dumps(geojson), json.dumps(report),
                 kml)).lastrowid or 0)
            for vehicle_id, kind, count, mission in missions:
                conn.execute(
                    "INSERT INTO missions(plan_id, vehicle_id, kind, status, count, mission, created, updated)"
                    " VALUES (?,?,?,?,?,?,?,?)",
                    (plan_id, vehicle_id, kind, "planned", count, json.dumps(mission), now, now))
        return plan_id

    def get(self, plan_id: int, raw: bool = False) -> dict[str, Any]:
        row = _one(self.db.query("SELECT * FROM plans WHERE id=?", (plan_id,)), "plan", plan_id)
        return _json_fields(row, "params", "geojson", "report", raw=("geojson",) if raw else ())

    def list(self, raw: bool = False) -> list[dict[str, Any]]:
        return [_json_fields(r, "params", "geojson", "report", raw=("geojson",) if raw else ())
                for r in self.db.query("SELECT * FROM plans ORDER BY id")]

    def set_status(self, plan_id: int, status: str) -> None:
        if not self.db.execute("UPDATE plans SET status=?, updated=? WHERE id=?", (status, time.time(), plan_id)):
            raise NotFoundError(f"plan {plan_id} does not exist")


class Missions:
    def __init__(self, db: Database) -> None:
        self.db = db

    def get(self, mission_id: int) -> dict[str, Any]:
        return _json_fields(_one(self.db.query("SELECT * FROM missions WHERE id=?", (mission_id,)),
                                 "mission", mission_id), "mission", "flown")

    def brief(self, mission_id: int) -> dict[str, Any]:
        """status, current and count only (no JSON decoded): read at the vehicle's telemetry rate."""
        return _one(self.db.query("SELECT id, status, current, count FROM missions WHERE id=?", (mission_id,)),
                    "mission", mission_id)

    def list(self, plan_id: int | None = None, vehicle_id: str | None = None) -> list[dict[str, Any]]:
        sql, args = "SELECT * FROM missions WHERE 1=1", []
        if plan_id is not None:
            sql, args = sql + " AND plan_id=?", [*args, plan_id]
        if vehicle_id is not None:
            sql, args = sql + " AND vehicle_id=?", [*args, vehicle_id]
        return [_json_fields(r, "mission", "flown") for r in self.db.query(sql + " ORDER BY id", args)]

    def for_plan_vehicle(self, plan_id: int, vehicle_id: str) -> dict[str, Any]:
        """The vehicle's next mission (sortie) of the plan: the first not completed, else the last."""
        rows = self.list(plan_id=plan_id, vehicle_id=vehicle_id)
        pending = [r for r in rows if r["status"] != "completed"]
        return _one(pending or rows[-1:], f"mission for vehicle {vehicle_id!r} in plan", plan_id)

    def active(self, vehicle_id: str) -> dict[str, Any] | None:
        """The vehicle's latest uploaded / running / paused / interrupted / completed mission, if any."""
        rows = self.db.query("SELECT * FROM missions WHERE vehicle_id=? AND status IN "
                             "('uploaded','running','paused','interrupted','completed') ORDER BY updated DESC, id DESC LIMIT 1",
                             (vehicle_id,))
        return _json_fields(rows[0], "mission", "flown") if rows else None

    def update(self, mission_id: int, **values: Any) -> None:
        allowed = {"status", "current", "count", "flown"}
        if not values or set(values) - allowed:
            raise InputError(f"mission fields that can change: {sorted(allowed)}")
        if values.get("flown") is not None:        # a mission (dict), stored as JSON like ``mission``
            values["flown"] = json.dumps(values["flown"])
        cols = ", ".join(f"{k}=?" for k in values)
        self.db.execute(f"UPDATE missions SET {cols}, updated=? WHERE id=?", (*values.values(), time.time(), mission_id))

    def record_upload(self, mission_id: int, vehicle_id: str, who: str, ok: bool, message: str) -> int:
        return self.db.insert("INSERT INTO uploads(mission_id, vehicle_id, time, who, ok, message) VALUES (?,?,?,?,?,?)",
                              (mission_id, vehicle_id, time.time(), who, int(ok), message))

    def uploads(self, mission_id: int | None = None) -> list[dict[str, Any]]:
        if mission_id is None:
            return self.db.query("SELECT * FROM uploads ORDER BY id")
        return self.db.query("SELECT * FROM uploads WHERE mission_id=? ORDER BY id", (mission_id,))


class Events:
    def __init__(self, db: Database) -> None:
        self.db = db

    def add(self, kind: str, message: str, vehicle_id: str | None = None, who: str | None = None,
            data: dict[str, Any] | None = None, when: float | None = None) -> dict[str, Any]:
        when = time.time() if when is None else when
        event_id = self.db.insert("INSERT INTO events(time, kind, vehicle_id, message, who, data) VALUES (?,?,?,?,?,?)",
                                  (when, kind, vehicle_id, message, who, json.dumps(data) if data else None))
        return {"id": event_id, "time": when, "kind": kind, "vehicle_id": vehicle_id, "message": message,
                "who": who, "data": data}

    def since(self, event_id: int = 0, limit: int = 1000) -> list[dict[str, Any]]:
        rows = self.db.query("SELECT * FROM events WHERE id>? ORDER BY id LIMIT ?", (event_id, limit))
        return [_json_fields(r, "data") for r in rows]


class Tracks:
    def __init__(self, db: Database) -> None:
        self.db = db

    def add(self, vehicle_id: str, when: float, lat: float, lon: float, alt: float, sprayer: bool) -> None:
        self.db.execute("INSERT INTO tracks(vehicle_id, time, lat, lon, alt, sprayer) VALUES (?,?,?,?,?,?)",
                        (vehicle_id, when, lat, lon, alt, int(sprayer)))

    def of(self, vehicle_id: str, since: float = 0.0) -> list[dict[str, Any]]:
        return self.db.query("SELECT time, lat, lon, alt, sprayer FROM tracks WHERE vehicle_id=? AND time>=? "
                             "ORDER BY time", (vehicle_id, since))


class Operations:
    """The one operation's state (stage, plan, spill, times ...) as last stepped; committed at every step."""

    def __init__(self, db: Database) -> None:
        self.db = db

    def save(self, state: str, data: dict[str, Any]) -> None:
        self.db.execute("INSERT INTO operation(id, state, updated, data) VALUES (1, ?, ?, ?) ON CONFLICT(id) DO "
                        "UPDATE SET state=excluded.state, updated=excluded.updated, data=excluded.data",
                        (state, time.time(), json.dumps(data)))

    def load(self) -> dict[str, Any] | None:
        rows = self.db.query("SELECT * FROM operation WHERE id=1")
        return _json_fields(rows[0], "data") if rows else None


class Store:
    """The repositories over one database file."""

    def __init__(self, path: str | Path) -> None:
        self.db = Database(path)
        self.spills = Spills(self.db)
        self.plans = Plans(self.db)
        self.missions = Missions(self.db)
        self.events = Events(self.db)
        self.tracks = Tracks(self.db)
        self.operations = Operations(self.db)

    def close(self) -> None:
        self.db.close()

