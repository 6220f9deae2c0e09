"""The numpy fast paths against Ipopt alone: the same plans, and how much faster.

Run: ``python benchmarks/compare_fast_paths.py`` (its run time: docs/tuning.md).

Plans every scene twice with warm solver caches, once as the planner does (Newton and the
interior-point method first, Ipopt where they do not converge) and once with Ipopt only, and
prints the statuses, how many plans end at the same cost (to 1e-6), the differences where
they do not (different local minima of a non-convex problem), how often the interior-point
method converged, its iterations, and the time both ways. The scenes are the planner
benchmark's (named and 40 random fields) and a standard suite (``--suite-seed``); with
``--limits``, the named scenes, the first 10 random fields and a turn-around suite each
under every kind of limit in :data:`LIMIT_KINDS` instead.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.scenes import named_scenes, random_fields
from planner import Plan, Problem, interior
from planner.optimal import SolverCache
from planner.planning import plan_optimal
from uniplan.suites import generate

#: The limits of ``--limits``: each scene once under each.
LIMIT_KINDS: dict[str, dict[str, float]] = {
    "v": {"v_max": 0.8},
    "v and omega": {"v_max": 0.8, "omega_max": 1.0},
    "dv/dt": {"a_max": 0.5},
    "wheels": {"wheel_speed_max": 0.7, "track_width": 0.3},
}


def limit_scenes(suite_seed: int, count: int) -> list[dict[str, Any]]:
    """The named scenes, 10 random fields and a turn-around suite, under each limit kind."""
    base = list(named_scenes().values()) + random_fields(10)
    base += [s.problem for s in generate(["turnaround"], seed=suite_seed, count=count)]
    return [{**data, "limits": limits} for limits in LIMIT_KINDS.values() for data in base]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite-seed", type=int, default=7, help="seed of the standard suite")
    parser.add_argument("--count", type=int, default=10, help="scenes per generated suite")
    parser.add_argument("--fields", type=int, default=40, help="random disc fields")
    parser.add_argument("--limits", action="store_true", help="scenes with limits instead")
    args = parser.parse_args()
    if args.limits:
        scenes = limit_scenes(args.suite_seed, args.count)
    else:
        scenes = list(named_scenes().values()) + random_fields(args.fields)
        scenes += [s.problem for s in generate(seed=args.suite_seed, count=args.count)]
    runs = plan_both_ways(scenes)
    print(f"{len(scenes)} scenes")
    print("statuses, fast paths:", dict(Counter(p.status for p in runs.fast)))
    print("statuses, Ipopt only:", dict(Counter(p.status for p in runs.slow)))
    print_cost_gaps(runs.fast, runs.slow)
    print("interior-point solves by outcome (warm-up plans included):", dict(runs.outcomes))
    if runs.iterations:
        print(
            f"  iterations: median {statistics.median(runs.iterations)}, max {max(runs.iterations)}"
        )
    print(
        f"time: fast paths {runs.fast_time:.2f} s, Ipopt only {runs.slow_time:.2f} s "
        f"({runs.slow_time / runs.fast_time:.1f}x)"
    )
    return 0


@dataclass
class Runs:
    """The warm plans both ways, their total times (s), and the interior point's record."""

    fast: list[Plan] = field(default_factory=list)
    slow: list[Plan] = field(default_factory=list)
    fast_time: float = 0.0
    slow_time: float = 0.0
    outcomes: Counter[str] = field(default_factory=Counter)  # interior-point statuses
    iterations: list[int] = field(default_factory=list)  # of its converged solves


def plan_both_ways(scenes: list[dict[str, Any]]) -> Runs:
    """Plan each scene warm with the fast paths and with Ipopt alone, counting the interior
    point's outcomes on the way."""
    runs = Runs()
    real_solve = interior.solve

    def counted(*a, **k):  # type: ignore[no-untyped-def]
        result = real_solve(*a, **k)
        runs.outcomes[result.status] += 1
        if result.converged:
            runs.iterations.append(result.iterations)
        return result

    cache = SolverCache()
    interior.solve = counted
    try:
        for data in scenes:
            problem = Problem.from_dict(data)
            for use_fast, plans in ((True, runs.fast), (False, runs.slow)):
                # Ipopt alone starts where the planner starts Ipopt: from the loops at rest.
                plan_optimal(problem, cache=cache, fast_paths=use_fast)  # build its shapes
                began = time.perf_counter()
                plans.append(plan_optimal(problem, cache=cache, fast_paths=use_fast))
                spent = time.perf_counter() - began
                if use_fast:
                    runs.fast_time += spent
                else:
                    runs.slow_time += spent
    finally:
        interior.solve = real_solve
    return runs


def print_cost_gaps(fast: list[Plan], slow: list[Plan]) -> None:
    """How many plans end at the same cost both ways, and by how much the others differ."""
    gaps = [(a.cost - b.cost) / b.cost for a, b in zip(fast, slow, strict=True)]
    differ = [g for g in gaps if abs(g) > 1e-6]
    print(f"same cost (1e-6): {len(gaps) - len(differ)} of {len(gaps)}")
    if differ:
        cheaper = [g for g in differ if g < 0]
        dearer = [g for g in differ if g > 0]
        print(
            f"  cheaper with the fast paths: {len(cheaper)}"
            + (f" (by up to {-100 * min(cheaper):.3f}%)" if cheaper else "")
            + f"; dearer: {len(dearer)}"
            + (f" (by up to {100 * max(dearer):.3f}%)" if dearer else "")
        )


if __name__ == "__main__":
    raise SystemExit(main())
