"""Spills: read uploaded slick files (in an executor), store them, hand them out as GeoJSON."""

from __future__ import annotations

import asyncio
import json
from concurrent.futures import Executor
from typing import Any

from groundstation.errors import InputError
from groundstation.geo import LocalFrame, geodesic_distance_m
from groundstation.io.spill import read_spill_bytes
from groundstation.model import Spill
from groundstation.service.codec import dumps, spill_geojson, spill_to_api
from groundstation.service.events import EventBus
from groundstation.service.security import safe_filename
from groundstation.service.store import Store


#: A slick farther than this from the service's origin gets a frame of its own.
OWN_FRAME_BEYOND_M = 50_000.0


class SpillService:
    """Spills near the operating area share the service's ENU frame (one projection, no per-upload setup)."""

    def __init__(self, store: Store, bus: EventBus, executor: Executor, frame: LocalFrame | None = None) -> None:
        self.store = store
        self.bus = bus
        self.executor = executor
        self.frame = frame
        self._list_json: str | None = None

    def list_json(self) -> str:
        """The list as JSON text, kept until the next spill is added (the dashboard polls it)."""
        if self._list_json is None:
            self._list_json = dumps(self.list())
        return self._list_json

    def list(self) -> list[dict[str, Any]]:
        return [spill_to_api(r) for r in self.store.spills.list(raw=True)]

    def get(self, spill_id: int) -> dict[str, Any]:
        return spill_to_api(self.store.spills.get(spill_id, raw=True))

    async def upload(self, data: bytes, filename: str | None) -> dict[str, Any]:
        name = safe_filename(filename)
        if not data:
            raise InputError(f"{name} is empty; upload a GeoJSON, KML, KMZ or zipped shapefile")
        loop = asyncio.get_running_loop()
        spill, geojson = await loop.run_in_executor(self.executor, _read, data, name, self.frame)
        return self.add(spill, name=spill.name or name, source=f"upload:{name}", geojson=geojson)

    async def upload_geojson(self, document: Any) -> dict[str, Any]:
        """A GeoJSON object already parsed (the REST body is passed as bytes to :meth:`upload` instead)."""
        if not isinstance(document, dict) or "type" not in document:
            raise InputError("the body is not a GeoJSON object (it needs a 'type', e.g. FeatureCollection)")
        return await self.upload(json.dumps(document).encode(), "upload.geojson")

    def add(self, spill: Spill, name: str, source: str, geojson: dict[str, Any] | None = None) -> dict[str, Any]:
        spill_id = self.store.spills.add(name, source, spill.frame.lat0, spill.frame.lon0, spill.area_m2,
                                         geojson or spill_geojson(spill))
        self._list_json = None
        row = self.get(spill_id)
        self.store.events.add("spill", f"spill {spill_id} ({name}, {spill.area_m2 / 1e4:.2f} ha) from {source}")
        self.bus.publish("event", {"kind": "spill", "spill_id": spill_id, "message": f"new spill {spill_id}"})
        return row


def _read(data: bytes, name: str, frame: LocalFrame | None) -> tuple[Spill, dict[str, Any]]:
    """In the executor: parse into ``frame`` (or the slick's own frame when it is far away), and
    convert to WGS84 in the same thread (pyproj transformers are per thread)."""
    spill = read_spill_bytes(data, name)   # first in its own frame: a frame half a world away distorts it
    if frame is not None and geodesic_distance_m(frame.lon0, frame.lat0, spill.frame.lon0,
                                                 spill.frame.lat0) <= OWN_FRAME_BEYOND_M:
        spill = read_spill_bytes(data, name, frame)
    return spill, spill_geojson(spill)
