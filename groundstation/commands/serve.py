"""``groundstation serve``: the service alone, against the vehicles and camera its configuration names."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("serve", help="run the ground station service (REST + WebSocket + dashboard)",
                              description=__doc__)
    p.add_argument("--config", type=Path, help="TOML or JSON configuration file (or $GROUNDSTATION_CONFIG)")
    p.add_argument("--host", help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, help="TCP port (default 8080)")
    p.add_argument("--data-dir", type=Path, help="where the database and the token live")
    p.add_argument("--auto", action="store_true", default=None,
                   help="run the operation hands-free: approve, upload and start plans without an operator")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from groundstation.service.config import load_config
    from groundstation.service.server import run_fast

    config = load_config(args.config, os.environ, host=args.host, port=args.port, data_dir=args.data_dir,
                         auto=args.auto)
    return run_fast(serve(config))


def token_hint(config: Any, created: bool, token: str) -> str:
    """Where the API token is: shown once when it is new; otherwise where to read it (never the token itself)."""
    named = f"; the operators' own tokens are the configuration's [tokens] ({len(config.tokens)})" if config.tokens else ""
    if created:
        return f"New API token (stored 0600 in {config.token_path}; shown only this once):\n  {token}{named}"
    if config.token:
        return f"API token: the configured one (token = ... in the configuration file, or $GROUNDSTATION_TOKEN){named}"
    return f"API token: in {config.token_path} (made on the first start); read it with: cat {config.token_path}{named}"


async def serve(config: Any) -> int:
    import asyncio

    from groundstation.service.app import build_services, create_app
    from groundstation.service.pipeline import attach_pipeline
    from groundstation.service.server import running

    services = build_services(config)
    attach_pipeline(services)
    print(token_hint(config, services.token_created, services.token), file=sys.stderr)
    if config.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"warning: listening on {config.host}: other machines can reach the service", file=sys.stderr)
    async with running(create_app(services), config.host, config.port, log_level="info") as server:
        print(f"groundstation service on {server.url} (API docs {server.url}/docs, data in {config.data_dir})",
              file=sys.stderr, flush=True)
        while not server.server.should_exit:
            await asyncio.sleep(0.2)
    return 0
