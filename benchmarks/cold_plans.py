"""Cold plans: the first plan of a fresh process (solver builds included, imports not),
on this tree and optionally an old one, alternating, median of ``--repeats``.

Run: ``python benchmarks/cold_plans.py [--old ../old-checkout]`` (about a minute a tree).

A cold plan is what every ``uniplan plan`` on the command line pays. The scenes: the
planner benchmark's exam problem with and without its disc (and with it under v_max 0.8
m/s, whose drive rides the limit in pieces), 10 discs, the turn-around, and four of its
long fields. The table gives each tree's median cold time and build time
(``solver.build_time_ms``), and whether both trees made the same plan.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
SCENES = (
    "seed",
    "seed + 1 disc",
    "seed + 1 disc, v_max 0.8",
    "10 discs",
    "turn-around",
    "long 30 40 1",
    "long 20 20 2",
    "long 30 64 0",
    "long 20 64 2",
)
#: One cold plan in a fresh process: prints [ms, build ms, status, cost].
_CHILD = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from benchmarks.scenes import long_field, named_scenes
from planner import Problem, plan
name = sys.argv[2]
if name.startswith("long "):
    length, discs, seed = map(int, name.split()[1:])
    data = long_field(length, discs, seed)
else:
    scene, _, limit = name.partition(", v_max ")
    data = named_scenes()[scene]
    if limit:
        data = {**data, "limits": {"v_max": float(limit)}}
problem = Problem.from_dict(data)
began = time.perf_counter()
made = plan(problem)
ms = 1e3 * (time.perf_counter() - began)
print(json.dumps([ms, made.solver.build_time_ms, made.status, made.cost]))
"""


def _cold(tree: Path, scene: str) -> list:  # type: ignore[type-arg]
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(tree), scene],
        capture_output=True,
        text=True,
        check=True,
        cwd=tree,
    )
    return json.loads(out.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, help="checkout of the old code")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    trees = {"new": HERE, **({"old": args.old.resolve()} if args.old else {})}
    runs: dict[tuple[str, str], list] = {}  # type: ignore[type-arg]
    for _ in range(args.repeats):
        for scene in SCENES:
            for label, tree in trees.items():
                runs.setdefault((scene, label), []).append(_cold(tree, scene))
    labels = list(trees)
    print(
        "| scene | "
        + " | ".join(f"{t} cold ms | {t} build ms" for t in labels)
        + (" | new/old | same plan |" if "old" in trees else " | status |")
    )
    print("|---" * (1 + 2 * len(labels) + (2 if "old" in trees else 1)) + "|")
    for scene in SCENES:
        cells, medians = [], {}
        for label in labels:
            rows = runs[(scene, label)]
            medians[label] = statistics.median(r[0] for r in rows)
            cells += [f"{medians[label]:.0f}", f"{statistics.median(r[1] for r in rows):.0f}"]
        last = runs[(scene, "new")][0]
        if "old" in trees:
            before = runs[(scene, "old")][0]
            same = before[2] == last[2] and math.isclose(before[3], last[3], rel_tol=1e-9)
            cells += [f"{medians['new'] / medians['old']:.2f}", str(same)]
        else:
            cells.append(last[2])
        print(f"| {scene} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
