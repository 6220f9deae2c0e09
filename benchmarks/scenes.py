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
