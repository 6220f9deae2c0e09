"""Planner benchmark: one process, one table, baselines measured in the same run.

Run: ``python benchmarks/bench_planner.py`` (needs ``pip install -e '.[bench]'``).

For each scene: cold build time (fresh solver cache), median and p95 of warm solves,
iterations, status, cost, certified clearance; the median with Ipopt alone (no numpy fast
paths), which says what the fast paths' second encoding of the NLP buys; the cost gap to a
dense multiple-shooting solve of the same continuous problem (started from our plan, so in
its homotopy class); the cubic baseline at our final time; and python-control's flatsys on
the same problem with T_f fixed to ours. Then the random fields, and long cluttered fields
(20 and 30 m; 20, 40 and 64 discs): how many get a safe plan, how many an optimal one, how
many came from a fallback (:mod:`planner.fallback`), and the warm times, without limits
and under each kind of limit (time over the same field's without); and OMPL's
RRTConnect and BIT* on the same fields, priced under our cost (:mod:`benchmarks.ompl_peer`).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.ompl_peer import Group, OurRun, comparison_lines, cost_lower_bound, plan_poses
from benchmarks.reference import multiple_shooting, python_control
from benchmarks.scenes import long_field, named_scenes, random_fields, route_exists
from planner import Plan, Problem, plan
from planner.optimal import SolverCache
from planner.planning import plan_optimal


def _timed(
    problem: Problem, cache: SolverCache, repeats: int, fast_paths: bool = True
) -> tuple[list[float], Plan]:
    """Warm plans of ``problem`` (its solvers built first), in ms, and the last plan."""
    plan_optimal(problem, cache=cache, fast_paths=fast_paths)
    times = []
    result = None
    for _ in range(repeats):
        began = time.perf_counter()
        result = plan_optimal(problem, cache=cache, fast_paths=fast_paths)
        times.append(1e3 * (time.perf_counter() - began))
    assert result is not None
    return times, result


def _p95(values: list[float]) -> float:
    return float(np.percentile(values, 95))


HEADER = (
    "| scene | cold build | median | p95 | iters | status | cost | certified clearance "
    "| reference cost | gap | Ipopt alone | fast paths buy | cubic cost | cubic clearance "
    "| python-control ms | speed-up | python-control cost |"
)


def _scene_row(name: str, data: dict, repeats: int, control_repeats: int) -> str:
    """One scene's row of the table (see the module docstring)."""
    problem = Problem.from_dict(data)
    began = time.perf_counter()
    plan(problem, cache=SolverCache())
    cold = 1e3 * (time.perf_counter() - began)
    times, result = _timed(problem, SolverCache(), repeats)
    median = statistics.median(times)
    ipopt_median = statistics.median(_timed(problem, SolverCache(), repeats, False)[0])
    reference = multiple_shooting(problem, result)
    gap = 100 * (result.cost / reference.cost - 1)
    cubic = plan(Problem.from_dict({**data, "method": "cubic", "final_time": result.final_time}))
    fixed_times, fixed_result = _timed(
        Problem.from_dict({**data, "final_time": result.final_time}), SolverCache(), repeats
    )
    pc_runs = [python_control(problem, result.final_time) for _ in range(control_repeats)]
    pc_median = statistics.median(run.wall_time_ms for run in pc_runs)
    pc = pc_runs[-1]
    fixed_median = statistics.median(fixed_times)
    clear = result.assessment.certified_lower_bound
    cubic_clear = cubic.assessment.certified_lower_bound
    return (
        f"| {name} | {cold:.0f} | {median:.1f} | {_p95(times):.1f} | "
        f"{result.solver.iterations} | {result.status} | {result.cost:.4f} | "
        f"{'-' if clear is None else f'{clear:.4f}'} | {reference.cost:.4f} | "
        f"{gap:+.2f}% | {ipopt_median:.1f} | {ipopt_median / median:.1f}x | "
        f"{cubic.cost:.2f} | {'-' if cubic_clear is None else f'{cubic_clear:.3f}'} | "
        f"{pc_median:.0f} | {pc_median / fixed_median:.0f}x | {pc.cost:.4f} ({pc.status}; "
        f"ours fixed-T {fixed_result.cost:.4f}) |"
    )


def _random_fields_line(count: int) -> str:
    """Certified share, statuses and warm plan times over the random fields."""
    fields = random_fields(count)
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
    return (
        f"\nRandom fields: {len(fields)} fields of 5-15 discs with a path; certified "
        f"collision-free: {certified}/{len(fields)} = {share:.0f}%; statuses {statuses}; "
        f"solve median {statistics.median(times):.1f} ms, p95 {_p95(times):.1f} ms"
    )


#: The long fields' sizes: (length in m, disc count).
LONG_FIELD_SIZES = tuple((length, count) for length in (20.0, 30.0) for count in (20, 40, 64))


def _long_fields(per_group: int) -> list[tuple[float, int, list[Problem]]]:
    """``per_group`` long fields of each size with a route a grid search confirms."""
    groups = []
    for length, count in LONG_FIELD_SIZES:
        fields, seed = [], 0
        while len(fields) < per_group:
            data = long_field(length, count, seed)
            seed += 1
            if route_exists(data):
                fields.append(Problem.from_dict(data))
        groups.append((length, count, fields))
    return groups


def _long_fields_lines(
    groups: list[tuple[float, int, list[Problem]]],
) -> tuple[list[str], list[Group]]:
    """Success, statuses and warm times on long cluttered fields that have a route, and our
    runs on them for the OMPL table."""
    lines = [
        "\nLong fields (robot radius 0.1 m, discs 0.3-0.9 m at 0.2 discs/m^2, a route "
        "confirmed by a grid search):\n",
        "| length | discs | fields | safe plans | optimal | in pieces | slowed / route fallbacks "
        "| median ms | p90 ms |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    ours: list[Group] = []
    for length, count, fields in groups:
        results, times = [], []
        for problem in fields:
            plan(problem)  # builds its solvers
            began = time.perf_counter()
            results.append(plan(problem))
            times.append(1e3 * (time.perf_counter() - began))
        safe = [r.status in ("optimal", "feasible") and not r.violations for r in results]
        optimal = sum(r.status == "optimal" for r in results)
        fallbacks = sum("fallback" in r.options for r in results)
        in_pieces = sum("pieces" in r.options and "fallback" not in r.options for r in results)
        lines.append(
            f"| {length:.0f} m | {count} | {len(fields)} | {sum(safe)} | {optimal} | {in_pieces} "
            f"| {fallbacks} "
            f"| {statistics.median(times):.0f} | {float(np.percentile(times, 90)):.0f} |"
        )
        runs = [
            OurRun(ok, ms, r.cost, cost_lower_bound(plan_poses(r), problem.weights))
            for ok, ms, r, problem in zip(safe, times, results, fields, strict=True)
        ]
        ours.append((f"{length:.0f} m, {count} discs", fields, runs))
    return lines, ours


#: Limits on the exam's problem with its disc, and on the turn-around: rows of the limits
#: table (name, scene, limits).
LIMIT_CASES: tuple[tuple[str, str, dict[str, float]], ...] = (
    ("v_max 0.8 m/s", "seed + 1 disc", {"v_max": 0.8}),
    ("v_max 0.8, omega_max 1.0", "seed + 1 disc", {"v_max": 0.8, "omega_max": 1.0}),
    ("a_max 0.5 m/s^2", "seed + 1 disc", {"a_max": 0.5}),
    ("wheels 0.7 m/s, track 0.3 m", "seed + 1 disc", {"wheel_speed_max": 0.7, "track_width": 0.3}),
    ("none (turns at rest)", "turn-around", {}),
    ("omega_max 1.0", "turn-around", {"omega_max": 1.0}),
)


def _limits_lines(repeats: int) -> list[str]:
    """Warm time with limits over the same scene without them, and the cost against the
    multiple-shooting reference, which rides the limits and turns in place exactly."""
    lines = [
        "\nLimits and turns at rest (warm medians in ms; the reference is the dense "
        "multiple-shooting solve with the same limits, started from our plan):\n",
        "| scene | limits | median without | median with | with / without | status "
        "| cost | reference cost | gap |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    scenes = named_scenes()
    for name, scene, limits in LIMIT_CASES:
        free = Problem.from_dict(scenes[scene])
        bound = Problem.from_dict({**scenes[scene], "limits": limits})
        without = statistics.median(_timed(free, SolverCache(), repeats)[0])
        times, result = _timed(bound, SolverCache(), repeats)
        reference = multiple_shooting(bound, result)
        gap = 100 * (result.cost / reference.cost - 1)
        median = statistics.median(times)
        lines.append(
            f"| {scene} | {name} | {without:.1f} | {median:.1f} | {median / without:.1f}x "
            f"| {result.status} | {result.cost:.4f} | {reference.cost:.4f} ({reference.status}) "
            f"| {gap:+.2f}% |"
        )
    return lines


#: Limits on the long fields: rows of the long-fields-with-limits table (name, limits).
LONG_LIMIT_CASES: tuple[tuple[str, dict[str, float]], ...] = (
    ("v_max 0.8 m/s", {"v_max": 0.8}),
    ("v_max 0.8, omega_max 1.0", {"v_max": 0.8, "omega_max": 1.0}),
    ("a_max 0.5 m/s^2", {"a_max": 0.5}),
    ("wheels 1.0 m/s, track 0.4 m", {"wheel_speed_max": 1.0, "track_width": 0.4}),
)


def _long_limits_lines(ours: list[Group]) -> list[str]:
    """The long fields again under each kind of limit: statuses, warm times, and the time
    over the same field's without limits (``ours``, measured in the same run), field by
    field; the smallest certified margin of a limit over the fields, in its own units."""
    lines = [
        "\nLong fields under limits (the same fields; warm ms; with / without is field by "
        "field against the times above, median (range)):\n",
        "| limits | fields | safe plans | optimal | in pieces | median ms | p90 ms "
        "| with / without | least margin |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    fields = [
        (problem, run)
        for _, problems, runs in ours
        for problem, run in zip(problems, runs, strict=True)
    ]
    for name, limits in LONG_LIMIT_CASES:
        times, ratios, results = [], [], []
        for problem, free in fields:
            bound = Problem.from_dict({**problem.to_dict(), "limits": limits})
            plan(bound)  # builds its solvers
            began = time.perf_counter()
            results.append(plan(bound))
            times.append(1e3 * (time.perf_counter() - began))
            ratios.append(times[-1] / free.time_ms)
        safe = sum(r.status in ("optimal", "feasible") and not r.violations for r in results)
        optimal = sum(r.status == "optimal" for r in results)
        in_pieces = sum("pieces" in r.options and "fallback" not in r.options for r in results)
        margin = min(
            (m["margin"] for r in results for m in r.assessment.limit_margins.values()),
            default=math.nan,
        )
        lines.append(
            f"| {name} | {len(fields)} | {safe} | {optimal} | {in_pieces} "
            f"| {statistics.median(times):.0f} | {float(np.percentile(times, 90)):.0f} "
            f"| {statistics.median(ratios):.1f}x ({min(ratios):.1f}-{max(ratios):.1f}) "
            f"| {margin:.2g} |"
        )
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30, help="warm solves per scene")
    parser.add_argument("--fields", type=int, default=40, help="random disc fields")
    parser.add_argument(
        "--control-repeats", type=int, default=3, help="python-control solves per scene (slow)"
    )
    parser.add_argument("--long-fields", type=int, default=4, help="long fields per size")
    parser.add_argument(
        "--long-fields-only", action="store_true", help="only the long fields and OMPL on them"
    )
    args = parser.parse_args()
    if not args.long_fields_only:
        print(f"# planner benchmark, {args.repeats} warm solves per scene, medians in ms\n")
        print(HEADER)
        print("|" + "---|" * (HEADER.count("|") - 1))
        for name, data in named_scenes().items():
            print(_scene_row(name, data, args.repeats, args.control_repeats))
        print(_random_fields_line(args.fields))
        print("\n".join(_limits_lines(max(5, args.repeats // 3))))
    long_lines, ours = _long_fields_lines(_long_fields(args.long_fields))
    print("\n".join(long_lines))
    print("\n".join(_long_limits_lines(ours)))
    print("\n".join(comparison_lines(ours)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
