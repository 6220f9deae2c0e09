"""What the optimal planner returns where its NLP found no safe plan, or only a dear one.

Three ways, each judged like any plan (:mod:`planner.result`):

1. **Slower** (ends at rest). Where the best curve breaks only limits, the same path with
   time stretched by :math:`\\alpha > 1` meets them: v and omega scale by
   :math:`1/\\alpha` and dv/dt by :math:`1/\\alpha^2`. With both ends at rest the control
   points do not depend on T_f, so the stretched curve is the same path and keeps its
   clearance.
2. **Along a route** (ends at rest). The shortest route on the exact tangent graph of the
   discs (:mod:`planner.routes`, which finds one whenever start and goal lie in one
   connected part of the free plane), as a collision-free polyline driven straight with
   turns in place at its corners (:mod:`planner.polyline`). It meets every constraint
   whenever the limits fit in the final time.
3. **Ramps, then the route** (moving ends, :func:`between_ramps`). A straight ramp along
   each moving end's heading between its speed and rest, and the route of 2 between the
   ramps' ends, or where the caller can plan it and it costs less (free final time), the
   optimal planner's own plan between them, at rest at both of its ends.

A plan made this way is ``feasible``, never ``optimal``: no solver proved it the best. The
route's plan also replaces a ``feasible`` plan that costs more
(:func:`no_dearer_than_route`).

Where no way gives a safe plan, the best plan comes back with its
:class:`~planner.result.InfeasibleReason`: ``no_route`` (the discs wall in the start, the
goal, or each in its own pocket: the plan is then ``infeasible``, whatever the NLP said,
unless a caller's deadline cut the search),
``end_speed`` (an end's speed is above a speed limit, or too far from the other's for
``a_max`` within the final time: also proven), ``moving_ends`` (an end moves, and neither
the NLP nor the ramps gave a safe plan), ``route_time``
(the route driven within the limits needs more time than the final time allows; proven
where the straight line at the speed limit does too) or ``route_unproven`` (a route exists,
but the plan along it was not proven safe: a proof out of depth, not expected in practice).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import fields, replace
from typing import Any

import numpy as np

from planner import routes, schema
from planner.curve import BezierCurve
from planner.limits import stretch_factor
from planner.phases import Drive, Phase, Phases, Turn
from planner.polyline import (
    MIN_TURN,
    free_run,
    least_duration,
    polyline_phases,
    ramp,
    ramp_length,
)
from planner.problem import Pose, Problem
from planner.result import (
    LIMIT_TOLERANCE,
    InfeasibleReason,
    Plan,
    SolverStats,
    make_plan,
    plan_of_phases,
)

#: ``return_status`` of a plan slowed down from the NLP's best curve.
SLOWED = "Slowed_To_Limits"
#: ``return_status`` of a plan driven along a polyline route.
ALONG_ROUTE = "Polyline_Route"
#: ``return_status`` of a moving end's ramps with the optimal planner's plan between them
#: (``planner.options.fallback`` ``"ramps"``).
RAMPS_THEN_PLAN = "Ramps_Then_Plan"
#: How much faster than the limits a slowed plan still moves, at most (relative).
STRETCH_SLACK = 1e-6
#: A moving end this close to the wheel bound (relative) is at it: the certificate's own
#: tolerance on limits, within which no turn rate is left at that end.
WHEEL_BOUND_SHARE = 1.0 - LIMIT_TOLERANCE


def rescue(
    problem: Problem, best: Plan, plan_inner: Callable[[Problem], Plan | None] | None = None
) -> Plan:
    """A feasible plan for a problem whose best NLP plan is not safe, or ``best`` with the
    reason none could be made (module docstring). ``plan_inner`` plans a problem at rest at
    both ends (the optimal planner), for the stretch between a moving end's ramps."""
    at_rest = problem.start.v == 0.0 and problem.goal.v == 0.0
    if at_rest:
        plan = slowed(problem, best)
        if plan is not None:
            return plan
    route = find_route(problem)
    if isinstance(route, routes.Wall):
        return _refused(best, wall_reason(route))
    if not at_rest:
        reason = end_speed_reason(problem)
        plan = None if reason else between_ramps(problem, best.solver, plan_inner)
        if plan is not None and plan.status == "feasible":
            return plan
        return _refused(
            best, reason or straight_line_time_reason(problem) or moving_reason(problem)
        )
    plan = along_route(problem, best, route)
    if plan is None:
        return _refused(best, route_time_reason(problem, route))
    if plan.status != "feasible":
        return _refused(best, unproven_route_reason(route, plan))
    return plan


def no_dearer_than_route(problem: Problem, best: Plan) -> Plan:
    """``best``, or where it is only ``feasible`` (safe, but no solver proved it the best)
    the plan along the route (:func:`along_route`, or :func:`between_ramps` for moving
    ends) where that is safe and cheaper: a solve that ran out of iterations, or a curve
    slowed to its limits (:func:`slowed`), can end safe but far dearer than the route."""
    if best.status != "feasible" or best.options.get("fallback") in ("route", "ramps"):
        return best
    at_rest = problem.start.v == 0.0 and problem.goal.v == 0.0
    driven = along_route(problem, best) if at_rest else between_ramps(problem, best.solver)
    if driven is None or driven.status != "feasible" or not driven.cost < best.cost:
        return best
    return driven


def find_route(problem: Problem) -> routes.Route | routes.Wall:
    """:func:`planner.routes.find_route` for the problem's ends and inflated discs."""
    centres = problem.disc_centres
    return routes.find_route(
        _position(problem.start),
        _position(problem.goal),
        centres,
        np.array(problem.inflated_radii, dtype=float),
    )


def _position(pose: Pose) -> np.ndarray:
    return np.array([pose.x, pose.y], dtype=float)


def _refused(best: Plan, reason: InfeasibleReason) -> Plan:
    """``best`` with the reason; ``infeasible`` where the reason proves it."""
    status = "infeasible" if reason.proven else best.status
    return replace(best, status=status, infeasible_reason=reason)


def wall_reason(wall: routes.Wall) -> InfeasibleReason:
    """``no_route``: which ends the discs wall in, and the discs of the wall."""
    if wall.start_enclosed and wall.goal_enclosed:
        which = "the start and the goal, each in its own pocket"
    else:
        which = "the start" if wall.start_enclosed else "the goal"
    discs = ", ".join(str(i) for i in wall.discs)
    return InfeasibleReason(
        "no_route",
        f"no route: the inflated discs wall in {which} (obstacles {discs})",
        proven=True,
        obstacles=wall.discs,
    )


def end_speed_reason(problem: Problem) -> InfeasibleReason | None:
    """``end_speed`` where an end's speed breaks a speed limit, or the change of speed
    between the ends needs more than ``a_max`` times the longest final time; else None."""
    lim = problem.limits
    for name, pose in (("start", problem.start), ("goal", problem.goal)):
        for limit, bound in (("v_max", lim.v_max), ("wheel_speed_max", lim.wheel_speed_max)):
            if bound is not None and pose.v > bound:
                return InfeasibleReason(
                    "end_speed",
                    f"{name}.v {pose.v:g} m/s is above limits.{limit} {bound:g} m/s",
                    proven=True,
                )
    longest = _longest_final_time(problem)
    change = abs(problem.goal.v - problem.start.v)
    if lim.a_max is not None and change > lim.a_max * longest:
        return InfeasibleReason(
            "end_speed",
            f"the speed changes by {change:g} m/s between start and goal, more than "
            f"limits.a_max {lim.a_max:g} m/s^2 allows in {longest:g} s",
            proven=True,
        )
    return None


def at_wheel_bound(problem: Problem) -> bool:
    """Whether an end moves at the wheel bound (within :data:`WHEEL_BOUND_SHARE`).

    There :math:`|v| + \\tfrac{b}{2} |\\omega| \\le w_{max}` with :math:`v = w_{max}`
    leaves that end no turn rate: :math:`\\omega = 0`, an equality that no interior
    point meets, and the NLP's solves all fail. The ramps of :func:`between_ramps` meet it
    (straight, at the end's speed), so the planner takes them without a solve.
    """
    bound = problem.limits.wheel_speed_max
    if bound is None:
        return False
    ends = (problem.start.v, problem.goal.v)
    return any(0.0 < v <= bound and v >= WHEEL_BOUND_SHARE * bound for v in ends)


def _longest_final_time(problem: Problem) -> float:
    """The fixed final time, or the largest one the bounds allow, s."""
    return problem.final_time if problem.final_time is not None else problem.final_time_bounds[1]


def moving_reason(problem: Problem) -> InfeasibleReason:
    """``moving_ends``: no safe plan was found, by the NLP or :func:`between_ramps`."""
    moving = [
        f"{name} (v = {pose.v:g} m/s)"
        for name, pose in (("start", problem.start), ("goal", problem.goal))
        if pose.v != 0.0
    ]
    return InfeasibleReason(
        "moving_ends",
        f"a route exists, but no safe plan was found that meets the moving "
        f"{' and '.join(moving)}: neither the NLP nor the fallback, which brakes to rest "
        "straight along the heading (within limits.a_max, in the free run ahead) and "
        "drives the route from there, within the final time",
        proven=False,
    )


def route_time_reason(problem: Problem, route: routes.Route) -> InfeasibleReason:
    """``route_time``: the route driven within the limits takes longer than allowed; proven
    where even the straight line from start to goal at the speed limit takes longer."""
    least = least_duration(problem, route.polyline)
    allowed = _longest_final_time(problem)
    corners = route.polyline.shape[0] - 2
    message = (
        f"the route is {route.length:.3f} m; driven within the limits, stopping at its "
        f"{corners} corners, it takes at least {least:.3f} s, more than the {allowed:g} s "
        "the final time allows"
    )
    straight = _straight_line_too_slow(problem)
    if straight is not None:
        return InfeasibleReason("route_time", f"{message}; no plan can: {straight}", proven=True)
    return InfeasibleReason("route_time", message, proven=False)


def straight_line_time_reason(problem: Problem) -> InfeasibleReason | None:
    """``route_time``, proven, where no plan fits in the final time whatever its ends'
    speeds: the straight line to the goal at the speed bound (``v_max`` or the wheel speed,
    which v cannot pass) takes longer than the final time allows; else None."""
    straight = _straight_line_too_slow(problem)
    if straight is None:
        return None
    allowed = _longest_final_time(problem)
    return InfeasibleReason(
        "route_time",
        f"no plan can: {straight}, more than the {allowed:g} s the final time allows",
        proven=True,
    )


def _straight_line_too_slow(problem: Problem) -> str | None:
    """How long the straight line to the goal takes at the speed bound, where that is
    longer than the final time allows; else None."""
    distance = math.hypot(problem.goal.x - problem.start.x, problem.goal.y - problem.start.y)
    speeds = [b for b in (problem.limits.v_max, problem.limits.wheel_speed_max) if b is not None]
    if not speeds or not distance / min(speeds) > _longest_final_time(problem):
        return None
    return f"the goal is {distance:g} m away, {distance / min(speeds):g} s at {min(speeds):g} m/s"


def unproven_route_reason(route: routes.Route, driven: Plan) -> InfeasibleReason:
    """``route_unproven``: a route exists, but the plan along it was not proven safe. The
    route keeps clear of every disc, so this is the clearance proof running out of depth
    where the route grazes a disc, or a limit that rounding breaks."""
    broken = ", ".join(v.constraint for v in driven.violations)
    kept = routes.KEEP_SHARE * float(route.margins.min())
    return InfeasibleReason(
        "route_unproven",
        f"a route exists ({route.length:.3f} m), but the plan along it was not proven safe "
        f"({broken}); where its gaps are narrowest it keeps only {kept:.2g} m from a disc",
        proven=False,
    )


def slowed(problem: Problem, best: Plan) -> Plan | None:
    """The best plan's path, stretched in time until its limits hold (see the module
    docstring); None unless limits are all that it breaks, or if it would take too long."""
    a = best.assessment
    curve = best.curve
    if not a.violations or not isinstance(curve, BezierCurve):
        return None
    if any(not v.constraint.startswith("limits.") for v in a.violations):
        return None
    alpha = stretch_factor(a.limit_ratios) * (1 + STRETCH_SLACK)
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


def along_route(problem: Problem, best: Plan, route: routes.Route | None = None) -> Plan | None:
    """The route's polyline (by default the shortest route's) driven straight with turns in
    place, judged like any plan (``feasible`` where it meets every constraint); None where
    there is no route, or the limits cannot be met within the final time on it."""
    route = find_route(problem) if route is None else route
    if isinstance(route, routes.Wall):
        return None
    phases = polyline_phases(problem, route.polyline)
    if phases is None:
        return None
    return plan_of_phases(
        problem,
        best.method,
        phases,
        None,
        _stats(best, ALONG_ROUTE),
        _route_options(problem),
    )


def between_ramps(
    problem: Problem,
    solver: SolverStats | None,
    plan_inner: Callable[[Problem], Plan | None] | None = None,
) -> Plan | None:
    """For a moving end: a straight ramp along its heading between its speed and rest
    (:func:`planner.polyline.ramp`), and the shortest route between the ramps' ends at rest
    driven as for ends at rest; judged like any plan. With ``plan_inner`` and a free final
    time, also that planner's plan between the ramps' ends, where it is safe and cheaper.
    ``solver`` is the NLP's work so far (None before any solve), which the plan reports.
    None where a ramp does not fit in the free run along its end's heading, there is no
    route, or the limits cannot be met in the final time."""
    ramps = _ramps(problem)
    if ramps is None:
        return None
    leaving, inner_start, inner_goal, arriving = ramps
    ramps_time = sum(c.final_time for c in (leaving, arriving) if c is not None)
    if problem.time_window[1] - ramps_time <= 0.0:
        return None
    inner = _inner_problem(problem, inner_start, inner_goal, ramps_time)
    route = find_route(inner)
    if isinstance(route, routes.Wall):
        return None
    start_time = 0.0 if leaving is None else leaving.final_time
    middle = polyline_phases(
        inner, route.polyline, (leaving is not None, arriving is not None), start_time
    )
    plans = [] if middle is None else [_ramped(problem, solver, (leaving, middle, arriving))]
    if plan_inner is not None and problem.final_time is None:
        planned = _planned_middle(problem, inner_start, inner_goal, leaving, arriving, plan_inner)
        if planned is not None:
            plans.append(_ramped(problem, solver, (leaving, planned, arriving), "ramps"))
    safe = [p for p in plans if p.status == "feasible"]
    return min(safe, key=lambda p: p.cost) if safe else (plans[0] if plans else None)


def _ramps(
    problem: Problem,
) -> tuple[BezierCurve | None, Pose, Pose, BezierCurve | None] | None:
    """The leaving and arriving ramps (None at an end at rest) and the poses at rest where
    they meet the stretch between; None where a ramp does not fit."""
    centres = problem.disc_centres
    radii = np.array(problem.inflated_radii, dtype=float)
    ends: list[tuple[Pose, BezierCurve | None]] = []
    for pose, arriving in ((problem.start, False), (problem.goal, True)):
        if pose.v == 0.0:
            ends.append((pose, None))
            continue
        # A ramp into the goal runs along its heading, so its room is behind the goal.
        heading = pose.theta + math.pi if arriving else pose.theta
        length = ramp_length(problem, pose.v, free_run(_position(pose), heading, centres, radii))
        if length is None:
            return None
        curve = ramp(_position(pose), pose.theta, pose.v, length, arriving=arriving)
        rest = curve.points[0] if arriving else curve.points[-1]
        ends.append((Pose(float(rest[0]), float(rest[1]), pose.theta), curve))
    (inner_start, leaving), (inner_goal, arriving_ramp) = ends
    return leaving, inner_start, inner_goal, arriving_ramp


def _inner_problem(problem: Problem, start: Pose, goal: Pose, taken: float) -> Problem:
    """The problem between ``start`` and ``goal`` at rest, in the time left after
    ``taken`` s (built without the schema's checks: its ends may sit a micron from a
    disc, as the ramps leave them)."""
    lo, hi = problem.time_window
    return schema.without_checks(
        Problem,
        {
            **{f.name: getattr(problem, f.name) for f in fields(Problem)},
            "start": start,
            "goal": goal,
            "final_time": None if problem.final_time is None else hi - taken,
            "final_time_bounds": (max(lo - taken, 0.0), hi - taken),
        },
    )


def _planned_middle(
    problem: Problem,
    start: Pose,
    goal: Pose,
    leaving: BezierCurve | None,
    arriving: BezierCurve | None,
    plan_inner: Callable[[Problem], Plan | None],
) -> Phases | None:
    """``plan_inner``'s plan from ``start`` to ``goal`` at rest, its phases shifted to
    follow the leaving ramp, with a turn of 0 rad (:data:`MIN_TURN` s) wherever a ramp
    meets one of its drives: they meet at rest with different accelerations, which only a
    turn in place between them may do. None where that plan is not safe, or
    ``plan_inner`` gives none (no time left)."""
    joins = MIN_TURN * sum(c is not None for c in (leaving, arriving))
    taken = sum(c.final_time for c in (leaving, arriving) if c is not None) + joins
    if problem.time_window[1] - taken <= 0.0:
        return None
    made = plan_inner(_inner_problem(problem, start, goal, taken))
    if made is None or made.status not in ("optimal", "feasible") or made.phases is None:
        return None
    items: list[Phase] = []
    clock = 0.0 if leaving is None else leaving.final_time
    if leaving is not None:
        items.append(_still(clock, start))
        clock += MIN_TURN
    items.extend(replace(phase, start_time=phase.start_time + clock) for phase in made.phases.items)
    clock += made.phases.final_time
    if arriving is not None:
        items.append(_still(clock, goal))
    return Phases(tuple(items))


def _still(start_time: float, pose: Pose) -> Turn:
    """A turn in place by 0 rad at ``pose``, :data:`MIN_TURN` s long."""
    return Turn(start_time, MIN_TURN, pose.x, pose.y, np.array([pose.theta, pose.theta]))


def _ramped(
    problem: Problem,
    solver: SolverStats | None,
    parts: tuple[BezierCurve | None, Phases, BezierCurve | None],
    word: str = "route",
) -> Plan:
    """The plan of the leaving ramp, the middle and the arriving ramp (``parts``; a ramp is
    None at an end at rest), judged; ``word`` is its ``planner.options.fallback``."""
    if solver is None:  # no solve before it: the work is billed by the caller
        solver = SolverStats(iterations=0, wall_time_ms=0.0, return_status="", solves=0)
    leaving, middle, arriving = parts
    items: list[Phase] = [] if leaving is None else [Drive(0.0, leaving)]
    items.extend(middle.items)
    if arriving is not None:
        items.append(Drive(middle.final_time, arriving))
    status = ALONG_ROUTE if word == "route" else RAMPS_THEN_PLAN
    return plan_of_phases(
        problem,
        "optimal",  # the optimal planner's fallback
        Phases(tuple(items)),
        None,
        replace(solver, return_status=status, objective=None),
        {**_route_options(problem), "fallback": word},
    )


def _route_options(problem: Problem) -> dict[str, Any]:
    """A route plan's ``planner.options``: the problem's, and the fallback's word (none of
    the NLP plan's own: its pieces, limit scales or turn angles are not this plan's)."""
    return {**vars(problem.options), "fallback": "route"}


def _stats(best: Plan, status: str) -> SolverStats:
    """The NLP's work, with the fallback's word as the return status."""
    assert best.solver is not None
    return replace(best.solver, return_status=status, objective=None)
