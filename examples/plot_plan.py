"""Plan around a disc and draw it: the plan in the plane, and v, omega, dv/dt against time.

Run: ``python examples/plot_plan.py [output.png]`` (needs ``pip install -e '.[plot]'``);
it writes ``plan.png`` in the working folder by default (``docs/plan.png``, the figure of
docs/usage.md, is made the same way).
"""

from __future__ import annotations

import sys
from pathlib import Path

from planner import Problem, plan
from uniplan.plot import plan_figure, save

PROBLEM = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
    "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
    "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
    "robot_radius": 0.2,
}


def main(output: Path) -> None:
    problem = Problem.from_dict(PROBLEM)
    result = plan(problem)
    fig = plan_figure(result, problem)  # plot_plan on the left, plot_profiles on the right
    print(f"{result.status}, T_f = {result.final_time:.2f} s, cost {result.cost:.3f}")
    print(f"wrote {save(fig, output)}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("plan.png"))
