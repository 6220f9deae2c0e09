"""The exam's exercise from Python: the cubic, the seed's optimum and the optimal plan.

Run: ``python examples/seed_exercise.py`` (``uniplan demo`` prints more, and draws it).
"""

from __future__ import annotations

from planner import Problem, plan

SEED = {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 5, "y": 5, "theta": 0}}
DISC = {"x": 2.5, "y": 2.5, "radius": 1.0}

cases = {
    "cubic, T_f = 1 s (Ex. 3.2)": {**SEED, "method": "cubic", "final_time": 1.0},
    "seed's optimum (Ex. 3.3)": {**SEED, "method": "seed"},
    "optimal": SEED,
    "optimal, disc at (2.5, 2.5)": {**SEED, "obstacles": [DISC]},
}
print(f"{'case':<30} {'status':<11} {'T_f s':>7} {'cost':>8} {'heading error rad':>18}")
for label, data in cases.items():
    result = plan(Problem.from_dict(data))
    check = result.assessment
    print(
        f"{label:<30} {result.status:<11} {result.final_time:7.3f} {result.cost:8.4f} "
        f"{check.boundary_heading:18.2e}"
    )
    if check.certified_lower_bound is not None:
        print(f"{'':<30} proven clearance {check.certified_lower_bound:.4f} m for all t")
