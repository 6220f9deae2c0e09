"""Fixtures: the app in-process (TestClient) and a real uvicorn server on 127.0.0.1."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from api.main import create_app
from api.settings import Settings

ROOT = Path(__file__).resolve().parents[2]
SEED = {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 5, "y": 5, "theta": 0}}
DISC = {"x": 2.5, "y": 2.5, "radius": 1.0}


@pytest.fixture(scope="session")
def service() -> Iterator[TestClient]:
    """The app in-process with two warm solver processes."""
    app = create_app(Settings(workers=2, queue=8, warm_slots=(0, 1)))
    with TestClient(app) as client:
        yield client


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """A uvicorn process serving api.main:app on loopback, started and stopped by a test."""

    def __init__(self, **env: str) -> None:
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        environment = {
            **os.environ,
            "UNIPLAN_WARM_SLOTS": "0,1",
            "UNIPLAN_WORKERS": "2",
            **{f"UNIPLAN_{k.upper()}": v for k, v in env.items()},
        }
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "uvicorn",
                "api.main:app",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                "--log-level",
                "warning",
            ],
            cwd=ROOT,
            env=environment,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"server exited: {self.process.stderr.read().decode()}")
            try:
                if httpx.get(f"{self.url}/readyz", timeout=1).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.2)
        self.stop()
        raise RuntimeError("server did not become ready")

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()


@pytest.fixture(scope="session")
def server() -> Iterator[Server]:
    """A real server, two solver processes, small queue (so load reaches 503)."""
    s = Server(queue="4", deadline_s="10", max_timeout_s="10")
    yield s
    s.stop()


@pytest.fixture
def anyio_backend() -> str:
    return "asyncio"
