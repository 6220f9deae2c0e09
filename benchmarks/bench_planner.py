"""Planner benchmark: one process, one table, baselines measured in the same run.

Run: ``python benchmarks/bench_planner.py`` (needs ``pip install -e '.[bench]'``).

For each scene: cold build time (fresh solver cache), median and p95 of warm solves, Ipopt
iterations, status, cost, certified clearance; the cost gap to a dense multiple-shooting
solve of the same continuous problem (started from our plan, so in its homotopy class); the
cubic baseline at our final time; and python-control's flatsys on the same problem with T_f
fixed to ours.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.reference import multiple_shooting, python_control
from benchmarks.scenes import named_scenes, random_fields
from planner import Problem, plan
from planner.optimal import SolverCache


def _timed(problem: Problem, cache: SolverCache, repeats: int) -> tuple[list[float], object]:
    times = []
    result = None
    for _ in range(repeats):
        began = time.perf_counter()
        result = plan(problem, cache=cache)
        times.append(1e3 * (time.perf_counter() - began))
    return times, result


def _p95(values: list[float]) -> float:
    return float(np.percentile(values, 95))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30, help="warm solves per scene")
    parser.add_argument("--fields", type=int, default=40, help="random disc fields")
    parser.add_argument(
        "--control-repeats", type=int, default=3, help="python-control solves per scene (slow)"
    )
    args = parser.parse_args()

    print(f"# planner benchmark, {args.repeats} warm solves per scene, medians in ms\n")
    header = (
        "| scene | cold build | median | p95 | iters | status | cost | certified clearance "
        "| reference cost | gap | cubic cost | cubic clearance | python-control ms | "
        "speed-up | python-control cost |"
    )
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    for name, data in named_scenes().items():
        problem = Problem.from_dict(data)
        cache = SolverCache()
        began = time.perf_counter()
        first = plan(problem, cache=cache)
        cold = 1e3 * (time.perf_counter() - began)
        times, result = _timed(problem, cache, args.repeats)
        median = statistics.median(times)
        reference = multiple_shooting(problem, result)
        gap = 100 * (result.cost / reference.cost - 1)
        cubic = plan(
            Problem.from_dict({**data, "method": "cubic", "final_time": result.final_time})
        )
        fixed = Problem.from_dict({**data, "final_time": result.final_time})
        fixed_cache = SolverCache()
        plan(fixed, cache=fixed_cache)
        fixed_times, fixed_result = _timed(fixed, fixed_cache, args.repeats)
        pc_times, pc = [], None
        for _ in range(args.control_repeats):
            pc = python_control(problem, result.final_time)
            pc_times.append(pc.wall_time_ms)
        pc_median = statistics.median(pc_times)
        fixed_median = statistics.median(fixed_times)
        clear = result.assessment.certified_lower_bound
        cubic_clear = cubic.assessment.certified_lower_bound
        print(
            f"| {name} | {cold:.0f} | {median:.1f} | {_p95(times):.1f} | "
            f"{result.solver.iterations} | {result.status} | {result.cost:.4f} | "
            f"{'-' if clear is None else f'{clear:.4f}'} | {reference.cost:.4f} | "
            f"{gap:+.2f}% | {cubic.cost:.2f} | "
            f"{'-' if cubic_clear is None else f'{cubic_clear:.3f}'} | {pc_median:.0f} | "
            f"{pc_median / fixed_median:.0f}x | {pc.cost:.4f} ({pc.status}; ours fixed-T "
            f"{fixed_result.cost:.4f}) |"
        )
        del first

    fields = random_fields(args.fields)
    cache = SolverCache()
    certified = 0
    times = []
    statuses: dict[str, int] = {}
    for data in fields:
        problem = Problem.from_dict(data)
        plan(problem, cache=cache)  # build what this slot count needs, then time
        began = time.perf_counter()
        result = plan(problem, cache=cache)
        times.append(1e3 * (time.perf_counter() - began))
        statuses[result.status] = statuses.get(result.status, 0) + 1
        bound = result.assessment.certified_lower_bound
        if result.status in ("optimal", "feasible") and bound is not None and bound >= 0:
            certified += 1
    share = 100 * certified / len(fields)
    print(
        f"\nRandom fields: {len(fields)} fields of 5-15 discs with a path; certified "
        f"collision-free: {certified}/{len(fields)} = {share:.0f}%; statuses {statuses}; "
        f"solve median {statistics.median(times):.1f} ms, p95 {_p95(times):.1f} ms"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
