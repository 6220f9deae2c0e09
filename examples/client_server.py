"""The Python client against a running service: a plan, a rollout and a refused problem.

Run: ``python examples/client_server.py [URL]`` with ``pip install -e '.[client]'``; start
the service first (``uniplan serve``). Without a URL this starts one on a free loopback port
for the length of the script.
"""

from __future__ import annotations

import sys
from contextlib import nullcontext

from api.client import InvalidProblemError, PlannerClient
from uniplan.loopback import LoopbackServer

PROBLEM = {
    "start": {"x": 0, "y": 0, "theta": 0},
    "goal": {"x": 5, "y": 5, "theta": 0},
    "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
    "robot_radius": 0.2,
}

if __name__ == "__main__":
    server = nullcontext(None) if len(sys.argv) > 1 else LoopbackServer(workers="1")
    with server as started:
        url = sys.argv[1] if started is None else started.url
        with PlannerClient(url, timeout=30) as client:
            plan = client.plan(PROBLEM)
            print(
                f"{url}: {plan.status}, T_f = {plan.final_time:.3f} s, cost "
                f"{plan.cost.total:.4f}, proven clearance "
                f"{plan.clearance.certified_lower_bound:.4f} m, "
                f"{plan.solver.wall_time_ms:.1f} ms in the solver"
            )
            run = client.rollout(
                {"plan": plan.model_dump(mode="json"), "initial_error": {"x": 0.2, "y": -0.1}}
            )
            print(f"tracking from an offset: max P error {run.metrics['max_position_error']:.3f} m")
            try:
                client.plan({**PROBLEM, "start": {"x": 2.5, "y": 2.5}})
            except InvalidProblemError as exc:
                print(f"refused with {exc.status}:", [(e.field, e.message) for e in exc.errors])
