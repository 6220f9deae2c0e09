"""Record the plans of a fixed scene set, or compare them with a recording: a refactor check.

Run ``python benchmarks/record_plans.py record before.json`` on the old code and
``python benchmarks/record_plans.py compare before.json`` on the new (run times:
docs/tuning.md).

The scenes are the planner benchmark's (named, and its random fields), a standard suite, and
the named scenes with limits or a fixed final time.
For each it records the status, cost, final time and control points of the plan (each
phase's, for a plan of pieces or with turns in place), planned cold with a fresh solver
cache; ``compare`` reports the largest difference of each and exits
1 when any exceeds ``--tolerance`` or a status changed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.scenes import named_scenes, random_fields
from planner import Problem, plan
from uniplan.suites import generate


def scenes(fields: int, suite_seed: int, count: int) -> dict[str, dict[str, Any]]:
    """Named scenes, random fields and a standard suite, by a unique name."""
    out = dict(named_scenes())
    out.update({f"field {i}": data for i, data in enumerate(random_fields(fields))})
    out.update({s.id: s.problem for s in generate(seed=suite_seed, count=count)})
    # Limits and fixed final times: the limit rows, and the safeguards where they are needed.
    limited = {
        "v_max": {"v_max": 0.8},
        "omega_max": {"v_max": 0.5, "omega_max": 1.0},
        "a_max": {"a_max": 0.5},
        "wheels": {"wheel_speed_max": 1.0, "track_width": 0.4},
    }
    for label, limits in limited.items():
        for name in ("seed", "seed + 1 disc", "turn-around"):
            out[f"{name}, {label}"] = {**out[name], "limits": limits}
    out["seed, T = 4 s"] = {**out["seed"], "final_time": 4.0}
    return out


def record(names: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """What each scene's plan is: status, cost, final time, the control points of one
    curve, and each phase's kind, duration and numbers (a drive's control points, a turn's
    headings)."""
    out = {}
    for name, data in names.items():
        result = plan(Problem.from_dict(data))
        points = getattr(result.curve, "points", None)
        out[name] = {
            "status": result.status,
            "cost": result.cost,
            "final_time": result.final_time,
            "points": None if points is None else points.tolist(),
            "phases": [_phase(item) for item in result.phases.items],
        }
    return out


def _phase(item: Any) -> dict[str, Any]:
    numbers = item.curve.bezier_points() if item.kind == "drive" else item.theta
    return {"kind": item.kind, "duration": item.duration, "numbers": numbers.ravel().tolist()}


def compare(before: dict[str, Any], after: dict[str, Any]) -> tuple[float, list[str]]:
    """The largest absolute difference of any number, and the scenes whose status moved."""
    worst = 0.0
    moved = []
    for name, old in before.items():
        new = after[name]
        if old["status"] != new["status"]:
            moved.append(f"{name}: {old['status']} -> {new['status']}")
        worst = max(worst, abs(old["cost"] - new["cost"]))
        worst = max(worst, abs(old["final_time"] - new["final_time"]))
        if old["points"] is None or new["points"] is None:
            if old["points"] != new["points"]:
                moved.append(f"{name}: one curve <-> phases, cost {old['cost']} -> {new['cost']}")
        else:
            for p, q in zip(old["points"], new["points"], strict=True):
                worst = max(worst, abs(p[0] - q[0]), abs(p[1] - q[1]))
        worst = max(worst, _phases_differ(name, old, new, moved))
    return worst, moved


def _phases_differ(name: str, old: dict[str, Any], new: dict[str, Any], moved: list[str]) -> float:
    """The largest difference of the two plans' phases (a recording without phases: 0),
    noting in ``moved`` a plan whose phases changed kind or count."""
    if "phases" not in old or "phases" not in new:
        return 0.0
    kinds = [p["kind"] for p in old["phases"]], [p["kind"] for p in new["phases"]]
    if kinds[0] != kinds[1]:
        moved.append(f"{name}: phases {' '.join(kinds[0])} -> {' '.join(kinds[1])}")
        return 0.0
    worst = 0.0
    for a, b in zip(old["phases"], new["phases"], strict=True):
        worst = max(worst, abs(a["duration"] - b["duration"]))
        if len(a["numbers"]) != len(b["numbers"]):
            moved.append(f"{name}: a {a['kind']} phase changed its degree")
            continue
        for p, q in zip(a["numbers"], b["numbers"], strict=True):
            worst = max(worst, abs(p - q))
    return worst


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=["record", "compare"])
    parser.add_argument("file", type=Path)
    parser.add_argument("--fields", type=int, default=40)
    parser.add_argument("--suite-seed", type=int, default=7)
    parser.add_argument("--count", type=int, default=10)
    parser.add_argument("--tolerance", type=float, default=1e-9)
    args = parser.parse_args()
    plans = record(scenes(args.fields, args.suite_seed, args.count))
    if args.mode == "record":
        args.file.write_text(json.dumps(plans, indent=0))
        print(f"recorded {len(plans)} plans in {args.file}")
        return 0
    worst, moved = compare(json.loads(args.file.read_text()), plans)
    print(f"{len(plans)} plans; largest difference {worst:.3g}; {len(moved)} statuses moved")
    for line in moved:
        print("  " + line)
    return 0 if worst <= args.tolerance and not moved else 1


if __name__ == "__main__":
    raise SystemExit(main())
