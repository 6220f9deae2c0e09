"""Turns at rest: the guesses and the Newton skip where an end at rest points back.

Run: ``python benchmarks/turns_at_rest.py`` (a few minutes).

Backs the figures the README and :mod:`planner.guess` quote for problems where the robot must
turn at an end at rest (:func:`planner.guess.turns_at_rest`):

1. A sweep of 648 obstacle-free goals 1-6 m behind a start at rest (18 directions from 95 to
   265 degrees, 6 goal headings), planned as the planner does (the interior-point method from
   the start) and with Newton tried first: statuses, plans whose cost differs, how often
   Newton would have converged, median times, and the fast path's fallbacks to Ipopt.
2. The turn-around suites (seeds 7 and 11-14): the fast paths and Ipopt alone, each from the
   route first (the turn at rest) and from the loops first.

Parts 1 and 2 plan one drive (``options.turns`` ``none``): they are about the curve's own turn
near rest. Part 3 is about turns in place (:mod:`planner.turns`): 99 obstacle-free goals 1-6 m
from a start at rest, 30-180 degrees off its heading, with every end searched
(``TURN_FROM`` 0), and the saving of the plan with turns over one drive against how far each
end's heading points from its leg (the figures behind ``planner.turns.TURN_FROM``). Part 4
plans part 1's 648 goals with turns in place and as one drive (statuses, how many turn, the
saving, the warm median), and the turn-around with and without ``omega_max`` 1 (the figures
the README and ``docs/how-it-works.md`` quote).
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import planner.newton
from planner import Problem, guess, plan, planning, turns
from planner.optimal import SolverCache
from planner.result import INTERIOR_CONVERGED, NEWTON_CONVERGED
from uniplan.suites import generate


def _sweep() -> list[dict[str, Any]]:
    start = {"x": 0.0, "y": 0.0, "theta": 0.0}
    problems = []
    for distance in range(1, 7):
        for degrees in range(95, 266, 10):
            angle = math.radians(degrees)
            for heading in (0, 45, 90, 180, 225, 270):
                goal = {"x": distance * math.cos(angle), "y": distance * math.sin(angle)}
                goal["theta"] = math.radians(heading)
                problems.append({"start": start, "goal": goal})
    return problems


def _planned(problems: list[dict[str, Any]], patches: dict[str, Any]) -> list[tuple]:
    """(status, cost, iterations, return status, ms, Newton's outcome) of each problem,
    planned with warm caches and ``planning`` attributes replaced by ``patches``."""
    saved = {name: getattr(planning, name) for name in patches}
    newton: list[str] = []
    newton_solve = planner.newton.solve

    def spied(*args: Any, **kwargs: Any) -> Any:
        outcome = newton_solve(*args, **kwargs)
        newton.append(outcome.status)
        return outcome

    cache = SolverCache()
    rows = []
    try:
        for name, value in patches.items():
            setattr(planning, name, value)
        planner.newton.solve = spied
        for data in problems:
            options = {**data.get("options", {}), "turns": "none"}
            problem = Problem.from_dict({**data, "options": options})
            plan(problem, cache=cache)  # build what this shape needs
            newton.clear()
            began = time.perf_counter()
            result = plan(problem, cache=cache)
            ms = 1e3 * (time.perf_counter() - began)
            first = newton[0] if newton else "-"
            rows.append(
                (
                    result.status,
                    result.cost,
                    result.solver.iterations,
                    result.solver.return_status,
                    ms,
                    first,
                )
            )
    finally:
        for name, value in saved.items():
            setattr(planning, name, value)
        planner.newton.solve = newton_solve
    return rows


def _differ(a: list[tuple], b: list[tuple]) -> int:
    return sum(
        abs(x[1] - y[1]) > 1e-6 * abs(y[1]) or x[0] != y[0] for x, y in zip(a, b, strict=True)
    )


def _newton_first(problem: Problem) -> bool:
    """A ``turns_at_rest`` that says no to every problem, so that Newton is tried first."""
    return False


def main() -> int:
    _behind_a_start_at_rest()
    _turnaround_suites()
    _turns_in_place()
    _turns_over_the_sweep()
    return 0


def _turns_over_the_sweep() -> None:
    """Part 4: part 1's goals with turns in place against one drive, and the turn-around."""
    rows = []
    for data in _sweep():
        plan(Problem.from_dict(data))  # build what this shape needs
        began = time.perf_counter()
        turned = plan(Problem.from_dict(data))
        ms = 1e3 * (time.perf_counter() - began)
        one = plan(Problem.from_dict({**data, "options": {"turns": "none"}}))
        rows.append((turned, one, ms))
    safe = ("optimal", "feasible")
    savings = [1 - t.cost / o.cost for t, o, _ in rows if t.status in safe and o.status in safe]
    print(f"\n4. the {len(rows)} goals of part 1 with turns in place")
    print("   statuses with turns:", dict(Counter(t.status for t, _, _ in rows)))
    print("   statuses as one drive:", dict(Counter(o.status for _, o, _ in rows)))
    print(
        f"   turn in place: {sum('turns_in_place' in t.options for t, _, _ in rows)}; saving "
        f"median {100 * statistics.median(savings):.2f}%, max {100 * max(savings):.2f}%, "
        f"dearer: {sum(s < -1e-9 for s in savings)}; median ms "
        f"{statistics.median(r[2] for r in rows):.1f}"
    )
    turn_around = {"start": {"x": 0.0, "y": 0.0}, "goal": {"x": -2.0, "y": 1.5, "theta": math.pi}}
    for limits in ({}, {"omega_max": 1.0}):
        made = plan(Problem.from_dict({**turn_around, "limits": limits}))
        angle = math.degrees(made.options.get("turns_in_place", [0.0])[0])
        print(
            f"   turn-around {limits or 'without limits'}: {made.status}, cost {made.cost:.4f}, "
            f"turns {angle:.0f} deg, {made.solver.solves} solves"
        )


def _turns_in_place() -> None:
    """Part 3: what turns in place save, by how far the ends point from their legs."""
    saved_from = turns.TURN_FROM
    turns.TURN_FROM = 0.0
    by_angle: dict[int, list[float]] = {}
    try:
        for distance in (1.0, 3.0, 6.0):
            for degrees in range(30, 181, 15):
                bearing = math.radians(degrees)
                for heading in (0.0, bearing, math.pi):
                    data = {
                        "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
                        "goal": {
                            "x": distance * math.cos(bearing),
                            "y": distance * math.sin(bearing),
                            "theta": heading,
                        },
                    }
                    turned = plan(Problem.from_dict(data))
                    one = plan(Problem.from_dict({**data, "options": {"turns": "none"}}))
                    # How far the farther end points from its leg (the straight line here).
                    off = max(
                        degrees,
                        round(abs(math.degrees(math.remainder(heading - bearing, 2 * math.pi)))),
                    )
                    by_angle.setdefault(15 * (off // 15), []).append(1 - turned.cost / one.cost)
    finally:
        turns.TURN_FROM = saved_from
    print("\n3. turns in place: saving over one drive, by the larger end's angle off its leg")
    for angle, savings in sorted(by_angle.items()):
        print(
            f"   {angle:3d}-{angle + 14:3d} deg: {len(savings):2d} problems, median "
            f"{100 * statistics.median(savings):.2f}%, max {100 * max(savings):.2f}%"
        )


def _behind_a_start_at_rest() -> None:
    """Part 1: the sweep with Newton skipped (as the planner does) and tried first."""
    problems = _sweep()
    assert all(guess.turns_at_rest(Problem.from_dict(p)) for p in problems)
    skip = _planned(problems, {})
    tried = _planned(problems, {"guess": _GuessWith(_newton_first)})
    print(f"1. {len(problems)} goals 1-6 m behind a start at rest")
    print("   statuses, Newton skipped:", dict(Counter(r[0] for r in skip)))
    print("   statuses, Newton first:  ", dict(Counter(r[0] for r in tried)))
    print(f"   plans that differ (status, or cost by 1e-6): {_differ(skip, tried)}")
    converged = [i for i, r in enumerate(tried) if r[5] == NEWTON_CONVERGED]
    print(
        f"   Newton first converged in {len(converged)}; their median ms: skipped "
        f"{statistics.median(skip[i][4] for i in converged):.2f}, Newton first "
        f"{statistics.median(tried[i][4] for i in converged):.2f}"
    )
    others = [i for i in range(len(problems)) if i not in set(converged)]
    print(
        f"   the other {len(others)}, median ms: skipped "
        f"{statistics.median(skip[i][4] for i in others):.2f}, Newton first "
        f"{statistics.median(tried[i][4] for i in others):.2f}"
    )
    fast = (INTERIOR_CONVERGED, NEWTON_CONVERGED)
    fell = [r for r in skip if r[3] not in fast]
    near = sum(
        1
        for p, r in zip(problems, skip, strict=True)
        if r[3] not in fast and math.hypot(p["goal"]["x"], p["goal"]["y"]) < 1.5
    )
    print(
        f"   fast path fell back to Ipopt in {len(fell)} ({near} at 1 m): "
        f"{dict(Counter(r[0] for r in fell))}"
    )


def _turnaround_suites() -> None:
    """Part 2: the turn-around suites, from the route first and from the loops first."""
    suites = [
        s.problem
        for seed in (7, 11, 12, 13, 14)
        for s in generate(["turnaround"], seed=seed, count=12)
    ]
    at_rest = [p for p in suites if guess.turns_at_rest(Problem.from_dict(p))]
    loops: Callable[[Any], bool] = lambda shape: False  # noqa: E731
    # Ipopt alone, from the fast paths' guesses (the route first) unless has_fast_path says no.
    chain = planning.SolverChain  # the real one: the patch below replaces the name
    no_fast: Callable[..., planning.SolverChain] = lambda fast_paths, newton_first: (  # noqa: E731
        chain(False, newton_first)
    )
    newton_rows = _planned(at_rest, {"guess": _GuessWith(_newton_first)})
    print(f"\n2. turn-around suites: {len(suites)} scenes, {len(at_rest)} turn at rest")
    print(
        f"   Newton first converged in {sum(r[5] == NEWTON_CONVERGED for r in newton_rows)} of them"
    )
    route = _planned(suites, {})
    loop = _planned(suites, {"has_fast_path": loops})
    print(
        f"   fast paths: iterations from the route first {sum(r[2] for r in route)}, from the "
        f"loops first {sum(r[2] for r in loop)}; plans that differ: {_differ(route, loop)}"
    )
    ipopt_route = _planned(suites, {"SolverChain": no_fast})
    ipopt_loop = _planned(suites, {"SolverChain": no_fast, "has_fast_path": loops})
    dearer = sum(
        x[1] > y[1] * (1 + 1e-6) or x[0] != y[0]
        for x, y in zip(ipopt_route, ipopt_loop, strict=True)
    )
    print(
        f"   Ipopt alone: plans that differ {_differ(ipopt_route, ipopt_loop)}, of which from the "
        f"route dearer or of another status: {dearer}"
    )


class _GuessWith:
    """``planner.guess`` with another ``turns_at_rest``."""

    def __init__(self, turns_at_rest: Callable[[Problem], bool]) -> None:
        self.turns_at_rest = turns_at_rest

    def __getattr__(self, name: str) -> Any:
        return getattr(guess, name)


if __name__ == "__main__":
    raise SystemExit(main())
