"""The fast-path comparison script runs and reports what the README quotes from it."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


def test_compare_fast_paths_reports_the_same_plans():
    out = subprocess.run(
        [sys.executable, "benchmarks/compare_fast_paths.py", "--fields", "2", "--count", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    scenes = int(re.search(r"^(\d+) scenes$", out, re.M).group(1))
    assert scenes == 6 + 2 + 5 + 5  # named, random fields, the seed suite, one of each other
    fast = re.search(r"statuses, fast paths: \{'optimal': (\d+)\}", out)
    slow = re.search(r"statuses, Ipopt only: \{'optimal': (\d+)\}", out)
    assert fast and slow and int(fast.group(1)) == int(slow.group(1)) == scenes
    same = re.search(r"same cost \(1e-6\): (\d+) of (\d+)", out)
    assert int(same.group(2)) == scenes and int(same.group(1)) >= scenes - 2
    assert re.search(r"time: fast paths [\d.]+ s, Ipopt only [\d.]+ s \([\d.]+x\)", out)


def test_long_fields_have_the_asked_density_and_the_grid_search_finds_routes():
    from benchmarks.scenes import long_field, route_exists

    data = long_field(20.0, 40, seed=3)
    width = 2 * data["start"]["y"]
    assert len(data["obstacles"]) == 40
    assert 40 / (20.0 * width) == pytest.approx(0.2)
    assert all(0.3 <= d["radius"] <= 0.9 for d in data["obstacles"])
    open_field = {**data, "obstacles": []}
    assert route_exists(open_field)
    goal = np.array([data["goal"]["x"], data["goal"]["y"]])
    ring = [
        {
            "x": float(goal[0] + 1.6 * np.cos(a)),
            "y": float(goal[1] + 1.6 * np.sin(a)),
            "radius": 0.6,
        }
        for a in np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    ]
    assert not route_exists({**data, "obstacles": ring})  # the goal walled in
