"""Plan through a seeded random field of 14 discs and check the proof of clearance.

Run: ``python examples/obstacle_field.py [SEED]``; with matplotlib installed
(``pip install -e '.[plot]'``) it also writes ``obstacle_field.png``.
"""

from __future__ import annotations

import sys

import numpy as np

from planner import Problem, plan
from planner.curve import sample
from uniplan.suites import generate

seed = int(sys.argv[1]) if len(sys.argv) > 1 else 0
scenario = generate(["random-dense"], seed=seed, count=1)[0]
problem = Problem.from_dict(scenario.problem)
result = plan(problem)
check = result.assessment
print(
    f"{scenario.id} (seed {seed}): {len(problem.obstacles)} discs, robot radius "
    f"{problem.robot_radius} m -> {result.status}, T_f = {result.final_time:.2f} s, "
    f"cost {result.cost:.3f}, {result.solver.solves} solves in {result.solver.wall_time_ms:.0f} ms"
)
print(f"proven clearance for all t: {check.certified_lower_bound:.4f} m")

# An independent look: the distance to every inflated disc on a fine grid.
t = np.linspace(0.0, result.final_time, 20001)
path = sample(result.curve, t)
gaps = [
    np.hypot(path.x - d.x, path.y - d.y) - r
    for d, r in zip(problem.obstacles, problem.inflated_radii, strict=True)
]
print(f"smallest distance on a 20001-point grid: {np.min(gaps):.4f} m")

try:
    from uniplan import plot
except ImportError:
    print("(no picture: pip install -e '.[plot]')")
else:
    ax = plot.plot_plan(result, problem)
    ax.figure.savefig("obstacle_field.png", dpi=150)
    print("picture: obstacle_field.png")
