"""``plan(problem)``: the one entry point, and the optimal planner's solve loop.

The optimal planner's NLP is :mod:`planner.nlp`. :func:`plan_optimal` reads as its loop,
within a :class:`Budget` of solves and iterations (and the caller's deadline, if any):

1. **Guesses** (:func:`_starting_points`): a compatible warm start, then the tangent-graph
   shortest path and alternatives in other homotopy classes (:mod:`planner.guess`), each
   fitted by least squares with a Bezier curve that already meets the end conditions.
2. **Solve** (:class:`SolverChain`): the numpy fast paths first where the NLP's only
   constraints are discs (:mod:`planner.newton`, :mod:`planner.interior`), Ipopt
   (:func:`planner.optimal.solve`) otherwise or where they do not converge.
3. **Judge** (:func:`_judge`): assess the final curve independently of the solver
   (:func:`planner.result.assess`).
4. **Refine** (:func:`_refine`): if a disc's certified clearance is negative, move its
   samples or widen its margin (:mod:`planner.windows`) and re-solve from the last solution
   (warm start); likewise tighten a limit that the dense grid finds exceeded between
   samples. If the solver's objective disagrees with the accurate cost, or the curve
   reverses, add the safeguards (speed floor, motion along the end headings) and double the
   quadrature nodes.

It stops at the first plan that is proven (``optimal``); otherwise it returns the best
attempt, ranked by status and then cost, with its violations stated. Turns in place at the
rest ends follow (:mod:`planner.turns`), and last, where the plan's drive is one curve that
touches a speed, turn-rate or wheel bound, pieces fitted to that curve ride it
(:func:`_riding_limits`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner import bezier, fallback, guess, interior, newton, optimal, pieces, turns
from planner.cubic import plan_cubic
from planner.curve import BezierCurve
from planner.limit_rows import shift_speed_rows
from planner.limits import certified_peaks, stretch_factor
from planner.nlp import (
    Multipliers,
    Nlp,
    SolveResult,
    SolverShape,
    control_points,
    has_fast_path,
    problem_parameters,
    slots_for,
)
from planner.optimal import DEFAULT_CACHE, SolverCache
from planner.phases import Phases
from planner.problem import Limits, Problem, turns_in_place_only
from planner.result import (
    CONVERGED,
    STATUS_RANK,
    Assessment,
    InfeasibleReason,
    Plan,
    SolverStats,
    assess,
    better_plan,
    make_plan,
    objective_fooled,
    solver_status,
)
from planner.seed import plan_seed
from planner.threads import single_blas_thread
from planner.windows import DiscWindows, place_windows, widen

FloatArray = NDArray[np.float64]

#: Speed floor of the NLP: |Z'(tau)| >= SPEED_FLOOR * D * tau (1 - tau), D = |goal - start|.
#: The straight rest-to-rest optimum has |Z'| = 6 D tau (1 - tau), twelve times the floor.
SPEED_FLOOR = 0.5
_RANK = STATUS_RANK


@dataclass(frozen=True)
class WarmStart:
    """Solver state a later, similar problem can start from."""

    shape: SolverShape
    x: FloatArray
    multipliers: Multipliers
    windows: DiscWindows


def plan(
    problem: Problem,
    *,
    warm_start: Plan | None = None,
    cache: SolverCache | None = None,
    deadline_s: float | None = None,
) -> Plan:
    """Plan a trajectory for a problem by its ``method``.

    Parameters
    ----------
    problem : Problem
        Validated on construction (:meth:`Problem.from_dict` for JSON).
    warm_start : Plan, optional
        A previous optimal plan of the same shape (degree, disc slots, rest ends, limits);
        Ipopt then starts from its solution and multipliers. Ignored if shapes differ.
    cache : SolverCache, optional
        Where compiled solvers live; the process-wide cache by default.
    deadline_s : float, optional
        A caller's wall-clock deadline, s from now, solver builds included (a service's
        request deadline): it cuts the optimal planner's search like
        ``options.max_wall_time`` (see :class:`Budget`). The closed forms ignore it.

    Returns
    -------
    Plan
        Its ``status`` says whether every constraint was proven; see :mod:`planner.result`.
    """
    with single_blas_thread():  # small systems: BLAS threads only wait for a core
        if problem.method in ("cubic", "seed"):
            made = plan_cubic(problem) if problem.method == "cubic" else plan_seed(problem)
            if made.status == "infeasible" and made.infeasible_reason is None:
                made.infeasible_reason = closed_form_reason(problem.method, made)
            return made
        return plan_optimal(problem, warm_start=warm_start, cache=cache, deadline_s=deadline_s)


def closed_form_reason(method: str, made: Plan) -> InfeasibleReason:
    """``closed_form``: the exam's baselines (``cubic``, ``seed``) are closed forms that do
    not look at discs, limits or (the cubic) the end headings, so where their curve breaks
    one the reason is the method, not the problem (not a proof)."""
    broken = ", ".join(v.constraint for v in made.violations) or "a check"
    return InfeasibleReason(
        "closed_form",
        f"method {method} is a closed form that does not look at discs, limits or end "
        f"headings, and its curve breaks {broken}; method optimal plans around them",
        proven=False,
        obstacles=tuple(
            int(v.constraint.split(".")[1])
            for v in made.violations
            if v.constraint.startswith("obstacles.")
        ),
    )


def shape_of(problem: Problem) -> SolverShape:
    """The solver shape a problem needs."""
    o = problem.options
    return SolverShape(
        degree=o.degree,
        slots=slots_for(len(problem.obstacles)),
        constraint_samples=o.constraint_samples,
        disc_samples=o.disc_samples,
        quadrature_intervals=o.quadrature_intervals,
        rest_start=problem.start.v == 0.0,
        rest_end=problem.goal.v == 0.0,
        limits=problem.limits.active(),
        warm=False,
        speed_floor=False,
    )


def _ends(problem: Problem) -> tuple[FloatArray, ...]:
    s, g = problem.start, problem.goal
    return (
        np.array([s.x, s.y]),
        np.array([g.x, g.y]),
        np.array([math.cos(s.theta), math.sin(s.theta)]),
        np.array([math.cos(g.theta), math.sin(g.theta)]),
    )


def _problem_parameters(problem: Problem) -> FloatArray:
    """The problem-wide part of the solver's parameter vector (:mod:`planner.nlp`)."""
    start, goal, e_start, e_goal = _ends(problem)
    lim = problem.limits
    distance = float(np.linalg.norm(goal - start))
    inactive = 1.0  # the value of a limit the shape does not impose
    return problem_parameters(
        {
            "start": start,
            "goal": goal,
            "e_start": e_start,
            "e_goal": e_goal,
            "v_start": problem.start.v,
            "v_goal": problem.goal.v,
            "w_omega": problem.weights.omega,
            "w_time": problem.weights.time,
            "w_min": SPEED_FLOOR * distance,
            "v_max": inactive if lim.v_max is None else lim.v_max,
            "omega_max": inactive if lim.omega_max is None else lim.omega_max,
            "a_max": inactive if lim.a_max is None else lim.a_max,
            "wheel_speed_max": inactive if lim.wheel_speed_max is None else lim.wheel_speed_max,
            "half_track": 0.5 * (lim.track_width if lim.track_width is not None else 0.0),
            "speed_shift_start": 0.0,
            "speed_shift_goal": 0.0,
        }
    )


def _parameters(
    problem: Problem,
    shape: SolverShape,
    margins: FloatArray,
    limit_scale: dict[str, float],
    windows: FloatArray,
) -> FloatArray:
    """The solver's parameter vector: the problem, the limits tightened by ``limit_scale``,
    and each disc with its ``margins`` (m) and sample ``windows`` (normalised times)."""
    fixed = _problem_parameters(problem)
    layout = shape.parameters
    for name, scale in limit_scale.items():
        index = layout.index(name)
        fixed[index] = fixed[index] * scale
    shift_speed_rows(shape, fixed, problem.limits.v_max)
    count = len(problem.obstacles)
    centres = problem.disc_centres
    radii = np.array([d.radius for d in problem.obstacles]) + problem.robot_radius
    return layout.pack(fixed, centres, radii + np.asarray(margins)[:count], windows[:count])


def _time_bounds(problem: Problem) -> tuple[float, float]:
    return problem.time_window


def _fit(problem: Problem, shape: SolverShape, polyline: FloatArray) -> FloatArray:
    """Decision vector whose curve follows a polyline, by least squares on the free points.

    The arc-length fraction follows the end speeds (:func:`planner.guess.time_law`). From
    rest to rest under a speed or dv/dt limit, the final time is stretched until the curve's
    proven peaks meet them (:func:`_path_limits`).
    """
    length = guess.path_length(polyline)
    final_time = guess.guess_time(problem, length)
    x = _fit_at(problem, shape, polyline, final_time)
    along = _path_limits(problem.limits)
    if along is None or problem.start.v != 0.0 or problem.goal.v != 0.0:
        return x
    # Stretch the guess's time once so that its speed and dv/dt meet their limits: the
    # optimum slows down under them too. Exact from rest to rest, where the stretch scales
    # the whole profile (a moving end keeps its speed). Not for the turn rate: the guess's
    # turns follow the route's corners, and the optimum meets that limit by turning wider
    # rather than by slowing everywhere.
    curve = BezierCurve(_points_of(problem, shape, x), final_time)
    peaks = certified_peaks(along, Phases.of(curve))
    stretch = stretch_factor({k: peak / getattr(along, k) for k, peak in peaks.items()})
    if not math.isfinite(stretch):  # a guess with a cusp has no finite dv/dt: no guide
        return x
    slower = min(final_time * stretch, problem.time_window[1])
    return _fit_at(problem, shape, polyline, slower) if slower > final_time else x


def _path_limits(limits: Limits) -> Limits | None:
    """The limits on the speed along the path, v_max (or the wheel speed, which v cannot
    exceed) and a_max; None where neither is set."""
    speeds = [s for s in (limits.v_max, limits.wheel_speed_max) if s is not None]
    if not speeds and limits.a_max is None:
        return None
    return Limits(v_max=min(speeds) if speeds else None, a_max=limits.a_max)


def _fit_at(
    problem: Problem, shape: SolverShape, polyline: FloatArray, final_time: float
) -> FloatArray:
    """:func:`_fit` with the final time given, s."""
    _, _, e_start, e_goal = _ends(problem)
    n = shape.degree
    length = guess.path_length(polyline)
    tau, u = _fit_grid(n, shape.rest_start, shape.rest_end, guess.law_power(problem))
    target = guess.smooth_path(polyline, e_start, e_goal, u)
    size = shape.decision.size
    # The control points are affine in the decision vector for a fixed T: evaluate them at
    # the base point and at each unit step in one call (columns of a matrix).
    base = np.zeros(size)
    base[0] = final_time
    steps = np.tile(base[:, None], (1, size))
    steps[1:, 1:] += np.eye(size - 1)
    pts = control_points(shape, steps, _problem_parameters(problem))
    stacked = np.stack(np.broadcast_arrays(*pts))  # (n + 1, 2, size)
    basis = bezier.basis_matrix(n, tau)
    curves = np.einsum("jk,kdc->jdc", basis, stacked)  # (samples, 2, size)
    offset = curves[:, :, 0]
    x = base.copy()
    if size > 1:
        columns = (curves[:, :, 1:] - offset[:, :, None]).reshape(-1, size - 1)
        # SVD least squares, not the faster normal equations: Ipopt is chaotic on its hard
        # cases, and their last digits moved it to other minima (docs/tuning.md).
        x[1:], *_ = np.linalg.lstsq(columns, (target - offset).ravel(), rcond=None)
    mu_min = _mu_min(problem, shape)
    for k in shape.decision.mu:
        x[k] = max(x[k], 2.0 * mu_min, 6.0 * length / (n * (n - 1)) * 0.25)
    return x


@lru_cache(maxsize=64)
def _fit_grid(
    degree: int, rest_start: bool, rest_end: bool, power: int
) -> tuple[FloatArray, FloatArray]:
    """The fit's normalised times tau and arc-length fractions u(tau) of the time law of
    ``power`` (see :func:`_fit`)."""
    tau = np.linspace(0.0, 1.0, 4 * degree + 1)
    u = guess.time_law(tau, rest_start, rest_end, power)
    tau.setflags(write=False)
    u.setflags(write=False)
    return tau, u


def _mu_min(problem: Problem, shape: SolverShape) -> float:
    """Lower bound of mu at a rest end: |W(0)| = n (n - 1) mu >= speed floor."""
    distance = math.hypot(problem.goal.x - problem.start.x, problem.goal.y - problem.start.y)
    n = shape.degree
    return SPEED_FLOOR * distance / (n * (n - 1))


def _bounds(problem: Problem, shape: SolverShape) -> tuple[FloatArray, FloatArray]:
    layout = shape.decision
    lbx = np.full(layout.size, -np.inf)
    ubx = np.full(layout.size, np.inf)
    lbx[layout.final_time], ubx[layout.final_time] = _time_bounds(problem)
    for k in layout.mu:
        lbx[k] = _mu_min(problem, shape)
    return lbx, ubx


@dataclass
class _Attempt:
    """The state of one line of solves from one starting point."""

    x0: FloatArray
    warm: Multipliers | None
    windows: DiscWindows
    shape: SolverShape
    limit_scale: dict[str, float]
    refinements: int = 0
    deficit: float = math.inf  # the smallest total clearance deficit of its solves so far, m
    #: Each tightened limit's last (scale, excess over its bound) pair, for the secant step.
    limit_excess: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: Whether the line stopped at a solve its chain could not finish (no Ipopt in it).
    unfinished: bool = False


@dataclass
class Budget:
    """What one plan may spend, and has spent: solves and iterations, within the caller's
    deadline if it set one.

    The budget proper is counted in solves (``max_solves``) and iterations (each solver's
    own cap), never in seconds, so that the same problem gives the same plan on any machine
    and under any load. The caller's deadlines are ``max_wall_time`` (s, or None for
    none; solver builds do not count against it, so that a plan does not depend on whether
    its solver was already cached) and ``ends_at`` (a service's request deadline, builds
    included): after the first solve no new solve starts past either, and :attr:`cut`
    records that one stopped the search.
    """

    max_solves: int
    max_wall_time: float | None = None
    #: A caller's absolute deadline (a ``time.perf_counter()`` reading), builds included.
    ends_at: float | None = None
    began: float = field(default_factory=time.perf_counter)
    solves: int = 0
    iterations: int = 0
    build_ms: float = 0.0
    cut: bool = False  # the deadline refused a solve that the search wanted

    def spent(self) -> float:
        """Seconds of the call so far, solver builds excluded."""
        return time.perf_counter() - self.began - 1e-3 * self.build_ms

    def allows_solve(self) -> bool:
        """Within the solve count and, after the first solve, the deadline; a refusal by
        the deadline sets :attr:`cut`."""
        if self.solves >= self.max_solves:
            return False
        if self.solves > 0 and self.late():
            self.cut = True
            return False
        return True

    def late(self) -> bool:
        """Whether either deadline has passed."""
        return (self.max_wall_time is not None and self.spent() >= self.max_wall_time) or (
            self.ends_at is not None and time.perf_counter() >= self.ends_at
        )

    def charge(self, solved: SolveResult) -> None:
        self.solves += 1
        self.iterations += solved.iterations


#: The status of a solve the fast paths did not finish where Ipopt was not to be tried.
FAST_PATHS_ONLY = "Fast_Paths_Only"


@dataclass(frozen=True)
class SolverChain:
    """Which solvers try an NLP, in order: Newton (no discs or limits), the interior-point method,
    then Ipopt on whatever they leave. Plans of pieces have no Newton: the interior point
    solves them with the derivatives of :mod:`planner.derivatives`.

    Attributes
    ----------
    fast_paths : bool
        Whether the numpy fast paths run at all (Ipopt alone otherwise).
    newton_first : bool
        Whether Newton runs before the interior-point method on NLPs without discs. Newton
        cannot end where the optimum lies on a bound, as it usually does where the robot
        turns at rest (:func:`planner.guess.turns_at_rest`).
    """

    fast_paths: bool = True
    newton_first: bool = True
    #: Whether Ipopt takes what the fast paths leave; without it such a solve ends
    #: unconverged (status :data:`FAST_PATHS_ONLY`), for a quick look before another plan.
    ipopt: bool = True

    def solve(self, nlp: Nlp, x0: FloatArray, warm: Multipliers | None) -> SolveResult:
        """The first converged solve of the chain, or Ipopt's; its ``iterations`` count
        those of the solvers that did not converge before it. A warm interior-point solve
        of pieces that fails is tried once more cold before Ipopt (up to twice the
        interior point's iterations before Ipopt starts; the caller's deadline is checked
        between chains, not inside one)."""
        spent = 0
        solved: SolveResult | None = None
        numpy_model = nlp.compiled.newton is not None
        by_derivatives = nlp.compiled.derivatives is not None  # pieces, with limits or not
        if self.fast_paths and (numpy_model or by_derivatives):
            unconstrained = nlp.shape.slots == 0 and not any(nlp.shape.limits)
            if numpy_model and unconstrained and self.newton_first:
                solved = newton.solve(nlp, x0)
                if solved.converged:
                    return solved
                spent = solved.iterations
            solved = interior.solve(nlp, x0, warm)
            if not solved.converged and by_derivatives and warm is not None:
                # A warm start of pieces whose windows or margins moved can stall from the
                # last optimum's small barrier; cold, the interior point often converges
                # where Ipopt would take several times as long.
                spent += solved.iterations
                solved = interior.solve(nlp, x0, None)
            if solved.converged:
                return replace(solved, iterations=spent + solved.iterations)
            spent += solved.iterations
        if not self.ipopt:
            x = x0 if solved is None else solved.x
            nothing = Multipliers(np.zeros_like(x), np.zeros(0))
            return SolveResult(x, math.nan, nothing, spent, FAST_PATHS_ONLY, False)
        solved = optimal.solve(nlp, x0, warm)
        return replace(solved, iterations=spent + solved.iterations)


class _Routes:
    """The graph's routes of :func:`planner.guess.iter_routes`, each computed when first
    needed and kept, so that a peek at the first one costs no second search."""

    def __init__(self, problem: Problem, turn_at_rest: bool) -> None:
        self._graph: list[FloatArray] = []
        self._source = guess.iter_routes(
            problem, turn_at_rest=turn_at_rest, graph=self._kept(problem)
        )
        self._found: list[FloatArray] = []

    def _kept(self, problem: Problem) -> Iterator[FloatArray]:
        for route in guess.graph_routes(problem):
            self._graph.append(route)
            yield route

    def first(self) -> FloatArray | None:
        return next(iter(self), None)

    def shortest(self) -> FloatArray | None:
        """The graph's shortest route as it is (without the U-turn loops of the guesses)."""
        self.first()
        return self._graph[0] if self._graph else None

    def __iter__(self) -> Iterator[FloatArray]:
        yield from self._found
        for route in self._source:
            self._found.append(route)
            yield route


def _routes_for(problem: Problem, fast_paths: bool) -> _Routes:
    """The problem's routes, the turn at rest first where the fast paths solve its NLPs."""
    return _Routes(problem, fast_paths and has_fast_path(shape_of(problem)))


def _starting_points(
    problem: Problem, base: SolverShape, warm_start: Plan | None, routes: _Routes
) -> Iterator[Any]:
    """A compatible warm start first, then the graph's routes, each computed when needed."""
    previous = warm_start.warm if warm_start is not None else None
    if isinstance(previous, WarmStart) and replace(
        previous.shape, warm=False, speed_floor=False
    ) == replace(base, quadrature_intervals=previous.shape.quadrature_intervals):
        yield previous
    found = False
    for route in routes:
        found = True
        yield route
    if not found:  # walled off: a straight line still gives the solver somewhere to start
        start, goal, *_ = _ends(problem)
        yield np.array([start, goal])


def _attempt_from(
    problem: Problem, base: SolverShape, start: Any, lbx: FloatArray, ubx: FloatArray
) -> _Attempt:
    if isinstance(start, WarmStart):
        x0 = np.clip(start.x, lbx, ubx)
        windows = start.windows
        if windows.times.shape[0] != len(problem.obstacles):  # other discs: place anew
            windows = place_windows(problem, _points_of(problem, base, x0), base.disc_samples)
        return _Attempt(x0, start.multipliers, windows, replace(start.shape, warm=False), {})
    x0 = _fit(problem, base, start)
    points = _points_of(problem, base, x0)
    return _Attempt(x0, None, place_windows(problem, points, base.disc_samples), base, {})


def _points_of(problem: Problem, shape: SolverShape, x: FloatArray) -> FloatArray:
    """Control points (n + 1, 2) of a decision vector."""
    pts = control_points(shape, x, _problem_parameters(problem))
    return np.stack(np.broadcast_arrays(*pts)).astype(float).reshape(-1, 2)


def plan_optimal(
    problem: Problem,
    *,
    warm_start: Plan | None = None,
    cache: SolverCache | None = None,
    fast_paths: bool = True,
    deadline_s: float | None = None,
) -> Plan:
    """The optimal planner: its solve loop (see the module docstring), then turns in place
    at the rest ends where they make the plan cheaper (:mod:`planner.turns`), then pieces
    along a drive that rides a limit (:func:`_riding_limits`).

    ``fast_paths=False`` leaves every NLP to Ipopt (for comparisons and tests);
    ``deadline_s`` is as in :func:`plan`.
    """
    if turns_in_place_only(problem):
        return turns.turn_only(problem)
    began = time.perf_counter()

    def drives(sub: Problem, warm: Plan | None, remaining: float | None) -> Plan:
        return _plan_drives(
            sub, warm_start=warm, cache=cache, fast_paths=fast_paths, deadline_s=remaining
        )

    routes = _routes_for(problem, fast_paths)
    best = _plan_drives(
        problem,
        warm_start=warm_start,
        cache=cache,
        fast_paths=fast_paths,
        deadline_s=deadline_s,
        routes=routes,
    )
    if best.status != "timeout" and problem.options.turns != "none":
        remaining = None if deadline_s is None else deadline_s - (time.perf_counter() - began)
        best = turns.with_turns(problem, drives, best, routes.shortest(), remaining)
    if not fast_paths:
        return best
    remaining = None if deadline_s is None else deadline_s - (time.perf_counter() - began)
    best = _riding_limits(problem, best, cache, remaining)
    routed = fallback.no_dearer_than_route(problem, best)
    if routed is not best and routed.solver is not None:  # the route's few ms included
        routed.solver = replace(routed.solver, wall_time_ms=1e3 * (time.perf_counter() - began))
    return routed


def _riding_limits(
    problem: Problem, best: Plan, cache: SolverCache | None, deadline_s: float | None
) -> Plan:
    """``best``, or where its drive is one optimal curve on which a speed, turn-rate or
    wheel limit binds (:func:`planner.pieces.rides_limits`), the same plan with that drive
    as pieces fitted to the curve (:func:`planner.pieces.along_curve`) where they are
    optimal and cheaper. With the fast paths only, in ``max_attempts`` more solves; the
    work is added to the plan's solver stats either way. Not for a fixed final time: the
    pieces' row ``T_f = sum T_k`` is then an equality, which the interior point does not
    take."""
    began = time.perf_counter()
    if (
        problem.options.ride_limits == "none"
        or best.status != "optimal"
        or problem.final_time is not None
    ):
        return best
    drive = turns.drive_of(problem, best)
    if drive is None or best.solver is None or not pieces.rides_limits(problem.limits, drive[1]):
        return best
    sub, curve = drive
    wall = turns.wall_left(problem, best.solver)
    budget = Budget(problem.options.max_attempts, wall, began=began)
    if deadline_s is not None:
        budget.ends_at = began + deadline_s
    if budget.late():  # the plan might have been cheaper: it is cut like any other search
        best.status = "timeout"
        return best
    cache = DEFAULT_CACHE if cache is None else cache
    made = pieces.along_curve(sub, curve, cache, budget, SolverChain(ipopt=False))
    chosen = best
    if made is not None and made.status == "optimal":
        whole = turns.around_drive(problem, best, made)  # the turns in place kept
        chosen = whole if whole.status == "optimal" and whole.cost < best.cost else best
    stats = best.solver
    chosen.solver = replace(
        chosen.solver or stats,
        iterations=stats.iterations + budget.iterations,
        solves=stats.solves + budget.solves,
        wall_time_ms=stats.wall_time_ms + 1e3 * (time.perf_counter() - budget.began),
        build_time_ms=stats.build_time_ms + budget.build_ms,
    )
    if budget.cut:
        chosen.status = "timeout"
    return chosen


def _plan_drives(
    problem: Problem,
    *,
    warm_start: Plan | None,
    cache: SolverCache | None,
    fast_paths: bool,
    deadline_s: float | None,
    routes: _Routes | None = None,
) -> Plan:
    """The solve loop of :func:`plan_optimal`, without turns in place, from ``routes`` (the
    problem's own by default); for an end at the wheel bound, the ramps without a solve
    where they give a safe plan (:func:`planner.fallback.at_wheel_bound`)."""
    cache = DEFAULT_CACHE if cache is None else cache
    budget = Budget(problem.options.max_attempts, problem.options.max_wall_time)
    if deadline_s is not None:
        budget.ends_at = budget.began + deadline_s
    ramps = _ramps_without_a_solve(problem, budget, cache, fast_paths)
    if ramps is not None and ramps.plan is not None:
        best = ramps.plan
        budget.cut = ramps.work.cut
    else:  # the NLP, whose budget starts untouched: its first solve always runs
        tried = ramps is not None  # the rescue then plans no stretch between them again
        best = _solved_drives(problem, warm_start, routes, budget, cache, fast_paths, tried)
    if ramps is not None:  # the ramps' inner plans are this plan's work, safe or not
        budget.solves += ramps.work.solves
        budget.iterations += ramps.work.iterations
        budget.build_ms += ramps.work.build_ms
    if budget.cut:
        best.status = "timeout"  # the caller's deadline stopped the search before a proof
    # Report the work of the whole call, whichever attempt won.
    assert best.solver is not None
    best.solver = replace(
        best.solver,
        iterations=budget.iterations,
        solves=budget.solves,
        wall_time_ms=1e3 * (time.perf_counter() - budget.began),
        build_time_ms=budget.build_ms,
    )
    return best


@dataclass
class _RampsFirst:
    """The ramps' plan of an end at the wheel bound (None where they gave no safe one), and
    the work of the optimal planner's plans between them."""

    plan: Plan | None
    work: Budget


def _ramps_without_a_solve(
    problem: Problem, budget: Budget, cache: SolverCache, fast_paths: bool
) -> _RampsFirst | None:
    """For an end at the wheel bound (:func:`planner.fallback.at_wheel_bound`), whose zero
    turn rate no NLP solve meets, the ramps' fallback at once, its inner plans within the
    deadlines of ``budget`` and billed to a budget of their own; None for any other problem,
    or one with no plan at all (``end_speed``)."""
    if not fallback.at_wheel_bound(problem) or fallback.end_speed_reason(problem) is not None:
        return None
    work = Budget(budget.max_solves, budget.max_wall_time, budget.ends_at, began=budget.began)
    made = fallback.between_ramps(problem, None, _planner_at_rest(work, cache, fast_paths))
    return _RampsFirst(made if made is not None and made.status == "feasible" else None, work)


def _solved_drives(
    problem: Problem,
    warm_start: Plan | None,
    routes: _Routes | None,
    budget: Budget,
    cache: SolverCache,
    fast_paths: bool,
    ramps_tried: bool = False,
) -> Plan:
    """The NLP's best plan within ``budget``, or the fallback's (:func:`_plan_drives`);
    with ``ramps_tried`` the fallback plans nothing between a moving end's ramps (it
    was planned, and gave no safe plan)."""
    base = shape_of(problem)
    bounds = _bounds(problem, base)
    chain = SolverChain(fast_paths, newton_first=not guess.turns_at_rest(problem))
    if routes is None:
        routes = _routes_for(problem, fast_paths)
    order = pieces.order(problem, routes.first())
    best, curve, skip_first = None, None, False
    if order == "pieces_first":
        best = _in_pieces(problem, routes.first(), None, budget, cache, chain)
    elif order == "quick_curve_first":
        best, curve, skip_first = _quick_curve_then_pieces(
            problem, base, bounds, warm_start, routes, budget, cache, chain
        )
    for guess_index, start in enumerate(_starting_points(problem, base, warm_start, routes)):
        if guess_index == 0 and skip_first:
            continue
        if (best is not None and best.status == "optimal") or not budget.allows_solve():
            break
        attempt = _attempt_from(problem, base, start, *bounds)
        made = _follow(problem, attempt, guess_index, bounds, budget, cache, chain)
        curve, best = better_plan(curve, made), better_plan(best, made)
    if order == "curve_first" and problem.obstacles and not _safe(best):
        best = _in_pieces(problem, routes.first(), best, budget, cache, chain)
    best = _cheaper_slowed(problem, curve, best)
    assert best is not None
    if best.status not in ("optimal", "feasible"):  # a safe plan, or best with the reason
        plan_inner = None if ramps_tried else _planner_at_rest(budget, cache, fast_paths)
        best = fallback.rescue(problem, best, plan_inner)
    return best


def _planner_at_rest(
    budget: Budget, cache: SolverCache, fast_paths: bool
) -> Callable[[Problem], Plan | None]:
    """The optimal planner for the stretch between a moving end's ramps
    (:func:`planner.fallback.between_ramps`), within the time ``budget`` leaves and billed
    to it; None, and the budget cut, where no time is left."""

    def plan_at_rest(inner: Problem) -> Plan | None:
        left = _time_left(budget)
        if left is not None and left <= 0.0:
            budget.cut = True  # the deadline refused a plan the fallback wanted
            return None
        made = plan_optimal(inner, cache=cache, fast_paths=fast_paths, deadline_s=left)
        assert made.solver is not None
        budget.solves += made.solver.solves  # its work is this plan's
        budget.iterations += made.solver.iterations
        budget.build_ms += made.solver.build_time_ms
        budget.cut = budget.cut or made.status == "timeout"
        return made

    return plan_at_rest


def _time_left(budget: Budget) -> float | None:
    """Seconds left before the budget's nearer deadline, or None without one."""
    left = [
        t
        for t in (
            None if budget.max_wall_time is None else budget.max_wall_time - budget.spent(),
            None if budget.ends_at is None else budget.ends_at - time.perf_counter(),
        )
        if t is not None
    ]
    return min(left) if left else None


def _in_pieces(
    problem: Problem,
    route: FloatArray | None,
    best: Plan | None,
    budget: Budget,
    cache: SolverCache,
    chain: SolverChain,
) -> Plan | None:
    """The better of ``best`` and a plan of pieces along the shortest ``route``
    (:mod:`planner.pieces`), with ``max_attempts`` more solves in the budget; ``best``
    where there is no route."""
    if route is None:
        return best
    budget.max_solves += problem.options.max_attempts
    made = pieces.plan_pieces(problem, route, cache, budget, chain)
    if made is None:
        return best
    if best is None or _RANK[made.status] < _RANK[best.status]:
        return made
    # Between two unsafe plans keep the one curve's: the fallback slows a single curve.
    safe = made.status in ("optimal", "feasible")
    return made if safe and made.status == best.status and made.cost < best.cost else best


def _cheaper_slowed(problem: Problem, single: Plan | None, best: Plan | None) -> Plan | None:
    """``best`` (a plan of pieces), or the one curve ``single`` slowed until its limits hold
    where that is safe and cheaper: pieces can end in a dearer local optimum."""
    if (
        single is None
        or best is None
        or best is single
        or problem.start.v != 0.0
        or problem.goal.v != 0.0
    ):
        return best
    slowed = fallback.slowed(problem, single)
    return slowed if slowed is not None and slowed.cost < best.cost else best


def _follow(
    problem: Problem,
    attempt: _Attempt,
    guess_index: int,
    bounds: tuple[FloatArray, FloatArray],
    budget: Budget,
    cache: SolverCache,
    chain: SolverChain,
) -> Plan | None:
    """Solve, judge and refine from one starting point until it is proven or stuck; the
    line's best plan, or None where no solve ran or finished (a chain without Ipopt whose
    fast paths did not converge sets ``attempt.unfinished`` and ends the line)."""
    best: Plan | None = None
    while budget.allows_solve():
        # A warm shape differs only in Ipopt's options: without Ipopt, the cold one's build.
        shape = replace(attempt.shape, warm=attempt.warm is not None and chain.ipopt)
        params = _parameters(
            problem, shape, attempt.windows.margins, attempt.limit_scale, attempt.windows.times
        )
        with cache.lease(shape) as compiled:
            try:
                solved = chain.solve(Nlp(compiled, params, *bounds), attempt.x0, attempt.warm)
            finally:  # what this solve built is this plan's, even if it raised
                budget.build_ms += 1e3 * compiled.unbilled_build_time()
        if solved.status == FAST_PATHS_ONLY:  # left for Ipopt, which this chain does not run
            if solved.iterations:
                budget.charge(solved)
            attempt.unfinished = True
            break
        budget.charge(solved)
        judged = _judge(problem, shape, solved)
        candidate = _candidate(problem, attempt, guess_index, shape, solved, judged, budget)
        best = better_plan(best, candidate)
        if not _refine(problem, attempt, solved, judged):
            break
    return best


def _safe(made: Plan | None) -> bool:
    return made is not None and made.status in ("optimal", "feasible")


def _quick_curve_then_pieces(
    problem: Problem,
    base: SolverShape,
    bounds: tuple[FloatArray, FloatArray],
    warm_start: Plan | None,
    routes: _Routes,
    budget: Budget,
    cache: SolverCache,
    chain: SolverChain,
) -> tuple[Plan | None, Plan | None, bool]:
    """One curve from the first starting point with the fast paths only, then pieces unless
    it is optimal (:func:`planner.pieces.order`): the best plan, the curve's plan, and
    whether the curve's line finished (so that the main loop need not solve it again)."""
    start = next(_starting_points(problem, base, warm_start, routes))
    attempt = _attempt_from(problem, base, start, *bounds)
    curve = _follow(problem, attempt, 0, bounds, budget, cache, replace(chain, ipopt=False))
    best = curve
    if best is None or best.status != "optimal":
        best = _in_pieces(problem, routes.first(), best, budget, cache, chain)
    return best, curve, not attempt.unfinished


@dataclass(frozen=True)
class _Judgement:
    """A solve's curve, judged independently of the solver."""

    points: FloatArray
    curve: BezierCurve
    assessment: Assessment
    status: str
    objective: float | None
    fooled: bool  # the solver's objective is not the accurate cost of its curve


def _judge(problem: Problem, shape: SolverShape, solved: SolveResult) -> _Judgement:
    points = _points_of(problem, shape, solved.x)
    curve = BezierCurve(points, float(solved.x[shape.decision.final_time]))
    assessment = assess(problem, curve)
    status = solver_status(solved.status, solved.converged, assessment)
    objective = solved.f if np.isfinite(solved.f) else None
    accurate = assessment.effort + problem.weights.time * curve.final_time
    fooled = objective_fooled(objective, accurate)
    if fooled and status == "optimal":
        status = "feasible"  # constraints hold, but the optimum was of a wrong cost
    return _Judgement(points, curve, assessment, status, objective, fooled)


def _candidate(
    problem: Problem,
    attempt: _Attempt,
    guess_index: int,
    shape: SolverShape,
    solved: SolveResult,
    judged: _Judgement,
    budget: Budget,
) -> Plan:
    """The plan of one solve, with the options and work that led to it."""
    options = {
        **vars(problem.options),  # its fields are numbers: no need for asdict's deep copy
        "slots": shape.slots,
        "guess": guess_index,
        "quadrature_intervals": shape.quadrature_intervals,
        "speed_floor": shape.speed_floor,
        "margins": [float(m) for m in attempt.windows.margins],
        "limit_scale": dict(attempt.limit_scale),
    }
    stats = SolverStats(
        iterations=budget.iterations,
        wall_time_ms=0.0,
        return_status=solved.status,
        solves=budget.solves,
        objective=judged.objective,
        build_time_ms=budget.build_ms,
    )
    state = WarmStart(shape, solved.x, solved.multipliers, attempt.windows)
    return make_plan(
        problem, "optimal", judged.curve, judged.status, stats, options, judged.assessment, state
    )


def _refine(problem: Problem, attempt: _Attempt, solved: SolveResult, judged: _Judgement) -> bool:
    """Change the attempt for its next solve; False when this line of solves is done.

    Done when proven or out of time, when the solver did not converge, or when refining
    crosses the discs no less. If the quadrature missed a fast turn, or the curve reverses,
    the safeguards go on and the quadrature nodes double; otherwise the windows, margins and
    limits are tightened where the certificate failed (:func:`_tighten`).
    """
    if judged.status in ("optimal", "timeout"):
        return False
    settled = solved.status in (*CONVERGED, "Solved_To_Acceptable_Level")
    assessment = judged.assessment
    reversed_ = any(v.constraint == "forward_motion" for v in assessment.violations)
    # Where the safeguards are on and the solve still did not converge, more nodes do not
    # help: its solves under a turn-rate limit ran to their cap twice more.
    guarded = attempt.shape.speed_floor
    if (judged.fooled or reversed_) and attempt.refinements < 2 and (settled or not guarded):
        attempt.refinements += 1
        attempt.shape = replace(
            attempt.shape,
            speed_floor=True,
            quadrature_intervals=2 * attempt.shape.quadrature_intervals,
        )
        attempt.x0, attempt.warm = solved.x, None
        return True
    if not settled:
        return False  # the solver did not converge from this guess: try the next one
    # Sum of the discs' certified deficits: sum_i max(0, -bound_i), m.
    deficit = float(np.sum(np.maximum(0.0, -assessment.per_disc_certified)))
    if deficit > 0.0 and deficit >= attempt.deficit:
        return False  # refining made the curve cross discs no better: try the next route
    attempt.deficit = min(attempt.deficit, deficit)
    if not _tighten(problem, assessment, judged.points, attempt):
        return False
    attempt.x0, attempt.warm = solved.x, solved.multipliers
    return True


def _tighten(
    problem: Problem, assessment: Assessment, points: FloatArray, attempt: _Attempt
) -> bool:
    """Fix what failed between samples; False if nothing can be changed.

    Discs whose certified clearance is negative get their windows moved or their margins
    widened (:func:`planner.windows.widen`). A limit exceeded on the dense grid is tightened
    by 1.5 times the excess.
    """
    changed = False
    if np.any(assessment.per_disc_certified < 0.0):
        attempt.windows = widen(problem, attempt.windows, assessment.per_disc_certified, points)
        changed = True
    lim = problem.limits
    for v in assessment.violations:
        if v.constraint.startswith("limits."):
            name = v.constraint.split(".", 1)[1]
            bound = getattr(lim, name)
            if bound:
                attempt.limit_scale[name] = _tightened_scale(attempt, name, bound, v.amount)
                changed = True
    return changed


#: The secant step aims the proven peak this far (relative) under its bound.
LIMIT_AIM = 1e-4


def _tightened_scale(attempt: _Attempt, name: str, bound: float, excess: float) -> float:
    """The next scale of a limit whose proven peak exceeds ``bound`` by ``excess``.

    The first step tightens by 1.5 times the relative excess. The overshoot between samples
    can grow as the samples' bound tightens: with a moving start, the optimum brakes at the
    bound right at the end sample, and braking keeps rising before the first interior
    sample. There the proportional step only converges geometrically (issue 14: excesses
    0.0199, 0.0072, 0.0017, ... of a_max, still 3e-5 over after 6 solves). Later steps are
    secant steps on excess(scale), aimed LIMIT_AIM under the bound; never looser than the
    proportional step, nor tighter than half the scale.
    """
    scale = attempt.limit_scale.get(name, 1.0)
    step = scale * (1 - 1.5 * excess / bound) - 1e-6
    previous = attempt.limit_excess.get(name)
    attempt.limit_excess[name] = (scale, excess)
    if previous is not None and previous[0] != scale and previous[1] != excess:
        slope = (excess - previous[1]) / (scale - previous[0])
        if slope > 0.0:  # a looser scale, a larger excess: the secant is meaningful
            secant = scale - (excess + LIMIT_AIM * bound) / slope
            step = min(step, secant)
    return max(step, 0.5 * scale)


#: Disc slot counts whose solvers :func:`warm_up` builds by default.
WARM_SLOTS: tuple[int, ...] = (0, 1, 2, 3, 4, 6, 8, 12, 16)


def warm_up(slots: tuple[int, ...] = WARM_SLOTS, cache: SolverCache | None = None) -> float:
    """Build the solvers of the common shapes (default options, rest to rest, no limits).

    Returns the seconds spent. A service calls this at startup so that its first request is
    as fast as the hundredth.
    """
    cache = DEFAULT_CACHE if cache is None else cache
    began = time.perf_counter()
    for count in slots:
        obstacles = [{"x": 5.0 + 2.0 * i, "y": 50.0, "radius": 0.5} for i in range(count)]
        problem = Problem.from_dict(
            {"start": {"x": 0, "y": 0}, "goal": {"x": 10, "y": 0}, "obstacles": obstacles}
        )
        shape = shape_of(problem)
        cache.warm_up([shape, replace(shape, warm=True)])
    return time.perf_counter() - began
