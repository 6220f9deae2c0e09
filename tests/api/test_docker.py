"""The Dockerfile's install step, run here as CI runs it (no Docker engine on this machine)."""

from __future__ import annotations

import re
import shutil
import subprocess
import venv
from pathlib import Path

import pytest

from tests.api.conftest import ROOT

DOCKERFILE = (ROOT / "Dockerfile").read_text()


def test_dockerfile_shape():
    assert re.search(r"^FROM python:3\.11-slim", DOCKERFILE, re.M)
    assert re.search(r"^USER uniplan", DOCKERFILE, re.M)
    assert re.search(r"^EXPOSE 8000", DOCKERFILE, re.M)
    assert "HEALTHCHECK" in DOCKERFILE and "/healthz" in DOCKERFILE
    assert "UNIPLAN_WORKERS" in DOCKERFILE
    assert "[test]" not in DOCKERFILE  # runtime dependencies only


@pytest.mark.slow
def test_dockerfile_install_step_gives_a_working_service(tmp_path: Path):
    # The COPY lines bring the library and the service, and the RUN line installs them with
    # the service extra into a fresh venv: do the same, from a copy of what the image holds.
    run = re.search(
        r"^RUN python -m venv /opt/venv && /opt/venv/bin/pip install '\.\[service\]'$",
        DOCKERFILE,
        re.M,
    )
    assert run, "the Dockerfile's install step changed: update this test with it"
    app = tmp_path / "app"
    app.mkdir()
    for line in re.findall(r"^COPY (.+)$", DOCKERFILE, re.M):
        *sources, destination = line.split()
        for source in sources:
            target_path = app / destination / (Path(source).name if destination == "./" else "")
            copy = shutil.copytree if (ROOT / source).is_dir() else shutil.copyfile
            copy(ROOT / source, target_path)
    target = tmp_path / "venv"
    venv.create(target, with_pip=True)
    python = target / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", ".[service]"], check=True, cwd=app)
    # The image's HEALTHCHECK and CMD rely on these imports working from the install alone.
    check = (
        "import api.main, api.__main__, planner, fastapi, uvicorn, pydantic_settings;"
        "import importlib.util as u; assert u.find_spec('pytest') is None;"
        # Neither the tools nor their extras ship in the service.
        "assert u.find_spec('uniplan') is None and u.find_spec('matplotlib') is None;"
        # The planning page's files are package data: they must land in the install.
        "from api.routers.page import STATIC_DIR as s;"
        "assert 'site-packages' in str(s), s;"
        "assert all((s / f).is_file() for f in ('index.html', 'app.js', 'style.css')), s;"
        "print('ok')"
    )
    result = subprocess.run(
        [str(python), "-c", check],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
        env={"UNIPLAN_WARM_SLOTS": "0", "PATH": str(target / "bin")},
    )
    assert result.stdout.strip() == "ok", result.stderr
