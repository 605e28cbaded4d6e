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


async def test_websocket_takes_the_token_in_its_first_message_only(live: Live) -> None:
    url = live.server.ws_url + "/api/ws"
    for query in ("?token=wrong", "?token=" + live.services.token):
        # a token in the URL lands in access logs, proxies and history: refused even when right
        with pytest.raises(InvalidStatus) as refused:
            async with websockets.connect(url + query):
                pass
        assert refused.value.response.status_code == 400
        assert b"first message" in refused.value.response.body
    async with websockets.connect(url) as ws:  # no token at all: the first message must carry it
        await ws.send(json.dumps({"hello": 1}))
        with pytest.raises(websockets.ConnectionClosed) as closed:
            await ws.recv()
    assert closed.value.rcvd.code == 4401
    for junk in ("[" * 5000, json.dumps({"token": ["x"]}), "x" * 100_000):
        async with websockets.connect(url) as ws:
            await ws.send(junk)
            with pytest.raises(websockets.ConnectionClosed) as closed:
                await ws.recv()
        assert closed.value.rcvd.code == 4401
    async with websockets.connect(url) as ws:
        await ws.send(json.dumps({"token": "wrong"}))
        with pytest.raises(websockets.ConnectionClosed) as closed:
            await ws.recv()
    assert closed.value.rcvd.code == 4403
    async with websockets.connect(url) as ws:
        await ws.send(json.dumps({"token": live.services.token}))
        assert json.loads(await ws.recv())["type"] == "hello"
        live.services.bus.publish("event", {"message": "hello"})
        assert json.loads(await ws.recv())["data"]["message"] == "hello"


async def test_auth_comes_before_the_body_is_read_or_validated(live: Live) -> None:
    deep = b"[" * 5000 + b"]" * 5000
    for body in (b"{oops", deep, b'{"spill_id": "one"}'):
        r = await live.client.post("/api/plans", content=body, headers={"Content-Type": "application/json"})
        assert r.status_code == 401, (body[:10], r.status_code)          # was 422 for the first and third
        r = await live.client.post("/api/plans", content=body, headers={"Content-Type": "application/json",
                                                                        "Authorization": "Bearer wrong"})
        assert r.status_code == 403


@pytest.mark.parametrize("path", ["/api/plans", "/api/spills", "/api/vehicles/uav1/commands", "/api/operation/plan"])
async def test_deeply_nested_json_is_a_400_not_a_recursion_error(live: Live, path: str) -> None:
    r = await live.post(path, content=b"[" * 5000 + b"]" * 5000, headers={"Content-Type": "application/json"})
    assert r.status_code == 400, r.text                                   # was 500 RecursionError
    assert "5000 levels deep" in r.json()["message"]


async def test_json_bodies_are_held_to_max_json_bytes(make_service: Any) -> None:
    async with make_service(max_json_bytes=50_000) as live:
        ring = [[-8.715 + i * 1e-6, 41.179] for i in range(4000)]
        r = await live.post("/api/spills", json={"type": "Polygon", "coordinates": [ring]})
        assert r.status_code == 413 and "max_json_bytes" in r.json()["message"]
        async def chunks() -> Any:  # no Content-Length: counted while streaming
            for _ in range(60):
                yield b" " * 1000
        r = await live.post("/api/plans", content=chunks(), headers={"Content-Type": "application/json"})
        assert r.status_code == 413


async def test_integers_beyond_64_bits_are_422_not_500(live: Live) -> None:
    big = 2**64
    for path in (f"/api/spills/{big}", f"/api/plans/{big}", f"/api/plans/{big}/predicted",
                 f"/api/plans/{big}/export", f"/api/events?since={big}"):
        r = await live.get(path)
        assert r.status_code == 422, (path, r.status_code)                 # was OverflowError, 500
    for path in (f"/api/plans/{big}/approve", f"/api/plans/{big}/reject"):
        r = await live.post(path)
        assert r.status_code == 422, (path, r.status_code)
    r = await live.post("/api/plans", json={"spill_id": big})
    assert r.status_code == 422 and "spill_id" in r.json()["message"]


async def test_host_header_must_be_the_service_s_own(make_service: Any) -> None:
    async with make_service(allowed_hosts=["gcs.example"]) as live:
        for host in ("attacker.example", "attacker.example:8080", "127.0.0.1.attacker.example", ""):
            r = await live.client.get("/api/vehicles", headers={"Host": host})
            assert r.status_code == 400, host                             # DNS rebinding: a read refused
            assert r.json()["error"] == "bad_host" and "allowed_hosts" in r.json()["message"]
        port = live.server.port
        for host in (f"127.0.0.1:{port}", f"localhost:{port}", "gcs.example", f"[::1]:{port}"):
            assert (await live.client.get("/api/health", headers={"Host": host})).status_code == 200, host
        with pytest.raises(InvalidStatus) as refused:
            async with websockets.connect(live.server.ws_url + "/api/ws",
                                          additional_headers={"Host": "attacker.example"}):
                pass
        assert refused.value.response.status_code == 400


async def test_the_operator_is_named_by_the_token_not_by_a_header(make_service: Any,
                                                                   blob_geojson: dict[str, Any]) -> None:
    alice = "alice-token-0123456789abcdef"
    async with make_service(tokens={"alice": alice}) as live:
        r = await live.client.post("/api/spills", json=blob_geojson,
                                   headers={"Authorization": f"Bearer {alice}", "X-Operator": "mallory"})
        assert r.status_code == 201, r.text
        spill_id = r.json()["id"]
        r = await live.client.post(f"/api/plans/{spill_id}/approve",
                                   headers={"Authorization": f"Bearer {alice}", "X-Operator": "mallory"})
        assert r.status_code in (404, 409), r.text                        # no such plan: authorised, refused
        r = await live.client.post("/api/spills/detect", headers={"Authorization": "Bearer alice"})
        assert r.status_code == 403
    from groundstation.service.security import Tokens

    tokens = Tokens("main-token-0123456789", {"alice": alice})
    assert tokens.name_of(alice) == "alice" and tokens.name_of("main-token-0123456789") == "operator"
    assert tokens.name_of("alice") is None and tokens.name_of("") is None


async def test_named_token_signs_the_audit_log(make_service: Any, mocks: Any) -> None:
    alice = "alice-token-0123456789abcdef"
    async with make_service(tokens={"alice": alice}, vehicles=mocks.vehicles) as live:
        r = await live.client.post("/api/vehicles/asv1/commands", json={"command": "pause"},
                                   headers={"Authorization": f"Bearer {alice}", "X-Operator": "mallory"})
        assert r.status_code not in (401, 403, 500), r.text                # connected or not: sent as alice
        rows = (await live.get("/api/events")).json()
        commands = [e for e in rows if e["kind"] == "command"]
        assert commands and all(e["who"].startswith("alice@127.0.0.1") for e in commands), commands
        assert not any("mallory" in json.dumps(e) for e in rows)
        # a plan id past 64 bits (OverflowError in SQLite, a 500) is refused as out of range
        r = await live.client.post("/api/vehicles/asv1/commands", json={"command": "upload", "plan_id": 2**64},
                                   headers={"Authorization": f"Bearer {alice}"})
        assert r.status_code == 422 and "out of range" in r.json()["message"], r.text


async def test_stream_without_a_camera_answers_at_once(live: Live) -> None:
    import asyncio

    r = await asyncio.wait_for(live.get("/api/camera/stream.mjpg"), 10)   # hung for ever
    assert r.status_code == 503 and "no camera is configured" in r.json()["message"]


async def test_openapi_declares_the_bearer_scheme_and_the_errors(live: Live) -> None:
    spec = (await live.get("/openapi.json")).json()
    assert spec["components"]["securitySchemes"]["bearerToken"] == {
        "type": "http", "scheme": "bearer", "description": spec["components"]["securitySchemes"]["bearerToken"][
            "description"]}
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            if method == "post":
                assert op.get("security") == [{"bearerToken": []}], path
                assert {"401", "403"} <= set(op["responses"]), path
            assert "422" in op["responses"] and "500" in op["responses"], (method, path)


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
