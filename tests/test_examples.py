"""The scripts in examples/ run and print what they promise."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_example(name: str, *args: str, cwd: Path) -> str:
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / name), *args],
        cwd=cwd, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_seed_exercise(tmp_path: Path) -> None:
    out = run_example("seed_exercise.py", cwd=tmp_path)
    assert re.search(r"seed's optimum \(Ex. 3.3\)\s+infeasible\s+7.746\s+15.4919", out)
    assert re.search(r"optimal, disc at \(2.5, 2.5\)\s+optimal", out)


@pytest.mark.slow
def test_obstacle_field_agrees_with_its_own_grid_check(tmp_path: Path) -> None:
    out = run_example("obstacle_field.py", "2", cwd=tmp_path)
    proven = float(re.search(r"proven clearance for all t: (-?[\d.]+) m", out).group(1))
    sampled = float(re.search(r"20001-point grid: (-?[\d.]+) m", out).group(1))
    assert "-> optimal" in out
    assert 0 <= proven <= sampled + 1e-4  # printed to 4 decimals


@pytest.mark.service
def test_client_against_a_server_it_starts(tmp_path: Path) -> None:
    out = run_example("client_server.py", cwd=tmp_path)
    assert ": optimal, T_f = " in out
    assert "refused with 422: [('start', 'lies inside obstacle 0" in out


@pytest.mark.slow
def test_batch_on_a_dask_local_cluster(tmp_path: Path) -> None:
    out = run_example("batch_dask.py", "local", "1", cwd=tmp_path)
    assert "7 planned now, 0 already done" in out
    assert "| all | optimal | 7 | 100% |" in out
    again = run_example("batch_dask.py", "local", "1", cwd=tmp_path)
    assert "0 planned now, 7 already done" in again


def test_tracking_example_corrects_the_offset_even_saturated(tmp_path: Path) -> None:
    out = run_example("track_plan.py", cwd=tmp_path)
    lines = {line.split(":")[0].strip(): line for line in out.splitlines()}
    for label in ("offset 0.3 m, 0.3 rad", "same, saturated"):
        line = lines[label]
        heading = float(line.split("final heading error ")[1].split(" rad")[0])
        clearance = float(line.split("tracked clearance ")[1].split(" m")[0])
        assert heading < 0.01 and clearance > 0.0
