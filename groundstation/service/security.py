"""Bearer tokens, the Host allow-list, request body limits and safe file names.

- :func:`load_or_create_token`: the token is generated on first start, written with mode 0600
  and reported as new once (the caller prints it); a configured token wins.
- :class:`Tokens`: every token the service accepts and the operator each one names (the audit
  log's ``who`` comes from the token, never from a request header).
- :class:`AuthGate`: pure ASGI middleware that refuses a mutating ``/api`` request without a
  valid token (401 / 403) before its body is read or validated.
- :class:`TokenCheck`: the FastAPI dependency of every mutating route: the operator the gate
  found (it checks again when a route is reached without the gate, as in unit tests).
- :class:`HostCheck`: refuses requests whose ``Host`` header is not this service's (DNS
  rebinding: a web page on another name must not read the API through the operator's browser).
- :class:`BodyLimit` / :class:`JsonGuard`: refuse bodies above a limit (413) and JSON bodies above
  ``max_json_bytes`` or nested too deep, before they reach a parser.
- :func:`safe_filename`: refuses path traversal and odd characters in uploaded file names.

Middleware order (outermost first): HostCheck, AuthGate, BodyLimit, JsonGuard, the app.
"""

from __future__ import annotations

import hmac
import json
import os
import re
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from collections.abc import Iterable, Mapping

from fastapi import HTTPException, Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from groundstation.errors import InputError
from groundstation.io.jsonfile import MAX_JSON_DEPTH, json_depth

TOKEN_BYTES = 32


def load_or_create_token(path: Path, configured: str | None = None) -> tuple[str, bool]:
    """The service token and whether it was just created. The file is created 0600, never loosened."""
    if configured:
        return configured, False
    try:
        token = path.read_text().strip()
        if token:
            return token, False
    except FileNotFoundError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(TOKEN_BYTES)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(token + "\n")
    os.chmod(path, 0o600)
    return token, True


def token_matches(expected: str, given: str | None) -> bool:
    return bool(given) and hmac.compare_digest(expected.encode(), str(given).encode())


@dataclass(frozen=True)
class Operator:
    """Who made a request (for the command log): the token's name at the client's address."""

    name: str


#: The name of the service's own token (generated or ``token =``) in the audit log.
DEFAULT_OPERATOR = "operator"
NO_TOKEN = "this action needs the service token: send 'Authorization: Bearer <token>'"
WRONG_TOKEN = ("the token is wrong; use the one the service printed on first start "
               "(or the token file in its data directory, or a named token of the configuration)")


class Tokens:
    """The tokens the service accepts, each naming its operator (``[tokens] alice = "..."``)."""

    def __init__(self, main: str, named: Mapping[str, str] | Iterable[tuple[str, str]] = ()) -> None:
        pairs = list(named.items()) if isinstance(named, Mapping) else list(named)
        self._by_name: tuple[tuple[str, bytes], ...] = ((DEFAULT_OPERATOR, main.encode()),
                                                        *((n, t.encode()) for n, t in pairs))

    def name_of(self, given: str | None) -> str | None:
        """The operator ``given`` names, or None for a wrong or missing token (every token compared, in constant time)."""
        if not given:
            return None
        raw = str(given).encode()
        found = None
        for name, token in self._by_name:
            if hmac.compare_digest(token, raw) and found is None:
                found = name
        return found


def bearer_of(headers: Iterable[tuple[bytes, bytes]]) -> str | None:
    """The credentials of an ``Authorization: Bearer`` header, or None."""
    for key, value in headers:
        if key.lower() == b"authorization":
            scheme, _, credentials = value.decode("latin-1").strip().partition(" ")
            if scheme.lower() == "bearer" and credentials.strip():
                return credentials.strip()
            return None
    return None


def _client(scope: Scope) -> str:
    client = scope.get("client")
    return str(client[0]) if client else "unknown"


def authenticate(tokens: Tokens, scope: Scope) -> tuple[int, str] | Operator:
    """The request's :class:`Operator`, or (status, message) of its refusal."""
    given = bearer_of(scope.get("headers", ()))
    if given is None:
        return 401, NO_TOKEN
    name = tokens.name_of(given)
    if name is None:
        return 403, WRONG_TOKEN
    return Operator(name=f"{name}@{_client(scope)}")


MUTATING = frozenset({"POST", "PUT", "PATCH", "DELETE"})


class AuthGate:
    """Refuse mutating ``/api`` requests without a valid token before anything reads their body."""

    def __init__(self, app: ASGIApp, tokens: Tokens) -> None:
        self.app = app
        self.tokens = tokens

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["method"] in MUTATING and scope["path"].startswith("/api/"):
            who = authenticate(self.tokens, scope)
            if not isinstance(who, Operator):
                status, message = who
                await _json_reply(send, status, "unauthorized" if status == 401 else "forbidden", message,
                                  [(b"www-authenticate", b"Bearer")] if status == 401 else [])
                return
            scope.setdefault("state", {})["operator"] = who
        await self.app(scope, receive, send)


class TokenCheck:
    """The route dependency: the operator :class:`AuthGate` found, else the same check here (401 / 403)."""

    def __init__(self, tokens: Tokens) -> None:
        self.tokens = tokens

    async def __call__(self, request: Request) -> Operator:
        found = request.scope.get("state", {}).get("operator")
        if isinstance(found, Operator):
            return found
        who = authenticate(self.tokens, request.scope)
        if isinstance(who, Operator):
            return who
        status, message = who
        raise HTTPException(status, message, headers={"WWW-Authenticate": "Bearer"} if status == 401 else None)


# ------------------------------------------------------------------ Host allow-list

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")


def allowed_hosts(bind_host: str, extra: Iterable[str] = ()) -> frozenset[str]:
    """The Host names the service answers to: the bind address, localhost and ``extra`` ("*": any)."""
    names = {bind_host.lower().strip("[]"), *LOOPBACK_NAMES, *(e.lower().strip("[]") for e in extra)}
    if bind_host in ("0.0.0.0", "::"):
        import socket

        names |= {socket.gethostname().lower(), socket.getfqdn().lower()}
    return frozenset(names)


def host_of(value: str) -> str:
    """The host part of a ``Host`` header: ``[::1]:8080`` -> ``::1``, ``Example.org:80`` -> ``example.org``."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1:].partition("]")[0]
    if value.count(":") == 1:
        return value.partition(":")[0]
    return value


class HostCheck:
    """400 (HTTP) or a refused handshake (WebSocket) for a ``Host`` the service does not answer to."""

    def __init__(self, app: ASGIApp, allowed: frozenset[str]) -> None:
        self.app = app
        self.allowed = allowed

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] in ("http", "websocket") and "*" not in self.allowed:
            raw = dict(scope.get("headers", ())).get(b"host", b"").decode("latin-1")
            if host_of(raw) not in self.allowed:
                message = (f"this service does not answer to Host {raw[:80]!r}: open it by its own address "
                           f"({', '.join(sorted(self.allowed))}), or add the name to allowed_hosts in its "
                           "configuration")
                if scope["type"] == "websocket":
                    await _refuse_handshake(scope, send, 400, error_body("bad_host", message))
                else:
                    await _json_reply(send, 400, "bad_host", message)
                return
        await self.app(scope, receive, send)


_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 ._()\-]{0,127}$")


def safe_filename(name: str | None) -> str:
    """``name`` if it is a plain file name; :class:`InputError` for traversal, separators or odd characters."""
    if not name:
        raise InputError("the uploaded file has no name; give it one such as 'slick.geojson'")
    if "/" in name or "\\" in name or ".." in name or "\x00" in name or not _SAFE_NAME.match(name):
        raise InputError(f"file name {name!r} is not allowed: use a plain name (letters, digits, '._- ()'), "
                         "without folders or '..'")
    return name


class BodyLimit:
    """Refuse request bodies above ``max_bytes`` (413, JSON) by Content-Length and while streaming."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = dict(scope.get("headers", ())).get(b"content-length")
        if length is not None:
            try:
                too_big = int(length) > self.max_bytes
            except ValueError:
                await _json_reply(send, 400, "bad_request", "the Content-Length header is not a number")
                return
            if too_big:
                await _json_reply(send, 413, "too_large", self._message())
                return
        received = 0
        started = False

        async def limited_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    raise _TooLarge(413, self._message())
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _TooLarge:
            if not started:
                await _json_reply(send, 413, "too_large", self._message())

    def _message(self) -> str:
        return f"the request body is larger than the limit of {self.max_bytes // 1024} KiB"


class _TooLarge(HTTPException):
    """Raised from ``receive``; FastAPI passes HTTPExceptions from body reading through unchanged."""


async def _refuse_handshake(scope: Scope, send: Send, status: int, body: dict[str, Any]) -> None:
    """Refuse a WebSocket handshake with an HTTP answer (or a plain close where the server cannot)."""
    if "websocket.http.response" in scope.get("extensions", {}):
        await send({"type": "websocket.http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json")]})
        await send({"type": "websocket.http.response.body", "body": json.dumps(body).encode()})
    else:
        await send({"type": "websocket.close", "code": 1008})


class JsonGuard:
    """JSON bodies (``Content-Type: ...json``): 413 above ``max_bytes``, 400 when nested deeper than
    ``max_depth``; the body is then handed on as read (the app parses it once, safely)."""

    def __init__(self, app: ASGIApp, max_bytes: int, max_depth: int = MAX_JSON_DEPTH) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.max_depth = max_depth

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = dict(scope.get("headers", ())).get(b"content-type", b"").lower()
        if scope["type"] != "http" or b"json" not in kind:
            await self.app(scope, receive, send)
            return
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                break
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            if size > self.max_bytes:
                await _json_reply(send, 413, "too_large",
                                  f"the JSON body is larger than the limit of {self.max_bytes // 1024} KiB "
                                  "(max_json_bytes); upload a large slick outline as a file instead")
                return
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        depth = json_depth(body)
        if depth > self.max_depth:
            await _json_reply(send, 400, "invalid_input",
                              f"the JSON body nests arrays / objects {depth} levels deep, more than the "
                              f"{self.max_depth} allowed; send the documented request body")
            return
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if replayed:
                return await receive()
            replayed = True
            return {"type": "http.request", "body": body, "more_body": False}

        await self.app(scope, replay, send)


async def _json_reply(send: Send, status: int, code: str, message: str,
                      headers: list[tuple[bytes, bytes]] | None = None) -> None:
    body = json.dumps(error_body(code, message)).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *(headers or [])]})
    await send({"type": "http.response.body", "body": body})


def error_body(code: str, message: str) -> dict[str, Any]:
    return {"error": code, "message": message}
