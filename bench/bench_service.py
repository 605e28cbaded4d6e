"""Service benchmark: REST latency under 200 concurrent clients, WebSocket fan-out to 50 clients at 10 Hz.

The service runs in its own process (this file with ``--serve``: the real app under uvicorn on
127.0.0.1, real SQLite, a stored spill and plan, and a publisher putting one message on the bus
every 100 ms); the clients run here (raw asyncio HTTP/1.1 keep-alive connections, and websockets). Results: bench/results/service.json.

REST mix (random per request): 30 % GET /api/health, 20 % /api/vehicles, 20 % /api/spills, 16 % /api/plans/1,
10 % /api/events?since=..., 4 % POST /api/spills (a small GeoJSON, committed before the answer).
WebSocket: every client must receive every message (sequence numbers without gaps); latency is
publish -> receive on the same clock.

    [BENCH_POST_SHARE=2] python bench/bench_service.py [--clients 200] [--rate 1] [--seconds 20] [--ws-clients 50] [--ws-seconds 20]

The REST figure is taken in open loop (200 clients, each one request per second, as dashboards
polling); a closed-loop run with the same 200 clients gives the saturation throughput.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
TOKEN = "bench-token-0123456789abcdef"
SMALL = {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [[
    [-8.7160, 41.1780], [-8.7150, 41.1780], [-8.7150, 41.1786], [-8.7160, 41.1786], [-8.7160, 41.1780]]]}}


# ------------------------------------------------------------------ the server process

class IdleLink:
    """A VehicleLink whose vehicle never answers (the bench measures the service, not a vehicle)."""

    def __init__(self, vehicle_id: str, kind: str) -> None:
        self.vehicle_id, self.kind = vehicle_id, kind

    async def connect(self, timeout_s: float = 30.0) -> None:
        await asyncio.sleep(3600)

    async def close(self) -> None:
        return None


async def serve(port: int, data_dir: Path, rate_hz: float) -> None:
    from groundstation.service.app import build_services, create_app
    from groundstation.service.config import config_from_mapping
    from groundstation.service.server import running

    config = config_from_mapping({
        "port": port, "data_dir": str(data_dir), "token": TOKEN,
        "vehicles": [{"vehicle_id": "uav1", "kind": "uav", "url": "", "home_lat_deg": 41.1775, "home_lon_deg": -8.7165},
                     {"vehicle_id": "asv1", "kind": "asv", "url": "", "home_lat_deg": 41.1774, "home_lon_deg": -8.7158}]})
    services = build_services(config, link_factory=lambda v: IdleLink(v.vehicle_id, v.kind), env={})
    async with running(create_app(services), "127.0.0.1", port, log_level="error"):
        print("ready", flush=True)
        seq = 0
        period = 1.0 / rate_hz
        next_at = time.monotonic()
        while True:
            seq += 1
            services.bus.publish("vehicle", {"vehicle_id": "bench", "bench_seq": seq, "sent": time.time()})
            next_at += period
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))


# ------------------------------------------------------------------ the clients

def _pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100.0 * (len(ordered) - 1))))]


async def setup(url: str, scenario: Path) -> None:
    import httpx

    async with httpx.AsyncClient(base_url=url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=60) as c:
        spill = (await c.post("/api/spills", json=json.loads(scenario.read_text()))).json()
        r = await c.post("/api/plans", json={"spill_id": spill["id"]})
        r.raise_for_status()


class RawHttp:
    """One keep-alive HTTP/1.1 connection with asyncio streams: a client light enough that the
    benchmark measures the server (httpx's pool itself saturates near 200 concurrent requests)."""

    def __init__(self, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def request(self, method: str, path: str, body: bytes = b"") -> int:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        assert self.reader is not None
        head = (f"{method} {path} HTTP/1.1\r\nHost: {self.host}\r\nAuthorization: Bearer {TOKEN}\r\n"
                f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n")
        self.writer.write(head.encode() + body)
        lines = (await self.reader.readuntil(b"\r\n\r\n")).decode("latin-1").split("\r\n")
        status = int(lines[0].split(" ")[1])
        length = next(int(x.split(":", 1)[1]) for x in lines if x.lower().startswith("content-length:"))
        await self.reader.readexactly(length)
        return status

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


async def rest_load(url: str, clients: int, seconds: float, rate_hz: float | None) -> dict[str, Any]:
    """``clients`` concurrent clients (one connection each); each sends one request every ``1/rate_hz`` s
    (open loop) or, with ``rate_hz=None``, the next as soon as the last is answered (closed loop)."""
    import random

    host, port = url.split("//", 1)[1].split(":")
    latencies: list[float] = []
    by_path: dict[str, list[float]] = {}
    errors: list[str] = []
    mix = ["/api/health"] * 15 + ["/api/vehicles"] * 10 + ["/api/spills"] * 10 + ["/api/plans/1"] * 8 + \
        ["/api/events?since=0&limit=50"] * 5 + ["POST"] * int(os.environ.get("BENCH_POST_SHARE", "2"))
    small = json.dumps(SMALL).encode()

    async def one_client(k: int) -> None:
        rng = random.Random(k)
        conn = RawHttp(host, int(port))
        end = time.perf_counter() + seconds
        if rate_hz:
            await asyncio.sleep(rng.random() / rate_hz)
        try:
            while time.perf_counter() < end:
                path = mix[rng.randrange(len(mix))]
                t0 = time.perf_counter()
                try:
                    status = await (conn.request("POST", "/api/spills", small) if path == "POST"
                                    else conn.request("GET", path))
                    if status >= 400:
                        errors.append(str(status))
                except (OSError, asyncio.IncompleteReadError, ValueError) as exc:
                    errors.append(type(exc).__name__)
                    await conn.close()
                    conn = RawHttp(host, int(port))
                latencies.append((time.perf_counter() - t0) * 1000.0)
                by_path.setdefault(path.split("?")[0], []).append(latencies[-1])
                if rate_hz:
                    await asyncio.sleep(max(0.0, 1.0 / rate_hz - (time.perf_counter() - t0)))
        finally:
            await conn.close()

    t0 = time.perf_counter()
    await asyncio.gather(*(one_client(k) for k in range(clients)))
    wall = time.perf_counter() - t0
    n = len(latencies)
    return {"clients": clients, "mode": f"open loop, {rate_hz:g} req/s per client" if rate_hz else "closed loop",
            "requests": n, "wall_s": round(wall, 2), "throughput_rps": round(n / wall, 1),
            "p50_ms": round(_pct(latencies, 50), 2), "p99_ms": round(_pct(latencies, 99), 2),
            "max_ms": round(max(latencies), 2), "errors": len(errors), "error_rate": len(errors) / max(n, 1),
            "error_kinds": sorted(set(errors)),
            "by_path": {p: {"n": len(v), "p50_ms": round(_pct(v, 50), 2), "p99_ms": round(_pct(v, 99), 2)}
                        for p, v in sorted(by_path.items())}}


async def ws_fanout(ws_url: str, clients: int, seconds: float) -> dict[str, Any]:
    import websockets

    per_client: list[dict[str, Any]] = []

    async def one() -> None:
        seqs: list[int] = []
        lat: list[float] = []
        async with websockets.connect(f"{ws_url}/api/ws", max_queue=None) as ws:
            await ws.send(json.dumps({"token": TOKEN}))   # the token goes in the first message, never the URL
            end = time.time() + seconds
            while time.time() < end:
                try:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), max(0.1, end - time.time())))
                except asyncio.TimeoutError:
                    break
                data = msg.get("data", {})
                if "bench_seq" in data:
                    seqs.append(data["bench_seq"])
                    lat.append((time.time() - data["sent"]) * 1000.0)
        gaps = sum(b - a - 1 for a, b in zip(seqs, seqs[1:]) if b > a + 1)
        per_client.append({"received": len(seqs), "lost": gaps, "latencies": lat})

    await asyncio.gather(*(one() for _ in range(clients)))
    lat = [x for c in per_client for x in c["latencies"]]
    received = [c["received"] for c in per_client]
    return {"clients": clients, "seconds": seconds, "rate_hz": 10.0, "messages_received": sum(received),
            "min_per_client": min(received), "lost": sum(c["lost"] for c in per_client),
            "p50_ms": round(_pct(lat, 50), 2), "p99_ms": round(_pct(lat, 99), 2), "max_ms": round(max(lat), 2),
            "mean_ms": round(statistics.fmean(lat), 2)}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clients", type=int, default=200)
    parser.add_argument("--seconds", type=float, default=20.0, help="duration of each REST run")
    parser.add_argument("--rate", type=float, default=1.0, help="requests per second per REST client")
    parser.add_argument("--ws-clients", type=int, default=50)
    parser.add_argument("--ws-seconds", type=float, default=20.0)
    parser.add_argument("--serve", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--data-dir", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve:
        from groundstation.service.server import run_fast

        run_fast(serve(args.serve, args.data_dir, 10.0))
        return 0

    from bench.common import SHARED, write_result

    port = _free_port()
    data_dir = Path(tempfile.mkdtemp(prefix="gs-bench-"))
    server = subprocess.Popen([sys.executable, __file__, "--serve", str(port), "--data-dir", str(data_dir)],
                              stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        assert server.stdout is not None and server.stdout.readline().strip() == "ready"
        url, ws_url = f"http://127.0.0.1:{port}", f"ws://127.0.0.1:{port}"
        asyncio.run(setup(url, SHARED / "scenarios" / "thesis-blob.geojson"))
        rest = asyncio.run(rest_load(url, args.clients, args.seconds, args.rate))
        print("REST", json.dumps(rest), flush=True)
        saturation = asyncio.run(rest_load(url, args.clients, args.seconds / 2, None))
        print("REST saturation", json.dumps(saturation), flush=True)
        ws = asyncio.run(ws_fanout(ws_url, args.ws_clients, args.ws_seconds))
        print("WS", json.dumps(ws), flush=True)
    finally:
        server.terminate()
        server.wait(10)
    targets = {"p99_ms_below": 50.0, "errors": 0, "lost": 0}
    met = {"rest_p99": rest["p99_ms"] < 50.0, "rest_errors": rest["errors"] == 0,
           "ws_p99": ws["p99_ms"] < 50.0, "ws_lost": ws["lost"] == 0}
    write_result("service", {"rest": rest, "rest_saturation": saturation, "websocket": ws, "targets": targets,
                             "met": met,
                             "note": "server and clients share the machine (2 cores, shared with other work)"})
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
