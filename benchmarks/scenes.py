"""The benchmark's scenes: named, seeded, and reproducible."""

from __future__ import annotations

import math

import numpy as np

from planner import Problem
from planner.guess import polyline_guesses

SEED = {"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": {"x": 5.0, "y": 5.0, "theta": 0.0}}


def _discs(
    rng: np.random.Generator, count: int, goal: np.ndarray, low: float = 0.3, high: float = 0.9
) -> list[dict]:
    discs: list[dict] = []
    while len(discs) < count:
        c = rng.uniform([1.0, -4.0], [goal[0] - 1.0, 4.0 + goal[1]])
        r = rng.uniform(low, high)
        if math.hypot(*c) > r + 0.4 and math.hypot(*(c - goal)) > r + 0.4:
            discs.append({"x": float(c[0]), "y": float(c[1]), "radius": float(r)})
    return discs


def named_scenes() -> dict[str, dict]:
    rng = np.random.default_rng(12)
    goal = np.array([10.0, 2.0])
    return {
        "seed": SEED,
        "seed + 1 disc": {**SEED, "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}]},
        "5 discs": {
            "start": SEED["start"],
            "goal": {"x": 10.0, "y": 2.0, "theta": 0.0},
            "obstacles": _discs(rng, 5, goal),
        },
        "10 discs": {
            "start": SEED["start"],
            "goal": {"x": 10.0, "y": 2.0, "theta": 0.0},
            "obstacles": _discs(rng, 10, goal),
        },
        "turn-around": {
            "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
            "goal": {"x": -2.0, "y": 1.5, "theta": math.pi},
        },
        "moving start": {
            "start": {"x": 0.0, "y": 0.0, "theta": math.pi / 2, "v": 1.0},
            "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
        },
    }


def random_fields(count: int, seed: int = 2026) -> list[dict]:
    """Fields of 5 to 15 discs between (0, 0) and (10, y) in which a path exists."""
    rng = np.random.default_rng(seed)
    fields: list[dict] = []
    while len(fields) < count:
        goal = np.array([10.0, float(rng.uniform(-2, 2))])
        data = {
            "start": {"x": 0.0, "y": 0.0, "theta": float(rng.uniform(-0.5, 0.5))},
            "goal": {"x": goal[0], "y": goal[1], "theta": float(rng.uniform(-0.5, 0.5))},
            "obstacles": _discs(rng, int(rng.integers(5, 16)), goal),
            "robot_radius": 0.1,
        }
        if polyline_guesses(Problem.from_dict(data), count=1):  # a path exists
            fields.append(data)
    return fields


def long_field(length: float, count: int, seed: int) -> dict:
    """A field ``length`` m long with ``count`` discs of radius 0.3-0.9 m at 0.2 discs/m^2,
    robot radius 0.1 m, start and goal at rest on its middle line facing along it."""
    rng = np.random.default_rng(seed)
    width = count / (0.2 * length)
    start, goal = np.array([0.0, width / 2]), np.array([length, width / 2])
    discs: list[dict] = []
    while len(discs) < count:
        c = rng.uniform([1.0, 0.0], [length - 1.0, width])
        r = float(rng.uniform(0.3, 0.9))
        if min(np.hypot(*(c - start)), np.hypot(*(c - goal))) > r + 0.5:
            discs.append({"x": float(c[0]), "y": float(c[1]), "radius": r})
    return {
        "start": {"x": 0.0, "y": float(width / 2), "theta": 0.0},
        "goal": {"x": length, "y": float(width / 2), "theta": 0.0},
        "obstacles": discs,
        "robot_radius": 0.1,
    }


def route_exists(data: dict, cell: float = 0.05) -> bool:
    """Whether a grid search (4-connected cells of ``cell`` m, a cell free when its centre
    clears every inflated disc) joins start and goal: a check independent of the planner's
    visibility graph."""
    xs = [data["start"]["x"], data["goal"]["x"]] + [d["x"] for d in data["obstacles"]]
    ys = [data["start"]["y"], data["goal"]["y"]] + [d["y"] for d in data["obstacles"]]
    lo = np.array([min(xs) - 2.0, min(ys) - 2.0])
    hi = np.array([max(xs) + 2.0, max(ys) + 2.0])
    gx = np.arange(lo[0], hi[0], cell)
    gy = np.arange(lo[1], hi[1], cell)
    px, py = np.meshgrid(gx, gy, indexing="ij")
    free = np.ones(px.shape, dtype=bool)
    for d in data["obstacles"]:
        free &= np.hypot(px - d["x"], py - d["y"]) > d["radius"] + data.get("robot_radius", 0.0)

    def index(pose: dict) -> tuple[int, int]:
        return round((pose["x"] - lo[0]) / cell), round((pose["y"] - lo[1]) / cell)

    source, target = index(data["start"]), index(data["goal"])
    seen = np.zeros_like(free)
    frontier = [source]
    seen[source] = True
    while frontier:
        i, j = frontier.pop()
        if (i, j) == target:
            return True
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= a < free.shape[0] and 0 <= b < free.shape[1] and free[a, b] and not seen[a, b]:
                seen[a, b] = True
                frontier.append((a, b))
    return False
