"""Start the service in a subprocess on 127.0.0.1, for tests, benchmarks and examples."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[1]


def wait_ready(url: str, process: subprocess.Popen[Any], timeout: float) -> str:
    """Poll ``url``/readyz until it answers 200: ``"ready"``, or ``"exited"`` if the server
    process ends first, or ``"timeout"`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            return "exited"
        try:
            if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                return "ready"
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    return "timeout"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LoopbackServer:
    """``uvicorn api.main:app`` on a free loopback port, ready when the constructor returns.

    Keyword arguments become ``UNIPLAN_<NAME>`` settings (``workers="2"``, ``api_key=...``).
    Use as a context manager, or call :meth:`stop`.
    """

    def __init__(self, ready_timeout: float = 120.0, **settings: str) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {
            **os.environ,
            "UNIPLAN_WARM_SLOTS": "0,1",
            "UNIPLAN_WORKERS": "2",
            **{f"UNIPLAN_{k.upper()}": str(v) for k, v in settings.items()},
        }
        # The log goes to a file: a pipe nobody reads fills up and blocks the server.
        self.log = tempfile.NamedTemporaryFile(prefix="uniplan-server-", suffix=".log")  # noqa: SIM115 - lives as long as the server
        command = [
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
        ]
        self.process = subprocess.Popen(
            command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=self.log
        )
        state = wait_ready(self.url, self.process, ready_timeout)
        if state == "exited":
            raise RuntimeError(f"server exited: {self.log_text()[-4000:]}")
        if state == "timeout":
            self.stop()
            raise RuntimeError("server did not become ready")

    def __enter__(self) -> LoopbackServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def log_text(self) -> str:
        """What the server has logged so far."""
        return Path(self.log.name).read_text(errors="replace")

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
        self.log.close()
