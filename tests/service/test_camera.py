"""The camera routes' footprint over a real uvicorn on loopback."""

from __future__ import annotations

from service_kit import Live


async def test_footprint_before_the_first_is_an_empty_feature_collection(live: Live) -> None:
    r = await live.get("/api/camera/footprint")
    assert r.status_code == 200  # not 404: a browser would log that as a console error
    assert r.json() == {"type": "FeatureCollection", "features": []}
    assert r.headers["content-type"].startswith("application/json")


async def test_footprint_after_a_frame_with_a_pose_is_its_feature(live: Live) -> None:
    feature = {"type": "Feature", "properties": {"layer": "footprint", "alt_m": 30.0},
               "geometry": {"type": "Polygon", "coordinates": [[[-8.716, 41.178], [-8.714, 41.178],
                                                                [-8.714, 41.179], [-8.716, 41.178]]]}}
    live.services.camera.publish(b"\xff\xd8jpeg", feature)
    assert (await live.get("/api/camera/footprint")).json() == feature
    live.services.camera.publish(b"\xff\xd8jpeg")  # a frame without a pose keeps the last footprint
    assert (await live.get("/api/camera/footprint")).json() == feature
