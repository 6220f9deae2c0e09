"""ASGI middleware: request ids, the body's size and read-time limits, and the API key."""

from __future__ import annotations

import asyncio
import json
import secrets
import uuid

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api.errors import PROBLEM_JSON, TITLES, problem

#: The 401's detail, here and in :func:`api.deps.require_api_key`.
BAD_KEY = "missing or wrong X-API-Key"


class RequestIdAndBodyLimit:
    """Give every request an id (``X-Request-ID``, kept if the client sent a sane one), and
    read its body before the app sees it: 413 to a body over ``max_body_bytes``, whether or
    not it declares a length, and 408 to one that has not arrived ``body_timeout_s`` seconds
    after the request's headers (a client trickling a body in holds no connection for
    longer; the headers' own read time is the reverse proxy's to bound, docs/service.md)."""

    def __init__(self, app: ASGIApp, max_body_bytes: int, body_timeout_s: float) -> None:
        self.app = app
        self.max_body_bytes = max_body_bytes
        self.body_timeout_s = body_timeout_s

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        given = headers.get(b"x-request-id", b"").decode("latin-1")
        rid = given if 0 < len(given) <= 64 and given.isprintable() else uuid.uuid4().hex
        scope.setdefault("state", {})["request_id"] = rid
        rid_header = (b"x-request-id", rid.encode("latin-1"))

        async def send_with_id(message: Message) -> None:
            if message["type"] == "http.response.start":
                message["headers"] = [*message.get("headers", []), rid_header]
            await send(message)

        declared = headers.get(b"content-length")
        # The server reads no more than a declared length: one over the limit is refused
        # before a byte of it is read.
        if declared is not None and declared.isdigit() and int(declared) > self.max_body_bytes:
            await self._too_large(send_with_id, rid)
            return
        try:
            async with asyncio.timeout(self.body_timeout_s):  # no task per request
                body = await self._read_body(receive)
        except TimeoutError:
            await self._too_slow(send_with_id, rid)
            return
        if body is None:
            await self._too_large(send_with_id, rid)
            return
        await self.app(scope, _replay(body, receive), send_with_id)

    async def _read_body(self, receive: Receive) -> bytes | None:
        """The body, read here up to the limit; None past it.

        Read before the app sees it: once the app reads, an error in its receive becomes
        the framework's 400 ("error parsing the body"), not a 413 or a 408.
        """
        parts: list[bytes] = []
        received = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":  # the client left: nothing to answer
                return b"".join(parts)
            part = message.get("body", b"")
            received += len(part)
            if received > self.max_body_bytes:
                return None
            parts.append(part)
            if not message.get("more_body", False):
                return b"".join(parts)

    async def _too_large(self, send: Send, rid: str) -> None:
        await _refuse(send, 413, f"the body exceeds {self.max_body_bytes} bytes", rid)

    async def _too_slow(self, send: Send, rid: str) -> None:
        detail = f"the body did not arrive within {self.body_timeout_s:g} s"
        # The rest of the body may still be on its way: the connection cannot carry another
        # request, so it is closed after the answer.
        await _refuse(send, 408, detail, rid, close=True)


async def _refuse(send: Send, status: int, detail: str, rid: str, close: bool = False) -> None:
    """A problem+json answer sent from the middleware, before the app (and its handlers)."""
    body = json.dumps(
        {
            "type": "about:blank",
            "title": TITLES[status],
            "status": status,
            "detail": detail,
            "errors": [],
            "request_id": rid,
        }
    ).encode()
    headers = [
        (b"content-type", PROBLEM_JSON.encode()),
        (b"content-length", str(len(body)).encode()),
    ]
    if close:
        headers.append((b"connection", b"close"))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


def _replay(body: bytes, receive: Receive) -> Receive:
    """A receive that gives the body read already, then the server's own messages."""
    sent = False

    async def replayed() -> Message:
        nonlocal sent
        if sent:
            return await receive()
        sent = True
        return {"type": "http.request", "body": body, "more_body": False}

    return replayed


class ApiKeyGate:
    """401 for a request under ``prefix`` without the configured ``X-API-Key``, before its
    body is read: a caller without the key learns nothing of what the body would give (not
    even that it is malformed), and sends no body the service parses."""

    def __init__(self, app: ASGIApp, api_key: str, prefix: str = "/v1/") -> None:
        self.app = app
        self.api_key = api_key.encode()
        self.prefix = prefix

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not scope["path"].startswith(self.prefix):
            await self.app(scope, receive, send)
            return
        given = dict(scope.get("headers") or []).get(b"x-api-key")
        if given is not None and secrets.compare_digest(given, self.api_key):
            await self.app(scope, receive, send)
            return
        rid = scope.get("state", {}).get("request_id")
        await problem(401, BAD_KEY, request_id=rid)(scope, receive, send)
