"""Turns in place at a start or goal at rest, where turning is cheaper than curving.

A differential drive at rest can rotate on the spot. A turn by :math:`\\Delta` rad at a
constant rate over d s costs

.. math:: w_\\omega \\Delta^2 / d + w_T d,

least at :math:`d = |\\Delta| \\sqrt{w_\\omega / w_T}`, or at the shortest d the turn-rate and
wheel limits allow (:func:`planner.polyline.turn_times`). Either way the turn's cost is
linear in :math:`|\\Delta|`, while a curve that leaves a rest start against its heading pays
for the turn in speed or in a loop. The plan is then a turn, the drive from the turned
heading (its own optimal NLP, of one curve or of pieces), and a turn at the goal:

.. math:: J(a, b) = c_0(a) + J_{drive}(\\theta_0 + a, \\theta_f - b) + c_f(b).

Where an end's heading points away from the route's first (or last) leg by more than
:func:`turn_threshold` (:data:`TURN_FROM`, less on a short trip), :func:`with_turns`
minimises J over the start's turn a, then the goal's turn b, each by parabolic
interpolation between no turn and a turn onto the leg, and keeps the cheaper of that plan
and the plan without turns. Its status is ``optimal`` when the drive's NLP converged and the
search settled inside its interval (a stationary turn angle) at one end; a plan that turns
at both ends is ``feasible``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from planner.curve import BezierCurve
from planner.errors import InvalidProblem
from planner.phases import Drive, Phase, Phases, Turn
from planner.polyline import EFFORT, turn_times
from planner.problem import Pose, Problem
from planner.result import InfeasibleReason, Plan, SolverStats, better_plan, plan_of_phases
from planner.schema import MIN_TIME

FloatArray = NDArray[np.float64]

#: An end's heading must point away from its route leg by more than this (rad) for a turn to
#: be tried: below it the curve's own turn near rest costs less than a turn in place
#: (docs/tuning.md).
TURN_FROM = math.radians(90.0)
#: The turn angle's search stops at a step below this, rad.
ANGLE_TOLERANCE = math.radians(2.0)
#: Parabolic steps of the turn angle's search after its first three angles.
PARABOLIC_STEPS = 4
#: Under a turn-rate limit a drive is planned first from an optimal drive at most this far
#: from its own turns (rad, |start turn step| + |goal turn step|): a farther neighbour's
#: optimum can keep a loop that the drive's own guesses do not have (docs/tuning.md).
WARM_REACH = math.radians(45.0)
#: A plan of turns must cost this fraction less than the plan without, or it is not worth the
#: stop it makes.
MIN_SAVING = 1e-4
#: ``solver.return_status`` of a plan that is one turn in place (no solver runs).
TURN_ONLY = "Turn_In_Place"
#: Plans the drive of a problem (the optimal planner without turns), given a plan to warm
#: start from and the caller's deadline in s from now.
Planner = Callable[[Problem, "Plan | None", "float | None"], Plan]


@dataclass
class _Search:
    """The plans tried so far: the cheapest safe one, and the work of all of them.

    ``wall_left`` is what remains of ``options.max_wall_time`` (s, solver builds excluded)
    and ``deadline_left`` of the caller's deadline (s, builds included), both from
    ``began``; past either no drive is planned and :attr:`cut` records it.
    """

    problem: Problem
    planner: Planner
    began: float
    wall_left: float | None
    deadline_left: float | None
    best: Plan
    price: float
    iterations: int = 0
    solves: int = 0
    build_ms: float = 0.0
    cut: bool = False
    #: The optimal drives planned, by their (start, goal) turns (rad).
    drives: dict[tuple[float, float], Plan] = field(default_factory=dict)
    #: The turns whose drive was planned from a neighbouring drive only (:meth:`drive`).
    warm_only: set[tuple[float, float]] = field(default_factory=set)

    def _left(self) -> tuple[float | None, float | None]:
        elapsed = time.perf_counter() - self.began
        wall = None if self.wall_left is None else self.wall_left - elapsed + 1e-3 * self.build_ms
        deadline = None if self.deadline_left is None else self.deadline_left - elapsed
        return wall, deadline

    def drive(self, sub: Problem, turns: tuple[float, float]) -> Plan | None:
        """The plan of the drive ``sub`` between headings turned by ``turns``, within what
        is left of the deadlines; None, and :attr:`cut`, once they have passed.

        Each drive is planned from the planner's own guesses, as a problem of its own:
        warm starts from a neighbouring angle's drive carried its loop into plans that a
        cold start makes far cheaper. Only where that drive is not optimal is it planned
        again from the nearest optimal drive, and the better of the two kept.

        Under a turn-rate limit the order is the other way round where the nearest optimal
        drive is within :data:`WARM_REACH`: the own guesses break the rate rows, and their
        solves mostly fail and run to their cap, while a nearby optimal drive is a start that
        converges (a far one's optimum can keep a loop the own guesses do not have). Such a
        drive, planned from a neighbour alone, is recorded in :attr:`warm_only`;
        :func:`with_turns` plans the one it keeps from its own guesses as well
        (:meth:`from_own_guesses`).
        """

        def step(other: tuple[float, float]) -> float:
            return abs(other[0] - turns[0]) + abs(other[1] - turns[1])

        near = min(self.drives, key=step, default=None)
        starts: list[Plan | None] = [None] if near is None else [None, self.drives[near]]
        if sub.limits.omega_max is not None and near is not None and step(near) <= WARM_REACH:
            starts.reverse()
        best: Plan | None = None
        own_guesses = False
        for warm in starts:
            planned = self._planned(sub, warm)
            own_guesses = own_guesses or warm is None
            best = better_plan(best, planned)
            if planned is None or planned.status == "optimal":
                break
        if best is not None and not own_guesses:
            self.warm_only.add(turns)
        self._keep(turns, best)
        return best

    def from_own_guesses(self, sub: Problem, turns: tuple[float, float]) -> Plan | None:
        """The drive ``sub`` at ``turns`` planned from the planner's own guesses; it
        replaces the drive kept there where it is optimal and cheaper. It is returned
        either way: the plan around it replaces the best where it is safe and cheaper, as
        every trial's does."""
        self.warm_only.discard(turns)
        planned = self._planned(sub, None)
        kept = self.drives.get(turns)
        if kept is None or (planned is not None and planned.cost < kept.cost):
            self._keep(turns, planned)
        return planned

    def _keep(self, turns: tuple[float, float], planned: Plan | None) -> None:
        if planned is not None and planned.status == "optimal":
            self.drives[turns] = planned

    def _planned(self, sub: Problem, warm: Plan | None) -> Plan | None:
        wall, deadline = self._left()
        if (wall is not None and wall <= 0.0) or (deadline is not None and deadline <= 0.0):
            self.cut = True
            return None
        if wall is not None:
            sub = replace(sub, options=replace(sub.options, max_wall_time=wall))
        planned = self.planner(sub, warm, deadline)
        assert planned.solver is not None
        self.iterations += planned.solver.iterations
        self.solves += planned.solver.solves
        self.build_ms += planned.solver.build_time_ms
        self.cut = self.cut or planned.status == "timeout"
        return planned

    def offer(self, made: Plan) -> None:
        """Keep ``made`` if it is safe and cheaper than the best so far (a safe plan of
        turns whose angle is not yet proven stationary still beats a costlier one)."""
        safe = made.status in ("optimal", "feasible")
        best_safe = self.best.status in ("optimal", "feasible")
        turned = self.best.options.get("turns_in_place") is not None
        least = self.best.cost * (1.0 - (0.0 if turned else MIN_SAVING))
        if safe and (not best_safe or made.cost < least):
            self.best = made


def turn_angles(problem: Problem, route: FloatArray | None) -> tuple[float, float]:
    """The largest turns worth trying at the start and at the goal (rad, signed, 0 for
    none): onto the first and last legs of ``route`` (K, 2) (the straight line where it is
    None), the shorter way round, where the end is at rest and its heading points away from
    the leg by more than :func:`turn_threshold`."""
    if route is None:
        route = np.array([[problem.start.x, problem.start.y], [problem.goal.x, problem.goal.y]])
    first, last = route[1] - route[0], route[-1] - route[-2]
    start_turn = math.remainder(math.atan2(first[1], first[0]) - problem.start.theta, 2 * math.pi)
    goal_turn = math.remainder(problem.goal.theta - math.atan2(last[1], last[0]), 2 * math.pi)
    threshold = turn_threshold(problem)
    return (
        start_turn if problem.start.v == 0.0 and abs(start_turn) > threshold else 0.0,
        goal_turn if problem.goal.v == 0.0 and abs(goal_turn) > threshold else 0.0,
    )


def turn_threshold(problem: Problem) -> float:
    r"""How far (rad) an end's heading must point from its leg for a turn to be tried:
    :data:`TURN_FROM`, or less on a short trip.

    A turn in place by :math:`\Delta` costs :math:`2 \sqrt{w_\omega w_T} |\Delta|` at its
    best duration; a curve that turns by :math:`\Delta` over a trip of length D, in about
    the straight drive's best time :math:`D \sqrt{1.2 / w_T}`, pays about
    :math:`w_\omega \Delta^2 \sqrt{w_T} / (D \sqrt{1.2})`. The turn costs less once

    .. math:: |\Delta| > 2 \sqrt{1.2}\, D / \sqrt{w_\omega},

    which is below 90 degrees on trips shorter than about 0.23 m (w_omega 0.1): a 1 cm
    hop 90 degrees off cost 1.7 times as much as one curve (docs/tuning.md). Only with a
    free final time and both weights positive, and not under a turn-rate or wheel limit,
    whose slower turns cost more than this reckons.
    """
    w_omega, lim = problem.weights.omega, problem.limits
    reckoned = w_omega > 0.0 and problem.weights.time > 0.0 and problem.final_time is None
    if not reckoned or lim.omega_max is not None or lim.wheel_speed_max is not None:
        return TURN_FROM  # a rate-limited turn, or a time not its own, costs otherwise
    distance = math.hypot(problem.goal.x - problem.start.x, problem.goal.y - problem.start.y)
    return min(TURN_FROM, 2.0 * math.sqrt(EFFORT) * distance / math.sqrt(w_omega))


def with_turns(
    problem: Problem,
    planner: Planner,
    base: Plan,
    route: FloatArray | None,
    deadline_s: float | None = None,
) -> Plan:
    """``base`` (the plan without turns), or a cheaper plan that turns in place at a rest
    end (module docstring); the work of every drive planned is added to its solver stats.
    Where the drive of the plan kept came from a neighbouring drive alone (under a
    turn-rate limit, :meth:`_Search.drive`), it is planned from its own guesses as well.

    Parameters
    ----------
    problem : Problem
    planner : callable
        Plans a drive: ``planner(problem, warm_start, deadline_s)``.
    base : Plan
        The plan of ``problem`` without turns.
    route : ndarray, shape (K, 2), optional
        A collision-free route from start to goal, m, whose end legs the turns head onto
        (the straight line where it is None).
    deadline_s : float, optional
        Where the caller's deadline is, s from now: no drive is planned after it.
    """
    limits = turn_angles(problem, route)
    reason = base.infeasible_reason
    if limits == (0.0, 0.0) or base.solver is None or (reason is not None and reason.proven):
        return base
    search = _Search(
        problem,
        planner,
        time.perf_counter(),
        wall_left(problem, base.solver),
        deadline_s,
        base,
        _price(problem, base),
    )
    turns = [0.0, 0.0]
    settled = True
    for end, limit in enumerate(limits):
        if limit != 0.0:
            turns[end], stationary = _search_angle(search, turns, end, limit)
            settled = settled and (stationary or turns[end] == 0.0)
    kept = search.best.options.get("turns_in_place")
    if kept is not None and (kept[0], kept[1]) in search.warm_only and not search.cut:
        # A neighbour's loop can carry over into a warm drive: try the own guesses there.
        # The search is done, so running out of time here only ends this one try.
        _turned_plan(search, kept[0], kept[1], search.from_own_guesses)
        search.cut = False
    # Each end's angle is searched once, the other's held: both together are not proven.
    return _with_work(search, base.solver, settled and 0.0 in turns)


def turn_only(problem: Problem) -> Plan:
    """The plan of a goal at the start's position: one turn in place, the shorter way round.

    It is the optimum: any heading profile over d s has :math:`\\int \\omega^2 dt \\ge
    \\Delta^2 / d` (Cauchy-Schwarz), with equality at a constant rate, and standing still
    costs no effort; the cost :math:`w_\\omega \\Delta^2 / d + w_T d` is convex in d, so its
    least within the limits and the final-time bounds is the cheapest duration clipped to
    them (a fixed final time is the duration).
    """
    began = time.perf_counter()
    angle = math.remainder(problem.goal.theta - problem.start.theta, 2 * math.pi)
    if problem.final_time is not None:
        duration = problem.final_time
    else:
        low, high = problem.final_time_bounds
        duration = min(max(turn_times(angle, problem)[1], low), high)
    theta = problem.start.theta
    phases = Phases((_turn(0.0, duration, problem.start, theta, theta + angle),))
    stats = SolverStats(0, 0.0, TURN_ONLY, solves=0)
    made = plan_of_phases(problem, "optimal", phases, None, stats, {"turns_in_place": [angle, 0.0]})
    if made.status == "feasible":
        made.status = "optimal"  # the closed-form optimum above
    elif made.status == "infeasible":
        made.infeasible_reason = _turn_time_reason(problem, angle, duration)
    made.solver = dataclasses.replace(stats, wall_time_ms=1e3 * (time.perf_counter() - began))
    return made


def _turn_time_reason(problem: Problem, angle: float, allowed: float) -> InfeasibleReason | None:
    """``route_time`` for a turn in place that needs more than the ``allowed`` s: proven,
    since any plan turns the heading by at least ``|angle|``, so that
    :math:`\\int |\\omega| dt \\ge |\\Delta|`, within the rate that ``omega_max`` and
    the wheel speeds (:math:`|\\omega| \\le 2 w_{max} / b`) allow; None where the turn
    fits in that time."""
    shortest = turn_times(angle, problem)[0]
    if not shortest > allowed:
        return None
    return InfeasibleReason(
        "route_time",
        f"the goal is the start's position turned by {abs(angle):g} rad, which takes at "
        f"least {shortest:g} s within the turn-rate and wheel-speed limits, more than the "
        f"{allowed:g} s the final time allows",
        proven=True,
    )


def wall_left(problem: Problem, base: SolverStats) -> float | None:
    """What a plan whose stats are ``base`` left of ``options.max_wall_time``, s (builds
    excluded)."""
    if problem.options.max_wall_time is None:
        return None
    return problem.options.max_wall_time - 1e-3 * (base.wall_time_ms - base.build_time_ms)


def _price(problem: Problem, base: Plan) -> float:
    r"""What a second of the drive is worth, :math:`\lambda = -dE/dT`, E the drive's effort.

    For the optimal path of a fixed duration T the effort scales as 1/T, so by the envelope
    theorem :math:`-dE/dT = E / T`, read off the plan without turns. A free final time
    inside its bounds has :math:`E = w_T T` at the optimum, so this is w_T there; it is more
    where the upper bound or a fixed final time holds the plan back (and all of it where
    w_T is 0). A turn's best duration balances it against its own
    :math:`w_\omega \Delta^2 / d^2`.
    """
    free = problem.weights.time if problem.final_time is None else 0.0
    return max(free, base.cost_effort / base.final_time, 1e-12)


def _search_angle(
    search: _Search, turns: list[float], end: int, limit: float
) -> tuple[float, bool]:
    """The turn at ``end`` (0 start, 1 goal) in [0, limit] that makes the plan cheapest, the
    other end's turn held, and whether the search settled on it inside the interval (a
    stationary angle); ``search.best`` keeps the cheapest plan seen.

    Successive parabolic interpolation: the cost at no turn (the best plan so far; a
    quarter of the limit where that is no NLP optimum), half the limit and the limit, in
    the order of :func:`_first_angles` (which also says when the search stops there), then
    up to :data:`PARABOLIC_STEPS` vertices of the parabola
    through the cheapest angle and its two neighbours,

    .. math:: a^* = b - \\frac{1}{2} \\frac{(b - a)^2 (f_b - f_c) - (b - c)^2 (f_b - f_a)}
              {(b - a)(f_b - f_c) - (b - c)(f_b - f_a)},

    until a vertex falls within :data:`ANGLE_TOLERANCE` of an angle already tried, or the
    bracket's costs agree within :data:`MIN_SAVING` (the drives' own costs are no finer).
    """

    def cost(angle: float) -> float:
        """The plan's cost at this turn, or inf where its drive is no NLP optimum (a
        fallback's plan is not on the same curve of costs)."""
        trial = list(turns)
        trial[end] = angle
        made = _turned_plan(search, trial[0], trial[1])
        optimal = made is not None and (trial[0], trial[1]) in search.drives
        return made.cost if optimal else math.inf

    tried, first, stop_without_leg = _first_angles(search, limit)
    for angle in first:
        tried[angle] = cost(angle)
        if stop_without_leg and not math.isfinite(tried[limit]):
            break
    settled = False
    for step in range(PARABOLIC_STEPS + 1):  # the last pass only judges the bracket
        angles = sorted(a for a in tried if math.isfinite(tried[a]))
        if len(angles) < 3:
            break
        best = min(range(len(angles)), key=lambda i: tried[angles[i]])
        if best in (0, len(angles) - 1) or search.cut:
            break
        a, b, c = angles[best - 1 : best + 2]
        fa, fb, fc = tried[a], tried[b], tried[c]
        if max(fa, fc) - fb <= MIN_SAVING * abs(fb):  # flatter than a turn must save
            settled = True
            break
        vertex = _vertex((a, b, c), (fa, fb, fc))
        if vertex is None:
            break
        if min(abs(vertex - t) for t in tried) < ANGLE_TOLERANCE:
            # Settled only next to an angle whose drive is an NLP optimum, not a failed one.
            settled = min(abs(vertex - t) for t in angles) < ANGLE_TOLERANCE
            break
        if step == PARABOLIC_STEPS:
            break
        tried[vertex] = cost(vertex)
    kept = search.best.options.get("turns_in_place")
    angle = kept[end] if kept is not None else 0.0
    inside = ANGLE_TOLERANCE < abs(angle) < abs(limit) - ANGLE_TOLERANCE
    return angle, settled and inside


def _first_angles(
    search: _Search, limit: float
) -> tuple[dict[float, float], tuple[float, ...], bool]:
    """What an end's turn search knows before it starts (angle: cost), the angles it plans
    first, and whether it stops where the first of them is no NLP optimum.

    No turn is the best plan so far, where that is an NLP optimum; a fallback's plan or an
    unsafe one is not on the same curve of costs, and a quarter turn stands in for it. Then,
    except under a turn-rate limit, the turn onto the leg comes first: its drive leaves along
    the leg, the one most likely to converge, and where even it is no optimum the search
    stops. Under the limit each drive starts from its nearest optimal neighbour, so the
    order matters, and smaller turns do converge where the full one did not
    (docs/tuning.md).
    """
    if search.best.status == "optimal":
        return {0.0: search.best.cost}, (0.5 * limit, limit), False
    if search.problem.limits.omega_max is None:
        return {}, (limit, 0.25 * limit, 0.5 * limit), True
    return {}, (0.25 * limit, 0.5 * limit, limit), False


def _vertex(angles: tuple[float, float, float], costs: tuple[float, float, float]) -> float | None:
    """The vertex of the parabola through three (angle, cost) points, b the middle one;
    None where they are collinear."""
    (a, b, c), (fa, fb, fc) = angles, costs
    denominator = (b - a) * (fb - fc) - (b - c) * (fb - fa)
    if not math.isfinite(denominator) or denominator == 0.0:
        return None
    return b - 0.5 * ((b - a) ** 2 * (fb - fc) - (b - c) ** 2 * (fb - fa)) / denominator


def _turned_plan(
    search: _Search,
    start_turn: float,
    goal_turn: float,
    plan_drive: Callable[[Problem, tuple[float, float]], Plan | None] | None = None,
) -> Plan | None:
    """The plan that turns by ``start_turn`` at the start and ``goal_turn`` at the goal (rad)
    around the drive planned between the turned headings (by ``plan_drive``,
    ``search.drive`` by default); it replaces ``search.best`` if it is safe and cheaper.
    None where the turns leave the drive no time."""
    problem = search.problem
    durations = [_duration(search, start_turn), _duration(search, goal_turn)]
    sub = _drive_problem(problem, start_turn, goal_turn, sum(durations))
    if sub is None:
        return None
    drive = (search.drive if plan_drive is None else plan_drive)(sub, (start_turn, goal_turn))
    if drive is None:
        return None
    made = _composed(problem, (start_turn, goal_turn), durations, drive)
    search.offer(made)
    return made if made.status in ("optimal", "feasible") else None


def _composed(
    problem: Problem, turns: tuple[float, float], durations: list[float], drive: Plan
) -> Plan:
    """The plan that turns by ``turns`` (rad) at the start and the goal, over ``durations``
    (s, 0 for no turn), around the plan ``drive`` between the turned headings; ``optimal``
    where its drive is (the angle search judges the angles)."""
    items: list[Phase] = []
    if durations[0] > 0.0:
        theta = problem.start.theta
        items.append(_turn(0.0, durations[0], problem.start, theta, theta + turns[0]))
    items += [
        replace(item, start_time=item.start_time + durations[0]) for item in drive.phases.items
    ]
    if durations[1] > 0.0:
        theta = problem.goal.theta
        clock = durations[0] + drive.final_time
        items.append(_turn(clock, durations[1], problem.goal, theta - turns[1], theta))
    made = plan_of_phases(problem, "optimal", Phases(tuple(items)), None, drive.solver, {})
    if drive.solver is not None and drive.solver.objective is not None:
        # The solver's objective of the whole plan: the drive's, plus the turns' exact cost.
        whole = drive.solver.objective + (made.cost - drive.cost)
        made.solver = dataclasses.replace(drive.solver, objective=whole)
    if made.status == "feasible" and drive.status == "optimal":
        made.status = "optimal"
    made.options = {**drive.options, "turns_in_place": list(turns)}
    return made


def drive_of(problem: Problem, plan: Plan) -> tuple[Problem, BezierCurve] | None:
    """The problem of ``plan``'s drive and its curve, where the plan is one Bezier curve
    with or without turns in place at its ends; None otherwise (pieces, or no drive)."""
    drives = [p for p in plan.phases.items if isinstance(p, Drive)]
    if len(drives) != 1 or not isinstance(drives[0].curve, BezierCurve):
        return None
    turned = plan.options.get("turns_in_place")
    if turned is None:
        return problem, drives[0].curve
    turning = plan.final_time - drives[0].duration
    sub = _drive_problem(problem, turned[0], turned[1], turning)
    return None if sub is None else (sub, drives[0].curve)


def around_drive(problem: Problem, plan: Plan, drive: Plan) -> Plan:
    """``plan`` with its drive replaced by ``drive``, a plan of the problem of
    :func:`drive_of`: its turns in place kept; ``optimal`` where both are."""
    turned = plan.options.get("turns_in_place")
    if turned is None:
        return drive
    items = plan.phases.items
    durations = [
        items[0].duration if isinstance(items[0], Turn) else 0.0,
        items[-1].duration if isinstance(items[-1], Turn) else 0.0,
    ]
    made = _composed(problem, (turned[0], turned[1]), durations, drive)
    if plan.status != "optimal" and made.status == "optimal":
        made.status = plan.status  # turn angles not proven stationary stay unproven
    return made


def _duration(search: _Search, angle: float) -> float:
    r"""The cheapest duration of a turn by ``angle`` rad within the limits, s (0 for none):
    :math:`|\Delta| \sqrt{w_\omega / \lambda}`, with :math:`\lambda` the price of time."""
    if angle == 0.0:
        return 0.0
    shortest = turn_times(angle, search.problem)[0]
    return max(shortest, abs(angle) * math.sqrt(search.problem.weights.omega / search.price))


def _turn(start_time: float, duration: float, pose: Pose, begin: float, end: float) -> Turn:
    """A turn at a constant rate from heading ``begin`` to ``end`` (rad) where ``pose``
    stands."""
    return Turn(start_time, duration, pose.x, pose.y, np.array([begin, end]))


def _drive_problem(
    problem: Problem, start_turn: float, goal_turn: float, turning: float
) -> Problem | None:
    """The problem of the drive between the turned headings, with ``turning`` s less time;
    None where that leaves no valid time."""
    start = replace(problem.start, theta=problem.start.theta + start_turn)
    goal = replace(problem.goal, theta=problem.goal.theta - goal_turn)
    try:
        if problem.final_time is not None:
            return replace(problem, start=start, goal=goal, final_time=problem.final_time - turning)
        low, high = problem.final_time_bounds
        bounds = (max(low - turning, MIN_TIME), high - turning)
        return replace(problem, start=start, goal=goal, final_time_bounds=bounds)
    except InvalidProblem:  # the turns take all the time there is
        return None


def _with_work(search: _Search, base: SolverStats, settled: bool) -> Plan:
    """The best plan with the work of the whole call (the plan without turns and every
    drive of the search). A plan of turns whose angles are not proven stationary is
    ``feasible``; where a deadline cut the search, the plan is ``timeout``."""
    best = search.best
    if best.options.get("turns_in_place") is not None and not settled:
        best.status = "feasible" if best.status == "optimal" else best.status
    if search.cut:
        best.status = "timeout"
    assert best.solver is not None
    best.solver = dataclasses.replace(
        best.solver,
        iterations=base.iterations + search.iterations,
        solves=base.solves + search.solves,
        wall_time_ms=base.wall_time_ms + 1e3 * (time.perf_counter() - search.began),
        build_time_ms=base.build_time_ms + search.build_ms,
    )
    return best
