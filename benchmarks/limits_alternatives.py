"""Where a limit binds: two ways closer to the reference than the default plan, and their time.

Run: ``python benchmarks/limits_alternatives.py`` (about two minutes).

On the exam's problem with its disc under the planner benchmark's binding limits
(:data:`benchmarks.bench_planner.LIMIT_CASES`), the cost over the dense multiple-shooting
reference and the warm median time of: the default plan (one curve of degree 11), one curve
of degree 15 (``options.degree``), and six pieces (``planner.pieces.plan_pieces`` with the
piece count fixed). Backs the README's known limitation on limits; neither alternative is
the default.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.bench_planner import LIMIT_CASES
from benchmarks.reference import multiple_shooting
from benchmarks.scenes import named_scenes
from planner import Plan, Problem, guess, pieces, plan
from planner.optimal import SolverCache
from planner.planning import Budget

REPEATS = 5
PIECES = 6


def _warm(run: Callable[[], Plan]) -> tuple[float, Plan]:
    """The median of :data:`REPEATS` warm runs (ms, one run first to build), and the plan."""
    run()
    times, made = [], None
    for _ in range(REPEATS):
        began = time.perf_counter()
        made = run()
        times.append(1e3 * (time.perf_counter() - began))
    assert made is not None
    return statistics.median(times), made


def _in_pieces(problem: Problem, cache: SolverCache) -> Plan:
    route = next(guess.iter_routes(problem))
    counted = pieces.piece_count
    pieces.piece_count = lambda problem, route: PIECES  # type: ignore[assignment]
    try:
        made = pieces.plan_pieces(problem, route, cache, Budget(problem.options.max_attempts))
    finally:
        pieces.piece_count = counted
    assert made is not None
    return made


def main() -> int:
    scene = named_scenes()["seed + 1 disc"]
    cache = SolverCache()
    print("| limits | plan | status | cost | gap | warm median ms |")
    print("|---|---|---|---|---|---|")
    for name, scene_name, limits in LIMIT_CASES:
        if scene_name != "seed + 1 disc":
            continue
        default = Problem.from_dict({**scene, "limits": limits})
        reference = multiple_shooting(default, plan(default)).cost
        degree15 = Problem.from_dict({**scene, "limits": limits, "options": {"degree": 15}})
        runs: list[tuple[str, Callable[[], Plan]]] = [
            ("degree 11 (default)", lambda p=default: plan(p, cache=cache)),
            ("degree 15", lambda p=degree15: plan(p, cache=cache)),
            (f"{PIECES} pieces", lambda p=default: _in_pieces(p, cache)),
        ]
        for label, run in runs:
            ms, made = _warm(run)
            gap = 100 * (made.cost / reference - 1)
            row = f"| {name} | {label} | {made.status} | {made.cost:.4f} | {gap:+.2f}%"
            print(f"{row} | {ms:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
