"""Scenario suites for batch studies: generated reproducibly, stored as JSON Lines.

A suite file holds one scenario a line. Each line is a Problem of the wire contract with one
added field, ``scenario``, that names it::

    {"scenario": {"format": 1, "suite": "random-dense", "id": "random-dense/003"},
     "start": {...}, "goal": {...}, "obstacles": [...], ...}

``format`` is the version of this file format (:data:`SUITE_FORMAT`); a reader refuses
versions it does not know. ``id`` is unique in a file. Every other field is read as a Problem
when the scenario runs, so a line with a bad problem is recorded as ``invalid`` by the batch
runner rather than refused here.

The suites (:data:`SUITES`), each from :func:`generate` with a seed:

- ``seed``: the exam's problem, with and without its disc, a robot radius, a heavier turn
  weight and a fixed final time;
- ``random-sparse``, ``random-medium``, ``random-dense``: seeded fields of 4, 8 and 14 discs
  between (0, 0) and (10, y), kept only where a collision-free route exists;
- ``narrow``: gaps between two large discs, straight and offset, and corridors of discs;
- ``turnaround``: goals behind the start, facing back; and moving starts (v > 0) headed
  away from the goal.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.guess import polyline_guesses
from planner.problem import Problem

SUITE_FORMAT = 1

SEED_PROBLEM: dict[str, Any] = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
    "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
}
SEED_DISC: dict[str, float] = {"x": 2.5, "y": 2.5, "radius": 1.0}


@dataclass(frozen=True)
class Scenario:
    """One problem of a suite.

    Attributes
    ----------
    suite : str
    id : str
        Unique within a file, e.g. ``"narrow/002"``.
    problem : dict
        The contract's Problem JSON (not validated here).
    """

    suite: str
    id: str
    problem: dict[str, Any]

    def to_json(self) -> str:
        header = {"format": SUITE_FORMAT, "suite": self.suite, "id": self.id}
        return json.dumps({"scenario": header, **self.problem}, separators=(",", ":"))


class SuiteFormatError(ValueError):
    """A suite file that is not one this version reads; the message names the line."""


def write_suite(path: Path, scenarios: Iterable[Scenario]) -> int:
    """Write scenarios as JSON Lines; returns how many."""
    lines = [scenario.to_json() for scenario in scenarios]
    path.write_text("".join(line + "\n" for line in lines))
    return len(lines)


def parse_suite(text: str, source: str = "<suite>") -> list[Scenario]:
    """Scenarios from JSON Lines text; blank lines are skipped.

    Raises
    ------
    SuiteFormatError
        On a line that is not a JSON object with a ``scenario`` header of a known format, or
        a repeated id.
    """
    scenarios: list[Scenario] = []
    seen: set[str] = set()
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{source}:{number}"
        try:
            data = json.loads(line)
        except json.JSONDecodeError as exc:
            raise SuiteFormatError(
                f"{where}: not JSON ({exc.msg}); a suite is JSON Lines: one scenario object a "
                "line, not a pretty-printed file"
            ) from None
        header = data.get("scenario") if isinstance(data, dict) else None
        if not isinstance(header, dict):
            raise SuiteFormatError(f"{where}: scenario: field required (an object)")
        if header.get("format") != SUITE_FORMAT:
            raise SuiteFormatError(
                f"{where}: scenario.format: {header.get('format')!r} is not a known format "
                f"(this version reads {SUITE_FORMAT})"
            )
        scenario_id, suite = header.get("id"), header.get("suite")
        if not isinstance(scenario_id, str) or not scenario_id:
            raise SuiteFormatError(f"{where}: scenario.id: a non-empty string is required")
        if not isinstance(suite, str) or not suite:
            raise SuiteFormatError(f"{where}: scenario.suite: a non-empty string is required")
        if scenario_id in seen:
            raise SuiteFormatError(f"{where}: scenario.id: {scenario_id!r} repeats")
        seen.add(scenario_id)
        problem = {k: v for k, v in data.items() if k != "scenario"}
        scenarios.append(Scenario(suite, scenario_id, problem))
    return scenarios


def read_suite(path: Path) -> list[Scenario]:
    """Scenarios of a suite file (see :func:`parse_suite`)."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise SuiteFormatError(f"{path}: not UTF-8 text ({exc.reason})") from None
    return parse_suite(text, str(path))


# --- generators ----------------------------------------------------------------------------


def _seed_problems(rng: np.random.Generator, count: int) -> list[dict[str, Any]]:
    del rng, count  # fixed problems
    with_disc = {**SEED_PROBLEM, "obstacles": [SEED_DISC]}
    problems = [
        SEED_PROBLEM,
        with_disc,
        {**with_disc, "robot_radius": 0.2},
        {**with_disc, "weights": {"omega": 1.0, "time": 1.0}},
        {**SEED_PROBLEM, "final_time": 10.0},
    ]
    return copy.deepcopy(problems)  # scenarios never share the module's dicts


def _route_exists(problem: dict[str, Any]) -> bool:
    return bool(polyline_guesses(Problem.from_dict(problem), count=1))


def _disc_field(
    rng: np.random.Generator, discs: int, goal: np.ndarray, robot_radius: float
) -> list[dict[str, float]]:
    """``discs`` discs of radius 0.3-0.9 m in the box between start and goal, clear of both."""
    placed: list[dict[str, float]] = []
    while len(placed) < discs:
        centre = rng.uniform(
            [1.0, min(0.0, goal[1]) - 3.0], [goal[0] - 1.0, max(0.0, goal[1]) + 3.0]
        )
        radius = float(rng.uniform(0.3, 0.9))
        keep_out = radius + robot_radius + 0.3
        if math.hypot(*centre) > keep_out and math.hypot(*(centre - goal)) > keep_out:
            placed.append({"x": float(centre[0]), "y": float(centre[1]), "radius": radius})
    return placed


def _random_fields(discs: int) -> Callable[[np.random.Generator, int], list[dict[str, Any]]]:
    def generate(rng: np.random.Generator, count: int) -> list[dict[str, Any]]:
        problems: list[dict[str, Any]] = []
        while len(problems) < count:
            goal = np.array([10.0, float(rng.uniform(-2.0, 2.0))])
            problem = {
                "start": {"x": 0.0, "y": 0.0, "theta": float(rng.uniform(-0.5, 0.5))},
                "goal": {"x": 10.0, "y": float(goal[1]), "theta": float(rng.uniform(-0.5, 0.5))},
                "obstacles": _disc_field(rng, discs, goal, 0.1),
                "robot_radius": 0.1,
            }
            if _route_exists(problem):
                problems.append(problem)
        return problems

    return generate


def _narrow(rng: np.random.Generator, count: int) -> list[dict[str, Any]]:
    """Gaps of 0.5-1.2 m (after inflation) between two discs, and corridors of discs."""
    problems: list[dict[str, Any]] = []
    start = {"x": 0.0, "y": 0.0, "theta": 0.0}
    robot_radius = 0.15
    for k in range(count):
        gap = float(rng.uniform(0.5, 1.2))  # free width between the inflated discs, m
        offset = 0.0 if k % 2 == 0 else float(rng.uniform(-1.5, 1.5))  # gap centre, y in m
        if k % 3 == 2:  # a corridor: two rows of discs, walls 2 * half_width apart
            radius, half_width = 0.5, 0.5 * gap + robot_radius + 0.5
            obstacles = [
                {"x": x, "y": offset + side * (half_width), "radius": radius}
                for x in (3.0, 4.0, 5.0, 6.0, 7.0)
                for side in (-1.0, 1.0)
            ]
        else:  # a gap between two large discs
            radius = 1.5
            centre_offset = 0.5 * gap + robot_radius + radius
            obstacles = [
                {"x": 5.0, "y": offset + side * centre_offset, "radius": radius}
                for side in (-1.0, 1.0)
            ]
        goal = {"x": 10.0, "y": float(rng.uniform(-1.0, 1.0)), "theta": 0.0}
        problems.append(
            {"start": start, "goal": goal, "obstacles": obstacles, "robot_radius": robot_radius}
        )
    return problems


def _turnaround(rng: np.random.Generator, count: int) -> list[dict[str, Any]]:
    """Goals behind the start facing back, and starts already moving away from the goal."""
    problems: list[dict[str, Any]] = []
    for k in range(count):
        if k % 2 == 0:  # turn-around from rest
            behind = float(rng.uniform(1.0, 3.0))
            side = float(rng.choice([-1.0, 1.0])) * float(rng.uniform(1.0, 2.5))
            goal = {"x": -behind, "y": side, "theta": math.pi}
            problems.append({"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": goal})
        else:  # a moving start, heading up to 120 degrees away from the goal direction
            heading = float(rng.uniform(0.5, 2.1)) * float(rng.choice([-1.0, 1.0]))
            speed = float(rng.uniform(0.5, 1.5))
            start = {"x": 0.0, "y": 0.0, "theta": math.pi / 4 + heading, "v": speed}
            goal = {"x": 5.0, "y": 5.0, "theta": float(rng.uniform(-0.5, 0.5))}
            problems.append({"start": start, "goal": goal})
    return problems


SUITES: dict[str, Callable[[np.random.Generator, int], list[dict[str, Any]]]] = {
    "seed": _seed_problems,
    "random-sparse": _random_fields(4),
    "random-medium": _random_fields(8),
    "random-dense": _random_fields(14),
    "narrow": _narrow,
    "turnaround": _turnaround,
}


def generate(suites: Sequence[str] | None = None, seed: int = 0, count: int = 8) -> list[Scenario]:
    """The scenarios of the named suites (all of :data:`SUITES` by default).

    Parameters
    ----------
    suites : sequence of str, optional
    seed : int
        The same seed gives the same scenarios, byte for byte; each suite draws from its own
        stream, so adding a suite changes no other.
    count : int
        Scenarios per generated suite (the ``seed`` suite has its fixed five).
    """
    names = list(SUITES) if suites is None else list(suites)
    unknown = [name for name in names if name not in SUITES]
    if unknown:
        raise ValueError(f"unknown suite {unknown[0]!r}; known: {', '.join(SUITES)}")
    scenarios: list[Scenario] = []
    for index, name in enumerate(SUITES):
        if name not in names:
            continue
        rng = np.random.default_rng([seed, index])
        for k, problem in enumerate(SUITES[name](rng, count)):
            scenarios.append(Scenario(name, f"{name}/{k:03d}", problem))
    return scenarios
