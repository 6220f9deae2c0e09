"""Plans of a problem set on two versions of the code, compared: status, cost, time, solves.

Run ``python benchmarks/plan_sets.py record --set turns old.jsonl`` on the old code (a
worktree) and on the new, then ``python benchmarks/plan_sets.py compare old.jsonl
new.jsonl``. ``--every N`` records every N-th problem; ``--match TEXT`` only those whose
name holds TEXT (``--match omega`` with ``--set turns``: the 56 under a turn-rate limit).

The sets:

- ``turns`` (426 problems, 10-20 minutes): where the robot at rest must turn, with and
  without a turn-rate limit: the named turn-around (with no limit, ``omega_max`` 1 rad/s,
  and v_max 0.5 m/s as well), the turnaround scenes of
  ``uniplan.suites.generate(seed=0, count=45)``, every 2nd goal of the 648-goal sweep of
  ``benchmarks/turns_at_rest.py`` and every 12th under ``omega_max`` 1. Each is planned
  once, the solver cache shared (so warm after the first few).
- ``long-limits`` (96 problems, 2-8 minutes): the planner benchmark's 24 long fields under
  each of four limit kinds (``bench_planner.LONG_LIMIT_CASES``), each planned cold (its
  solvers built) and then warm; ``ms`` is the warm plan, ``cold_ms`` the first.
- ``moving-ends`` (216 problems, 5-15 minutes): a moving start or goal at 0.5, 0.97 and
  1.0 of 0.8 m/s under v_max 0.8 m/s (alone, with ``omega_max`` 1 and with ``a_max``
  0.5) or the wheel-speed bound 0.8 m/s, on the exam's problem open and with its disc, 4
  random 10 m fields and the first 20 m field of 20 and 64 discs and 30 m of 20 discs;
  each planned once, its wall time capped at 20 s.

The records are JSON lines; ``compare`` lists each plan whose status or cost moved and
each group's times and solves.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: Named turn-around: a goal behind and to the left of a start at rest, facing back.
TURN_AROUND = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
    "goal": {"x": -2.0, "y": 1.5, "theta": math.pi},
}


def problems(which: str = "turns") -> dict[str, dict[str, Any]]:
    """The problems of set ``which`` (module docstring), by a unique name."""
    if which == "long-limits":
        return _long_limits()
    if which == "moving-ends":
        return _moving_ends()
    from benchmarks.turns_at_rest import _sweep
    from uniplan.suites import generate

    out: dict[str, dict[str, Any]] = {
        "turn-around": TURN_AROUND,
        "turn-around omega 1": {**TURN_AROUND, "limits": {"omega_max": 1.0}},
        "turn-around v 0.5 omega 1": {**TURN_AROUND, "limits": {"v_max": 0.5, "omega_max": 1.0}},
    }
    out.update({s.id: s.problem for s in generate(seed=0, count=45) if "turnaround" in s.id})
    for i, goal in enumerate(_sweep()):
        if i % 2 == 0:
            out[f"sweep {i}"] = goal
        if i % 12 == 0:
            out[f"sweep {i} omega 1"] = {**goal, "limits": {"omega_max": 1.0}}
    return out


def _long_limits() -> dict[str, dict[str, Any]]:
    from benchmarks.bench_planner import LONG_LIMIT_CASES, _long_fields

    out: dict[str, dict[str, Any]] = {}
    for length, count, fields in _long_fields(4):
        for seed, problem in enumerate(fields):
            for label, limits in LONG_LIMIT_CASES:
                name = f"{length:.0f} m / {count} discs / {seed}, {label}"
                out[name] = {**problem.to_dict(), "limits": limits}
    return out


#: The limit sets of ``moving-ends``: each bounds the speed (or the wheels) at 0.8 m/s.
MOVING_LIMITS = {
    "v": {"v_max": 0.8},
    "v+w": {"v_max": 0.8, "omega_max": 1.0},
    "a": {"v_max": 0.8, "a_max": 0.5},
    "wheel": {"wheel_speed_max": 0.8, "track_width": 0.3},
}


def _moving_ends() -> dict[str, dict[str, Any]]:
    from benchmarks.bench_planner import _long_fields
    from benchmarks.scenes import named_scenes, random_fields

    scenes = named_scenes()
    bases = {"seed+disc": scenes["seed + 1 disc"], "open": scenes["seed"]}
    bases.update({f"rf{i}": d for i, d in enumerate(random_fields(4, seed=7))})
    groups = _long_fields(1)
    bases.update({f"long{i}": groups[i][2][0].to_dict() for i in (0, 2, 4)})
    out: dict[str, dict[str, Any]] = {}
    for base_name, base in bases.items():
        for label, limits in MOVING_LIMITS.items():
            for end in ("start", "goal"):
                for share in (0.5, 0.97, 1.0):
                    data = json.loads(json.dumps(base))
                    data["limits"], data[end] = limits, {**data[end], "v": 0.8 * share}
                    data.setdefault("options", {})["max_wall_time"] = 20.0
                    out[f"{base_name}/{label}/{end}/{share}"] = data
    return out


def record(path: Path, which: str, every: int, match: str = "") -> None:
    from planner import Problem, plan

    chosen = [(name, data) for name, data in problems(which).items() if match in name]
    if not chosen:
        raise SystemExit(f"no problem of set {which!r} has {match!r} in its name")
    with path.open("w") as out:
        for name, data in chosen[::every]:
            problem = Problem.from_dict(data)
            began = time.perf_counter()
            made = plan(problem)
            cold = 1e3 * (time.perf_counter() - began)
            if which == "long-limits":  # the first plan built its solvers: time a warm one
                began = time.perf_counter()
                made = plan(problem)
            row = {
                "name": name,
                "status": made.status,
                "cost": float(made.cost),
                "ms": 1e3 * (time.perf_counter() - began),
                "cold_ms": cold,
                "solves": made.solver.solves if made.solver else 0,
            }
            out.write(json.dumps(row) + "\n")
            out.flush()


def compare(old_path: Path, new_path: Path) -> None:
    old = {r["name"]: r for r in map(json.loads, old_path.read_text().splitlines())}
    new = {r["name"]: r for r in map(json.loads, new_path.read_text().splitlines())}
    common = [name for name in old if name in new]
    moved = [
        name
        for name in common
        if old[name]["status"] != new[name]["status"]
        or not math.isclose(old[name]["cost"], new[name]["cost"], rel_tol=1e-9)
    ]
    print(f"{len(common)} problems in both; {len(moved)} plans moved")
    for name in moved:
        a, b = old[name], new[name]
        change = 100.0 * (b["cost"] / a["cost"] - 1.0) if a["cost"] else math.nan
        print(
            f"  {name:28s} {a['status']:9s} {a['cost']:.6f} -> {b['status']:9s} "
            f"{b['cost']:.6f} ({change:+.4f}%)"
        )
    groups = {"omega_max 1": lambda n: "omega" in n, "no limit": lambda n: "omega" not in n}
    if any(", " in n for n in common):  # long-limits: one group per limit kind
        kinds = sorted({n.split(", ", 1)[1] for n in common})
        groups = {k: (lambda n, k=k: n.split(", ", 1)[1] == k) for k in kinds}
    for label, member in groups.items():
        names = [n for n in common if member(n)]
        if names:
            ratios = [new[n]["ms"] / old[n]["ms"] for n in names]
            medians = [statistics.median(r[n]["ms"] for n in names) for r in (old, new)]
            print(
                f"  {label}: {len(names)} problems, time {sum(old[n]['ms'] for n in names):.0f}"
                f" -> {sum(new[n]['ms'] for n in names):.0f} ms (median {medians[0]:.0f} -> "
                f"{medians[1]:.0f} ms), median ratio {statistics.median(ratios):.2f}, solves "
                f"{sum(old[n]['solves'] for n in names)} -> {sum(new[n]['solves'] for n in names)}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("path", type=Path)
    sets = ("turns", "long-limits", "moving-ends")
    rec.add_argument("--set", dest="which", choices=sets, default="turns")
    rec.add_argument("--every", type=int, default=1, help="record every N-th problem")
    rec.add_argument("--match", default="", help="only the problems whose name holds this")
    cmp = sub.add_parser("compare")
    cmp.add_argument("old", type=Path)
    cmp.add_argument("new", type=Path)
    args = parser.parse_args()
    if args.command == "record":
        record(args.path, args.which, args.every, args.match)
    else:
        compare(args.old, args.new)


if __name__ == "__main__":
    main()
