"""Every mutating endpoint and the WebSocket refuse a missing / wrong token; bodies are limited and checked."""

from __future__ import annotations

import json
import os
import stat
from typing import Any

import httpx
import pytest
import websockets
from websockets.exceptions import InvalidStatus

from service_kit import Live
from groundstation.service.security import load_or_create_token, safe_filename
from groundstation.errors import InputError

EXAMPLE_PATH_PARAMS = {"vehicle_id": "uav1", "spill_id": "1", "plan_id": "1", "mission_id": "1"}


def mutating_routes(live: Live) -> list[tuple[str, str]]:
    """(method, path) of every non-GET operation the app declares (so a new one cannot slip through)."""
    routes = []
    for path, ops in live.client_app_openapi.items():  # type: ignore[attr-defined]
        for method in ops:
            if method.upper() not in ("GET", "HEAD", "OPTIONS"):
                routes.append((method.upper(), path.format(**EXAMPLE_PATH_PARAMS)))
    return routes


@pytest.fixture
async def routes(live: Live) -> list[tuple[str, str]]:
    live.client_app_openapi = (await live.get("/openapi.json")).json()["paths"]  # type: ignore[attr-defined]
    found = mutating_routes(live)
    assert len(found) >= 6, found
    return found


async def test_mutating_endpoints_need_the_token(live: Live, routes: list[tuple[str, str]]) -> None:
    for method, path in routes:
        r = await live.client.request(method, path, json={})
        assert r.status_code == 401, (method, path, r.status_code)
        assert r.json()["error"] == "unauthorized" and "token" in r.json()["message"]
        r = await live.client.request(method, path, json={}, headers={"Authorization": "Bearer wrong"})
        assert r.status_code == 403, (method, path, r.status_code)
        assert "token" in r.json()["message"]
    # nothing happened
    assert (await live.get("/api/spills")).json() == []


async def test_websocket_refuses_missing_and_wrong_token(live: Live) -> None:
    url = live.server.ws_url + "/api/ws"
    with pytest.raises(InvalidStatus) as wrong:
        async with websockets.connect(url + "?token=wrong"):
            pass
    assert wrong.value.response.status_code == 403
    async with websockets.connect(url) as ws:  # no token at all: the first message must carry it
        await ws.send(json.dumps({"hello": 1}))
        with pytest.raises(websockets.ConnectionClosed) as closed:
            await ws.recv()
    assert closed.value.rcvd.code == 4401
    async with websockets.connect(url) as ws:
        await ws.send(json.dumps({"token": "wrong"}))
        with pytest.raises(websockets.ConnectionClosed) as closed:
            await ws.recv()
    assert closed.value.rcvd.code == 4403
    async with websockets.connect(url + "?token=" + live.services.token) as ws:
        assert json.loads(await ws.recv())["type"] == "hello"
        live.services.bus.publish("alert", {"message": "hello"})
        assert json.loads(await ws.recv())["type"] == "alert"
    async with websockets.connect(url) as ws:
        await ws.send(json.dumps({"token": live.services.token}))
        assert json.loads(await ws.recv())["type"] == "hello"
        live.services.bus.publish("event", {"message": "hello"})
        assert json.loads(await ws.recv())["data"]["message"] == "hello"


async def test_oversized_bodies_are_413_json(make_service: Any) -> None:
    async with make_service(max_body_bytes=10_000) as live:
        big = b"x" * 20_000
        r = await live.post("/api/spills", files={"file": ("big.geojson", big)})
        assert r.status_code == 413 and "limit" in r.json()["message"]

        async def chunks() -> Any:  # no Content-Length: counted while streaming
            for _ in range(20):
                yield b"y" * 1000

        r = await live.post("/api/spills", content=chunks(), headers={"Content-Type": "application/json"})
        assert r.status_code == 413 and r.json()["error"] == "too_large"


@pytest.mark.parametrize("body,content_type", [
    (b"{not json", "application/json"),
    (b"[1, 2, 3]", "application/json"),
    (b"\xff\xfe", "application/geo+json"),
    (b"plain", "text/plain"),
])
async def test_malformed_spill_bodies_are_4xx_json(live: Live, body: bytes, content_type: str) -> None:
    r = await live.post("/api/spills", content=body, headers={"Content-Type": content_type})
    assert 400 <= r.status_code < 500
    assert r.json()["message"]


@pytest.mark.parametrize("body", [
    {"spill_id": "one"}, {"spill_id": 1, "spray_height_m": -5}, {"spill_id": 1, "asv_method": "IV"},
    {"spill_id": 1, "unexpected": True}, [],
])
async def test_malformed_plan_requests_are_422_with_message(live: Live, body: Any) -> None:
    r = await live.post("/api/plans", json=body)
    assert r.status_code == 422
    assert r.json()["error"] == "invalid_input" and r.json()["message"].startswith("the request is not valid")


async def test_malformed_command_is_422(live: Live) -> None:
    r = await live.post("/api/vehicles/uav1/commands", json={"command": "selfdestruct"})
    assert r.status_code == 422 and "command" in r.json()["message"]
    r = await live.post("/api/vehicles/uav1/commands", content=b"{oops", headers={"Content-Type": "application/json"})
    assert r.status_code == 422 and "JSON" in r.json()["message"]


@pytest.mark.parametrize("name", ["../../etc/passwd", "..\\boot.ini", "/abs/slick.geojson", "a/../../b.kml",
                                  ".hidden.geojson", "nul\x00.kml", ".."])
async def test_path_traversal_in_file_names_is_refused(live: Live, name: str) -> None:
    r = await live.post("/api/spills", files={"file": (name, b'{"type": "FeatureCollection", "features": []}')})
    assert r.status_code == 400, name
    assert "not allowed" in r.json()["message"] or "no name" in r.json()["message"]
    with pytest.raises(InputError):
        safe_filename(name)


def test_plain_names_pass() -> None:
    assert safe_filename("slick 2018-04 (v2).kmz") == "slick 2018-04 (v2).kmz"


def test_token_is_generated_once_with_0600(tmp_path: Any) -> None:
    path = tmp_path / "data" / "token"
    token, created = load_or_create_token(path)
    assert created and len(token) >= 32
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    again, created_again = load_or_create_token(path)
    assert again == token and not created_again
    assert load_or_create_token(path, configured="mine") == ("mine", False)


async def test_binds_loopback_by_default() -> None:
    from groundstation.service.config import load_config

    assert load_config(env={"HOME": "/nonexistent"}).host == "127.0.0.1"


async def test_reads_need_no_token(live: Live) -> None:
    async with httpx.AsyncClient(base_url=live.server.url) as anonymous:
        assert (await anonymous.get("/api/health")).status_code == 200
        assert (await anonymous.get("/api/vehicles")).status_code == 200
