"""Where a limit binds: one curve, a higher degree, and pieces along the curve, against the
dense multiple-shooting reference; and which limits the pieces pay for.

Run: ``python benchmarks/limits_alternatives.py`` (about four minutes).

Part 1, on the exam's problem with its disc under the planner benchmark's binding limits
(:data:`benchmarks.bench_planner.LIMIT_CASES`): the cost over the reference and the warm
median time of one curve of degree 11 (``options.ride_limits`` "none"), one curve of degree
15, and the default plan, whose drive is planned again as pieces fitted to the curve
(:func:`planner.pieces.along_curve`), with :data:`planner.pieces.LIMIT_PIECES` set to 4, 5,
6 (the default) and 8.

Part 2, on the 104 scenes of ``compare_fast_paths.py --limits``: for each limit kind, how
many one-curve plans touch their bound (within :data:`planner.pieces.BINDING`), and what the
pieces along the curve make of them (optimal or not, and the change in cost), whether or not
the kind is in :data:`planner.pieces.RIDDEN`. Backs the choice of RIDDEN (docs/tuning.md).
"""

from __future__ import annotations

import statistics
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.bench_planner import LIMIT_CASES
from benchmarks.compare_fast_paths import limit_scenes
from benchmarks.reference import multiple_shooting
from benchmarks.scenes import named_scenes
from planner import Plan, Problem, pieces, plan
from planner.curve import BezierCurve
from planner.optimal import SolverCache
from planner.planning import Budget, SolverChain

REPEATS = 5
COUNTS = (4, 5, 6, 8)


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


def _with_pieces(count: int, problem: Problem, cache: SolverCache) -> Plan:
    """The default plan with ``count`` pieces along a curve that rides a limit."""
    default = pieces.LIMIT_PIECES
    pieces.LIMIT_PIECES = count
    try:
        return plan(problem, cache=cache)
    finally:
        pieces.LIMIT_PIECES = default


def _one_curve(data: dict, **options: object) -> Problem:
    return Problem.from_dict({**data, "options": {"ride_limits": "none", **options}})


def alternatives() -> None:
    """Part 1 (module docstring)."""
    scene = named_scenes()["seed + 1 disc"]
    cache = SolverCache()
    print("| limits | plan | status | cost | gap | warm median ms |")
    print("|---|---|---|---|---|---|")
    for name, scene_name, limits in LIMIT_CASES:
        if scene_name != "seed + 1 disc":
            continue
        data = {**scene, "limits": limits}
        default = Problem.from_dict(data)
        reference = multiple_shooting(default, plan(default)).cost
        degree11, degree15 = _one_curve(data), _one_curve(data, degree=15)
        runs: list[tuple[str, Callable[[], Plan]]] = [
            ("one curve, degree 11", lambda p=degree11: plan(p, cache=cache)),
            ("one curve, degree 15", lambda p=degree15: plan(p, cache=cache)),
        ]
        for count in COUNTS:
            label = f"{count} pieces along it" + (" (default)" if count == 6 else "")
            runs.append((label, lambda k=count, p=default: _with_pieces(k, p, cache)))
        for label, run in runs:
            ms, made = _warm(run)
            gap = 100 * (made.cost / reference - 1)
            kept = "" if made.curve is None else " (one curve kept)"
            row = f"| {name} | {label}{kept} | {made.status} | {made.cost:.4f} | {gap:+.2f}%"
            print(f"{row} | {ms:.0f} |")


def _kind(limits: dict) -> str:
    return "+".join(sorted(k for k in limits if k != "track_width"))


def ridden_kinds() -> None:
    """Part 2 (module docstring)."""
    cache = SolverCache()
    changes: dict[str, list[float]] = defaultdict(list)
    counts: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0])  # scenes, binding, failed
    for data in limit_scenes(7, 10):
        problem = Problem.from_dict({**data, "options": {"ride_limits": "none"}})
        kind = _kind(data["limits"])
        counts[kind][0] += 1
        one = plan(problem, cache=cache)
        if one.status != "optimal" or not isinstance(one.curve, BezierCurve):
            continue
        limits = problem.limits
        bound = {n: getattr(limits, n) for n in ("v_max", "omega_max", "a_max", "wheel_speed_max")}
        margins = one.assessment.limit_margins
        if not any(m["margin"] <= pieces.BINDING * bound[n] for n, m in margins.items()):
            continue
        counts[kind][1] += 1
        budget = Budget(problem.options.max_attempts)
        made = pieces.along_curve(problem, one.curve, cache, budget, SolverChain(ipopt=False))
        if made is None or made.status != "optimal":
            counts[kind][2] += 1
            continue
        changes[kind].append(100 * (made.cost / one.cost - 1))
    print(
        "\n| limits | in RIDDEN | scenes | one curve binds | pieces not optimal "
        "| cost change, median (range) |"
    )
    print("|---|---|---|---|---|---|")
    for kind, (scenes, binding, failed) in counts.items():
        ridden = all(name in pieces.RIDDEN for name in kind.split("+"))
        got = changes[kind]
        spread = (
            f"{statistics.median(got):+.2f}% ({min(got):+.2f}% to {max(got):+.2f}%)" if got else "-"
        )
        print(
            f"| {kind} | {'yes' if ridden else 'no'} | {scenes} | {binding} | {failed} | {spread} |"
        )


def main() -> int:
    alternatives()
    ridden_kinds()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
