"""REST resources over a real uvicorn on loopback and a real SQLite file."""

from __future__ import annotations

import json
from typing import Any

from service_kit import Live


async def test_health_and_docs(live: Live) -> None:
    r = await live.get("/api/health")
    assert r.status_code == 200
    assert r.json()["status"] == "ok"
    docs = await live.get("/docs")
    assert docs.status_code == 200 and "swagger" in docs.text.lower()
    assert "/api/plans" in (await live.get("/openapi.json")).json()["paths"]


async def test_upload_spill_multipart_and_json(live: Live, blob_geojson: dict[str, Any]) -> None:
    r = await live.post("/api/spills", files={"file": ("blob.geojson", json.dumps(blob_geojson).encode(),
                                                        "application/geo+json")})
    assert r.status_code == 201, r.text
    spill = r.json()
    assert 2.0e4 < spill["area_m2"] < 3.0e4
    assert spill["geojson"]["features"][0]["properties"]["layer"] == "slick"
    r2 = await live.post("/api/spills", json=blob_geojson)
    assert r2.status_code == 201, r2.text
    listed = (await live.get("/api/spills")).json()
    assert [s["id"] for s in listed] == [spill["id"], r2.json()["id"]]
    got = (await live.get(f"/api/spills/{spill['id']}")).json()
    assert got["name"] == spill["name"]
    events = (await live.get("/api/events")).json()
    assert sum(e["kind"] == "spill" for e in events) == 2


async def test_unknown_records_are_404_json(live: Live) -> None:
    for path in ("/api/spills/999", "/api/plans/999", "/api/missions/999", "/api/vehicles/nope", "/api/nothing"):
        r = await live.get(path)
        assert r.status_code == 404, path
        assert r.json()["message"], path


async def test_bad_spill_file_is_a_clear_400(live: Live) -> None:
    r = await live.post("/api/spills", files={"file": ("slick.geojson", b'{"type": "Point", "coordinates": [1, 2]}')})
    assert r.status_code == 400
    assert r.json()["error"] == "invalid_input" and "polygon" in r.json()["message"].lower()


async def test_no_detection_yet(live: Live) -> None:
    r = await live.post("/api/spills/detect", json={})
    assert r.status_code == 404 and "detection" in r.json()["message"]


async def test_camera_without_frames_says_so(live: Live) -> None:
    r = await live.get("/api/camera/latest.jpg")
    assert r.status_code == 404 and "camera" in r.json()["message"]


async def test_camera_latest_and_mjpeg(live: Live) -> None:
    import cv2
    import numpy as np

    ok, jpeg = cv2.imencode(".jpg", np.full((48, 64, 3), 90, np.uint8))
    feed = live.services.camera
    feed.publish(bytes(jpeg), {"type": "Feature", "geometry": None, "properties": {"layer": "footprint"}})
    r = await live.get("/api/camera/latest.jpg")
    assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg" and r.content[:2] == b"\xff\xd8"
    assert (await live.get("/api/camera/footprint")).json()["properties"]["layer"] == "footprint"

    import asyncio

    async def more() -> None:
        await asyncio.sleep(0.2)
        feed.publish(bytes(jpeg))
    pusher = asyncio.create_task(more())
    r = await live.get("/api/camera/stream.mjpg", params={"frames": 2})
    await pusher
    assert r.headers["content-type"].startswith("multipart/x-mixed-replace")
    assert r.content.count(b"--frame\r\nContent-Type: image/jpeg") == 2


# ------------------------------------------------------------------ hostile or careless input (issue #17)

import pytest  # noqa: E402


@pytest.mark.parametrize("document", [
    {"type": "Polygon"},                                              # KeyError: 'coordinates' (a 500)
    {"type": "FeatureCollection", "features": 5},                      # TypeError
    {"type": "FeatureCollection", "features": [5]},                    # AttributeError
    {"type": "Feature", "geometry": {"type": "MultiPolygon"}},
    {"type": "Polygon", "coordinates": [[[179.95, -17.05], [-179.99, -17.05], [-179.99, -16.98], [179.95, -17.05]]]},
])
async def test_malformed_geojson_bodies_are_400_with_a_reason(live: Live, document: Any) -> None:
    r = await live.post("/api/spills", json=document)
    assert r.status_code == 400, r.text
    assert r.json()["error"] == "invalid_input" and len(r.json()["message"]) > 40


async def test_a_slick_split_at_the_antimeridian_is_stored_with_its_true_area(live: Live) -> None:
    from shapely.geometry import shape

    from groundstation.geo import geodesic_area_m2

    split = {"type": "MultiPolygon", "coordinates": [
        [[[179.95, -17.05], [180.0, -17.05], [180.0, -16.98], [179.95, -16.98], [179.95, -17.05]]],
        [[[-180.0, -17.05], [-179.99, -17.05], [-179.99, -16.98], [-180.0, -16.98], [-180.0, -17.05]]]]}
    r = await live.post("/api/spills", json=split)
    assert r.status_code == 201, r.text
    assert r.json()["area_m2"] == pytest.approx(geodesic_area_m2(shape(split)), rel=1e-3)   # was 8x too large


@pytest.mark.parametrize("params,match", [
    ({"swath_width_m": 0.01}, "greater than or equal to 0.5"),         # 39 s and 1.1 GB, then 7.8 GB
    ({"spray_height_m": 0.001}, "greater than or equal to 0.5"),       # ValueError: array is too big
    ({"spray_height_m": 0.5, "nozzle_half_angle_deg": 1.0}, "swath is 0.0123 m"),
    ({"asv_spacing_m": 0.001}, "greater than or equal to 1"),          # GEOSException: Tolerance is too small
    ({"border_offset_m": 0.0001}, "greater than or equal to 0.5"),
    ({"coverage_target": 1e-9}, "greater than or equal to 0.5"),
])
async def test_plan_numbers_have_sane_bounds(live: Live, blob_geojson: dict[str, Any], params: dict[str, Any],
                                            match: str) -> None:
    spill = (await live.post("/api/spills", json=blob_geojson)).json()
    r = await live.post("/api/plans", json={"spill_id": spill["id"], **params}, timeout=10)
    assert r.status_code == 422, r.text
    assert match in r.json()["message"]


async def test_plan_work_is_budgeted_before_planning(live: Live) -> None:
    import time

    from support import shared_path

    large = json.loads(shared_path("scenarios", "large-slick.geojson").read_text())
    spill = (await live.post("/api/spills", files={"file": ("large.geojson", json.dumps(large).encode())})).json()
    started = time.monotonic()
    r = await live.post("/api/plans", json={"spill_id": spill["id"], "swath_width_m": 0.5, "sweep_angle_deg": 0})
    assert r.status_code == 422 and "spray legs" in r.json()["message"] and "widen the swath" in r.json()["message"]
    r = await live.post("/api/plans", json={"spill_id": spill["id"], "asv_spacing_m": 1.0})
    assert r.status_code in (400, 422)                   # no vehicle configured, or a budget: never planned
    assert time.monotonic() - started < 10               # refused from the estimate, not after planning


async def test_a_huge_outline_is_refused_without_stalling_the_service(live: Live) -> None:
    """A 19 MB, 800,000-vertex GeoJSON under the 20 MiB body limit stalled health for 30 s."""
    import asyncio
    import time

    import numpy as np

    t = np.linspace(0, 2 * np.pi, 800_000)
    ring = np.round(np.column_stack([-8.715 + 0.01 * np.cos(t), 41.179 + 0.01 * np.sin(t)]), 7).tolist()
    data = json.dumps({"type": "Polygon", "coordinates": [ring + ring[:1]]}).encode()
    assert 15e6 < len(data) < 20 * 1024 * 1024
    latencies: list[float] = []

    async def poll() -> None:
        while True:
            started = time.monotonic()
            assert (await live.get("/api/health")).status_code == 200
            latencies.append(time.monotonic() - started)
            await asyncio.sleep(0.05)

    poller = asyncio.create_task(poll())
    r = await live.post("/api/spills", files={"file": ("huge.geojson", data)})
    poller.cancel()
    assert r.status_code == 400 and "more than the 100,000 allowed" in r.json()["message"]
    r = await live.post("/api/spills", content=data, headers={"Content-Type": "application/geo+json"})
    assert r.status_code == 413 and "max_json_bytes" in r.json()["message"]
    assert latencies and max(latencies) < 3.0, latencies


async def test_a_plan_whose_client_left_is_cancelled(make_service: Any, mocks: Any,
                                                    blob_geojson: dict[str, Any]) -> None:
    """Work went on after the client gave up, and was stored: now the plan is dropped when it leaves."""
    import asyncio

    import httpx

    async with make_service(vehicles=mocks.vehicles) as live:
        spill = (await live.post("/api/spills", json=blob_geojson)).json()
        body = {"spill_id": spill["id"], "swath_width_m": 0.5}      # 600 waypoints: a second or more
        with pytest.raises(httpx.ReadTimeout):
            await live.post("/api/plans", json=body, timeout=httpx.Timeout(30.0, read=0.1))
        # the same work again, waited for: when it is stored, the first (started earlier on the other
        # worker thread) has had its time too; only this one may be stored
        r = await live.post("/api/plans", json=body, timeout=300)
        assert r.status_code == 201, r.text
        await asyncio.sleep(2.0)   # a margin for the first's thread, which runs to its end unstored
        assert [p["id"] for p in (await live.get("/api/plans")).json()] == [r.json()["id"]]
