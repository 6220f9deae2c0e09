"""Old code against new on the planner benchmark's scenes, measured in the same run.

Run: ``python benchmarks/ab_speed.py --old ../old-checkout`` (a few minutes), where the old
checkout is, for example, ``git worktree add ../old-checkout <commit>``.

Each round runs one process on the old tree and one on this tree, alternately, and each
times warm plans of every scene; alternating the processes spreads the machine's load over
both. It prints each scene's median over all rounds, old and new, and their ratio. The
scenes (``--set``): ``standard``, the named scenes and the random fields; ``limits``, the
104 scenes of ``compare_fast_paths.py --limits``; ``long``, the planner benchmark's 24 long
fields. For the last two it also compares the plans: statuses, and costs within 1e-6
relative, cheaper or dearer.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parents[1]


def _worker(tree: Path, repeats: int, scene_set: str) -> None:
    """Times warm plans of every scene with the ``planner`` of ``tree``; prints JSON: each
    scene's times (ms) and its last plan's status and cost."""
    sys.path.insert(0, str(tree))
    from planner import Problem, plan

    if scene_set != "standard":
        times, plans = _timed_each(_scene_set(scene_set), repeats)
        print(json.dumps({"times": times, "plans": plans}))
        return
    from benchmarks.scenes import named_scenes, random_fields

    named = {name: Problem.from_dict(data) for name, data in named_scenes().items()}
    times, plans = _timed_each(named, repeats)
    problems = [Problem.from_dict(data) for data in random_fields(40)]
    for problem in problems:
        plan(problem)
    times["random fields (sum)"] = []
    for _ in range(max(1, repeats // 10)):
        began = time.perf_counter()
        for problem in problems:
            plan(problem)
        times["random fields (sum)"].append(1e3 * (time.perf_counter() - began))
    print(json.dumps({"times": times, "plans": plans}))


def _scene_set(scene_set: str) -> dict[str, Any]:
    """The problems of ``--set limits`` or ``--set long``, by name, from the tree on
    sys.path."""
    from planner import Problem

    if scene_set == "limits":
        from benchmarks.compare_fast_paths import limit_scenes

        scenes = limit_scenes(7, 10)
        return {f"limits {i:03d}": Problem.from_dict(data) for i, data in enumerate(scenes)}
    from benchmarks.bench_planner import _long_fields

    return {
        f"{length:.0f} m / {count} discs / {i}": problem
        for length, count, problems in _long_fields(4)
        for i, problem in enumerate(problems)
    }


def _timed_each(
    problems: dict[str, Any], repeats: int
) -> tuple[dict[str, list[float]], dict[str, tuple[str, float]]]:
    """Warm times (ms) of each problem's plans, its solvers built first, and the last
    plan's status and cost."""
    from planner import plan

    times: dict[str, list[float]] = {}
    plans: dict[str, tuple[str, float]] = {}
    for name, problem in problems.items():
        made = plan(problem)  # builds its solvers
        times[name] = []
        for _ in range(repeats):
            began = time.perf_counter()
            made = plan(problem)
            times[name].append(1e3 * (time.perf_counter() - began))
        plans[name] = (made.status, float(made.cost))
    return times, plans


def _run(tree: Path, repeats: int, scene_set: str) -> dict:
    command = [
        sys.executable,
        __file__,
        "--worker",
        str(tree),
        "--repeats",
        str(repeats),
        "--set",
        scene_set,
    ]
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _plan_lines(old: dict[str, list], new: dict[str, list]) -> list[str]:
    """How the plans moved: statuses, and costs within 1e-6 relative, cheaper or dearer."""
    moved, same, cheaper, dearer = [], 0, [], []
    for name, (status, cost) in old.items():
        new_status, new_cost = new[name]
        if new_status != status:
            moved.append(f"{name}: {status} -> {new_status}")
        change = new_cost / cost - 1.0 if cost else 0.0
        if abs(change) <= 1e-6:
            same += 1
        else:
            (cheaper if change < 0 else dearer).append(f"{name} {change:+.4%} ({new_status})")
    lines = [f"plans: {same} at the same cost, {len(cheaper)} cheaper, {len(dearer)} dearer"]
    lines += [f"  cheaper: {line}" for line in cheaper] + [f"  dearer: {line}" for line in dearer]
    lines += [f"  status: {line}" for line in moved] or ["  no status moved"]
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, help="checkout of the old code")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=30, help="warm plans a scene a round")
    parser.add_argument("--set", choices=("standard", "limits", "long"), default="standard")
    args = parser.parse_args()
    if args.worker is not None:
        _worker(args.worker, args.repeats, args.set)
        return 0
    if args.old is None:
        parser.error("--old is required")
    old: dict[str, list[float]] = {}
    new: dict[str, list[float]] = {}
    plans: dict[str, dict] = {}
    for _ in range(args.rounds):
        for tree, into, key in ((args.old.resolve(), old, "old"), (HERE, new, "new")):
            run = _run(tree, args.repeats, args.set)
            for name, times in run["times"].items():
                into.setdefault(name, []).extend(times)
            plans[key] = run["plans"]
    print(f"{'scene':<32} {'old ms':>9} {'new ms':>9} {'new/old':>8}")
    ratios = []
    for name in old:
        a, b = statistics.median(old[name]), statistics.median(new[name])
        ratios.append(b / a)
        print(f"{name:<32} {a:9.2f} {b:9.2f} {b / a:8.3f}")
    print(f"median new/old over {len(ratios)} scenes: {statistics.median(ratios):.3f}")
    if args.set != "standard":
        print("\n".join(_plan_lines(plans["old"], plans["new"])))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
