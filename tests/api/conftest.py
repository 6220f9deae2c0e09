"""Fixtures: the app in-process (TestClient) and a real uvicorn server on 127.0.0.1."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from api.main import create_app
from api.settings import Settings
from uniplan.loopback import LoopbackServer

ROOT = Path(__file__).resolve().parents[2]
SEED = {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 5, "y": 5, "theta": 0}}
DISC = {"x": 2.5, "y": 2.5, "radius": 1.0}


@pytest.fixture(scope="session")
def service() -> Iterator[TestClient]:
    """The app in-process with two warm solver processes."""
    app = create_app(Settings(workers=2, queue=8, warm_slots=(0, 1)))
    with TestClient(app) as client:
        yield client


#: A real server for a test, started and stopped by the test itself.
Server = LoopbackServer


@pytest.fixture(scope="session")
def server() -> Iterator[Server]:
    """A real server, two solver processes, small queue (so load reaches 503)."""
    s = Server(queue="4", deadline_s="10", max_timeout_s="10")
    yield s
    s.stop()


@pytest.fixture
def anyio_backend() -> str:
    return "asyncio"
