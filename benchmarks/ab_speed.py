"""Old code against new on the planner benchmark's scenes, measured in the same run.

Run: ``python benchmarks/ab_speed.py --old ../old-checkout`` (a few minutes), where the old
checkout is, for example, ``git worktree add ../old-checkout <commit>``.

Each round runs one process on the old tree and one on this tree, alternately, and each
times warm plans of every scene (the named scenes and the random fields); alternating the
processes spreads the machine's load over both. It prints each scene's median over all
rounds, old and new, and their ratio.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def _worker(tree: Path, repeats: int) -> None:
    """Times warm plans of every scene with the ``planner`` of ``tree``; prints JSON."""
    sys.path.insert(0, str(tree))
    from benchmarks.scenes import named_scenes, random_fields
    from planner import Problem, plan

    scenes = dict(named_scenes())
    fields = random_fields(40)
    out: dict[str, list[float]] = {}
    for name, data in scenes.items():
        problem = Problem.from_dict(data)
        plan(problem)  # builds its solvers
        out[name] = []
        for _ in range(repeats):
            began = time.perf_counter()
            plan(problem)
            out[name].append(1e3 * (time.perf_counter() - began))
    problems = [Problem.from_dict(data) for data in fields]
    for problem in problems:
        plan(problem)
    out["random fields (sum)"] = []
    for _ in range(max(1, repeats // 10)):
        began = time.perf_counter()
        for problem in problems:
            plan(problem)
        out["random fields (sum)"].append(1e3 * (time.perf_counter() - began))
    print(json.dumps(out))


def _run(tree: Path, repeats: int) -> dict[str, list[float]]:
    command = [sys.executable, __file__, "--worker", str(tree), "--repeats", str(repeats)]
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, help="checkout of the old code")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=30, help="warm plans a scene a round")
    args = parser.parse_args()
    if args.worker is not None:
        _worker(args.worker, args.repeats)
        return 0
    if args.old is None:
        parser.error("--old is required")
    old: dict[str, list[float]] = {}
    new: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        for tree, into in ((args.old.resolve(), old), (HERE, new)):
            for name, times in _run(tree, args.repeats).items():
                into.setdefault(name, []).extend(times)
    print(f"{'scene':<22} {'old ms':>8} {'new ms':>8} {'new/old':>8}")
    for name in old:
        a, b = statistics.median(old[name]), statistics.median(new[name])
        print(f"{name:<22} {a:8.2f} {b:8.2f} {b / a:8.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
