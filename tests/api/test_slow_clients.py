"""Slow clients (issue 14: 1500 half-open connections stayed open): what the app and its
uvicorn settings bound themselves. The header read time is the reverse proxy's to bound
(docs/service.md); here, a body that trickles in is a 408, and the settings reach uvicorn."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import uvicorn

import api.__main__
from api.settings import Settings
from uniplan.loopback import free_port

ROOT = Path(__file__).resolve().parents[2]
BODY = json.dumps(
    {"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 5}, "method": "cubic", "final_time": 2}
).encode()

# --- the settings reach uvicorn ---------------------------------------------------------------


def test_the_connection_settings_become_uvicorns_own_options(monkeypatch):
    settings = Settings(
        keep_alive_s=3, limit_concurrency=50, http="h11", max_header_bytes=8192, port=8123
    )
    options = settings.uvicorn_options()
    config = uvicorn.Config("api.main:app", **options)
    assert config.timeout_keep_alive == 3
    assert config.limit_concurrency == 50
    assert config.http == "h11"
    assert config.h11_max_incomplete_event_size == 8192
    assert (config.host, config.port) == ("127.0.0.1", 8123)
    # python -m api runs uvicorn with them, read from UNIPLAN_* variables.
    ran: dict[str, object] = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kwargs: ran.update(kwargs, app=app))
    monkeypatch.setattr(api.__main__, "get_settings", lambda: settings)
    api.__main__.main()
    assert ran == {"app": "api.main:app", "log_level": "info", **options}


def test_the_defaults_are_uvicorns_and_the_body_gets_ten_seconds():
    settings = Settings()
    defaults = uvicorn.Config("api.main:app")
    options = settings.uvicorn_options()
    assert options["timeout_keep_alive"] == defaults.timeout_keep_alive == 5
    assert options["limit_concurrency"] is defaults.limit_concurrency is None
    assert options["http"] == defaults.http == "auto"
    assert settings.body_timeout_s == 10.0


@pytest.mark.parametrize(
    ("name", "value"),
    [("BODY_TIMEOUT_S", "0"), ("KEEP_ALIVE_S", "0"), ("HTTP", "h2"), ("MAX_HEADER_BYTES", "10")],
)
def test_bad_connection_settings_are_refused(monkeypatch, name, value):
    monkeypatch.setenv(f"UNIPLAN_{name}", value)
    with pytest.raises(ValueError, match=name.lower()):
        Settings()


# --- a real server: python -m api with its settings -------------------------------------------


class _Served:
    def __init__(self, port: int) -> None:
        self.port = port

    def connect(self) -> socket.socket:
        """A raw connection, its reads bounded so that a test cannot hang."""
        return socket.create_connection(("127.0.0.1", self.port), timeout=10)


@pytest.fixture(scope="module")
def served() -> Iterator[_Served]:
    """``python -m api`` on a loopback port with short connection limits."""
    port = free_port()
    env = {
        **os.environ,
        "UNIPLAN_PORT": str(port),
        "UNIPLAN_WORKERS": "1",
        "UNIPLAN_WARM_SLOTS": "0",
        "UNIPLAN_BODY_TIMEOUT_S": "1",
        "UNIPLAN_KEEP_ALIVE_S": "1",
        "UNIPLAN_HTTP": "h11",
        "UNIPLAN_MAX_HEADER_BYTES": "4096",
        "UNIPLAN_LIMIT_CONCURRENCY": "3",
    }
    with tempfile.TemporaryFile() as log:
        process = subprocess.Popen(
            [sys.executable, "-m", "api"], cwd=ROOT, env=env, stdout=log, stderr=log
        )
        try:
            deadline = time.monotonic() + 120
            while True:
                assert process.poll() is None, "the server exited"
                assert time.monotonic() < deadline, "the server did not become ready"
                try:
                    if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=1).status_code == 200:
                        break
                except httpx.TransportError:
                    time.sleep(0.2)
            yield _Served(port)
        finally:
            process.terminate()
            process.wait(timeout=30)


def _head(body_length: int) -> bytes:
    """A plan request's line and headers, the connection to close after the answer."""
    return (
        b"POST /v1/plans HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        b"Connection: close\r\nContent-Length: %d\r\n\r\n" % body_length
    )


def _read_all(sock: socket.socket) -> bytes:
    """Everything the server sends until it closes the connection."""
    data = b""
    while chunk := sock.recv(65536):
        data += chunk
    return data


def _split(response: bytes) -> tuple[str, dict[str, str], bytes]:
    head, _, body = response.partition(b"\r\n\r\n")
    status, *lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.lower().split(": ", 1) for line in lines)
    return status, headers, body


@pytest.mark.service
def test_a_body_that_trickles_in_gets_a_408_and_the_connection_closes(served):
    with served.connect() as sock:
        sock.sendall(_head(len(BODY)) + BODY[:10])  # then nothing more: a stalled client
        began = time.monotonic()
        status, headers, body = _split(_read_all(sock))
        waited = time.monotonic() - began
    assert status == "HTTP/1.1 408 Request Timeout"
    assert headers["content-type"] == "application/problem+json"
    assert headers["connection"] == "close"
    problem = json.loads(body)
    assert set(problem) == {"type", "title", "status", "detail", "errors", "request_id"}
    assert problem["type"] == "about:blank"
    assert problem["title"] == "Request timeout"
    assert problem["status"] == 408
    assert problem["detail"] == "the body did not arrive within 1 s"
    assert problem["errors"] == []
    assert problem["request_id"] == headers["x-request-id"]
    assert int(headers["content-length"]) == len(body)
    assert waited < 10  # answered at the body timeout, not left open


@pytest.mark.service
def test_a_body_sent_in_pieces_within_the_timeout_is_served(served):
    with served.connect() as sock:
        sock.sendall(_head(len(BODY)))
        for start in range(0, len(BODY), 20):
            sock.sendall(BODY[start : start + 20])
            time.sleep(0.05)
        status, _, body = _split(_read_all(sock))
    assert status == "HTTP/1.1 200 OK"
    assert json.loads(body)["method"] == "cubic"


@pytest.mark.service
def test_an_idle_kept_alive_connection_is_closed_after_keep_alive_s(served):
    with served.connect() as sock:
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        answer = b""
        while not answer.endswith(b'{"status":"ok"}'):
            answer += sock.recv(65536)
        assert answer.startswith(b"HTTP/1.1 200 OK")
        began = time.monotonic()
        assert sock.recv(65536) == b""  # the server closed it: keep-alive ran out
        assert time.monotonic() - began < 8


@pytest.mark.service
def test_headers_growing_past_max_header_bytes_are_refused_and_the_connection_closed(served):
    # Headers still incomplete past 4096 bytes (no blank line yet): h11 stops buffering.
    with served.connect() as sock:
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n")
        with contextlib.suppress(ConnectionError):  # refused before all was sent
            for line in range(8):
                sock.sendall(b"X-Pad-%d: %s\r\n" % (line, b"a" * 1000))
                time.sleep(0.02)
        answer = _read_all(sock)
    assert answer.startswith(b"HTTP/1.1 400 Bad Request")


@pytest.mark.service
def test_connections_past_limit_concurrency_get_uvicorns_503(served):
    idle = [served.connect() for _ in range(3)]  # open, silent: they count as connections
    try:
        time.sleep(0.2)
        with served.connect() as sock:
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
            status, _, _ = _split(_read_all(sock))
        assert status == "HTTP/1.1 503 Service Unavailable"
    finally:
        for sock in idle:
            sock.close()
    time.sleep(0.2)
    assert httpx.get(f"http://127.0.0.1:{served.port}/healthz", timeout=5).status_code == 200
