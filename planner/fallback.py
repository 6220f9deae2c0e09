"""What the optimal planner returns where its NLP found no safe plan, for ends at rest.

Two ways, tried in order, each judged like any plan (:mod:`planner.result`):

1. **Slower.** Where the best curve breaks only limits, the same path with time stretched by
   :math:`\\alpha > 1` meets them: v and omega scale by :math:`1/\\alpha` and dv/dt by
   :math:`1/\\alpha^2`. With both ends at rest the control points do not depend on T_f, so
   the stretched curve is the same path and keeps its clearance.
2. **Along a route.** A collision-free polyline on a visibility graph with a small margin,
   driven straight with turns in place at its corners (:mod:`planner.polyline`). It meets
   every constraint whenever such a route exists and the limits fit in the final time.

A plan made this way is ``feasible``, never ``optimal``: no solver proved it the best.
"""

from __future__ import annotations

import math
from dataclasses import replace

from planner import guess
from planner.curve import BezierCurve
from planner.polyline import polyline_phases
from planner.problem import Problem
from planner.result import Plan, SolverStats, make_plan, plan_of_phases

#: ``return_status`` of a plan slowed down from the NLP's best curve.
SLOWED = "Slowed_To_Limits"
#: ``return_status`` of a plan driven along a polyline route.
ALONG_ROUTE = "Polyline_Route"
#: Routes tried for a polyline plan; the margin (m) and vertices of the graph's polygons.
ROUTES, ROUTE_MARGIN, ROUTE_SIDES = 4, 1e-3, 24
#: How much faster than the limits a slowed plan still moves, at most (relative).
STRETCH_SLACK = 1e-6


def rescue(problem: Problem, best: Plan) -> Plan | None:
    """A feasible plan for a rest-to-rest problem whose best NLP plan is not safe; None
    where neither way gives one (moving ends, no route, limits that do not fit in time)."""
    if problem.start.v != 0.0 or problem.goal.v != 0.0:
        return None
    return slowed(problem, best) or along_route(problem, best)


def slowed(problem: Problem, best: Plan) -> Plan | None:
    """The best plan's path, stretched in time until its limits hold (see the module
    docstring); None unless limits are all that it breaks, or if it would take too long."""
    a = best.assessment
    curve = best.curve
    if not a.violations or not isinstance(curve, BezierCurve):
        return None
    if any(not v.constraint.startswith("limits.") for v in a.violations):
        return None
    # Stretch alpha: v, omega and the wheel speeds fall as 1/alpha, dv/dt as 1/alpha^2.
    needed = [
        math.sqrt(ratio) if name == "a_max" else ratio for name, ratio in a.limit_ratios.items()
    ]
    alpha = max(needed) * (1 + STRETCH_SLACK)
    final_time = curve.final_time * alpha
    lo, hi = (
        (problem.final_time, problem.final_time)
        if problem.final_time is not None
        else problem.final_time_bounds
    )
    if not lo <= final_time <= hi:
        return None
    plan = make_plan(
        problem,
        best.method,
        BezierCurve(curve.points, final_time),
        None,
        _stats(best, SLOWED),
        {**best.options, "fallback": "slowed"},
    )
    return plan if plan.status == "feasible" else None


def along_route(problem: Problem, best: Plan) -> Plan | None:
    """The first polyline route whose straight drive with turns in place meets every
    constraint; None if there is none."""
    routes = guess.graph_routes(problem, ROUTES, margin=ROUTE_MARGIN, sides=ROUTE_SIDES)
    for route in routes:
        phases = polyline_phases(problem, route)
        if phases is None:
            return None  # the limits cannot be met in time on any route this long
        plan = plan_of_phases(
            problem,
            best.method,
            phases,
            None,
            _stats(best, ALONG_ROUTE),
            {**best.options, "fallback": "route"},
        )
        if plan.status == "feasible":
            return plan
    return None


def _stats(best: Plan, status: str) -> SolverStats:
    """The NLP's work, with the fallback's word as the return status."""
    assert best.solver is not None
    return replace(best.solver, return_status=status, objective=None)
