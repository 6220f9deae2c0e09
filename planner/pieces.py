"""Plans of several Bezier pieces joined C2, for routes one curve cannot follow.

One curve of degree n has n - 5 free control points: on a long cluttered route it cannot
bend round every disc, and the single-curve NLP fails there (issue 13). This planner splits
the route into K pieces of degree :data:`PIECE_DEGREE`, joined with continuous position,
velocity and acceleration (:class:`planner.nlp.PieceLayout`), and solves the same NLP,
piece by piece in the same terms (:func:`planner.optimal._build_pieces`):

.. math::
    \\min \\sum_k \\frac{1}{T_k} \\int_0^1 (|Z_k'|^2 + w_\\omega \\Omega_k^2) d\\tau
        + w_T \\sum_k T_k

with each piece's discs imposed at its own sample windows and the final time
:math:`T_f = \\sum_k T_k` within its bounds.

The loop follows the single-curve planner's (:mod:`planner.planning`): fit the route,
solve, judge every piece independently of the solver (:func:`planner.result.assess_phases`),
and where a piece's certified clearance from a disc is negative, give the piece that disc or
widen its margin, and solve again from the last solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from planner import bezier, clearance, guess
from planner.curve import BezierCurve
from planner.limit_rows import shift_speed_rows
from planner.limits import certified_peaks
from planner.nlp import (
    PROBLEM_PARAMETER_SIZE,
    SLOT_SIZES,
    Multipliers,
    Nlp,
    SolveResult,
    SolverShape,
    piece_points,
    slots_for,
)
from planner.optimal import SolverCache
from planner.phases import Drive, Phases
from planner.problem import Limits, Problem
from planner.result import (
    CONVERGED,
    Plan,
    SolverStats,
    better_plan,
    objective_fooled,
    plan_of_phases,
    solver_status,
)
from planner.windows import DiscWindows, disc_windows

if TYPE_CHECKING:
    from planner.planning import Budget, SolverChain

FloatArray = NDArray[np.float64]

#: Degree of each piece: two free control points between the three at each join.
PIECE_DEGREE = 7
#: Piece counts with solvers of their own (a route takes the smallest that fits).
PIECE_COUNTS: tuple[int, ...] = (2, 3, 4, 5, 6, 8, 10, 12, 16)
#: Discs a piece can bend round, about; the route's discs set the piece count.
DISCS_PER_PIECE = 3
#: Discs near the route from which pieces are tried before one curve.
PIECES_FIRST = 10
#: Discs near the route from which pieces are tried right after the curve's fast paths.
PIECES_EARLY = 7
#: Samples per disc and piece, limit samples and Gauss intervals per piece.
PIECE_DISC_SAMPLES, PIECE_LIMIT_SAMPLES, PIECE_QUADRATURE = 8, 12, 8
#: The scale of every limit on the first solve of a route's line: its rows hold at
#: PIECE_LIMIT_SAMPLES instants a piece, and between them the first solve overshot the bound
#: by 0.8-3.6% on the long fields, so that nearly every line took a second solve to tighten
#: it (docs/tuning.md).
FIRST_LIMIT_SCALE = 0.98
#: A piece is given the discs within twice their radius or this share of its length.
REACH = 0.35
#: The speed floor of the pieces, as a share of the guess's mean speed.
SPEED_FLOOR = 0.2
#: Where a piece is sampled for its length and its clearance from the discs.
_LENGTH_GRID = np.linspace(0.0, 1.0, 201)
#: Ipopt's words for a solve whose end point refinement can build on, and for one that ran
#: out of iterations (whose end point the next solve goes on from).
SETTLED = frozenset({*CONVERGED, "Solved_To_Acceptable_Level"})
CAPPED = frozenset({"Maximum_Iterations_Exceeded"})
#: A disc's margin grows by this many times its deficit where a piece crosses it.
MARGIN_STEP = 3.0
#: Shortest piece, as a share of its duration in the guess: a piece that shrinks to nothing
#: (0.1 s, 184 m/s^2 seen) is legal but ill-conditioned, and its neighbours take its part.
MIN_DURATION = 0.2
#: Refinements of one route's solve, at most.
MAX_REFINEMENTS = 6
#: Lines of more pieces tried where the first stalls (:func:`plan_pieces`).
ESCALATIONS = 2
#: A limit exceeded by more than this share of its bound, between the samples of a line
#: that a line of more pieces follows, pauses the line (tightened) until those lines have
#: had their turn: its tightened plan cruises that much under the bound (a start at 0.97
#: v_max on a long field, 6.3% over: 49.67 at 0.887 v_max against 43.02 in 6 pieces;
#: docs/tuning.md).
RESAMPLE_EXCESS = 0.03
#: A limit binds where its certified margin is below this share of its bound.
BINDING = 0.01
#: The limits that an optimum rides over a stretch, where pieces come closer to it than
#: one curve (an acceleration bound binds at its ends, where pieces gained little:
#: docs/tuning.md).
RIDDEN = ("v_max", "omega_max", "wheel_speed_max")
#: Pieces of a plan that rides a limit, fitted to its one curve (:func:`along_curve`).
LIMIT_PIECES = 6


@dataclass
class PieceSlots:
    """Which discs each piece keeps clear of, where, and with what margin.

    Attributes
    ----------
    discs : list of ndarray of int
        Per piece, the indices of the problem's discs it is given.
    times : list of ndarray, shape (len(discs[k]), PIECE_DISC_SAMPLES)
        Their sample times in the piece's normalised time.
    margins : list of ndarray, shape (len(discs[k]),)
        Extra radius per disc and piece, m.
    """

    discs: list[NDArray[np.intp]]
    times: list[FloatArray]
    margins: list[FloatArray]

    @property
    def per_piece(self) -> int:
        return max((len(d) for d in self.discs), default=0)


def near_discs(problem: Problem, route: FloatArray) -> int:
    """How many discs the route passes closer than their own (inflated) radius."""
    centres, radii = _discs(problem)
    if radii.size == 0:
        return 0
    dense = _resample(route, max(64, int(8 * len(route))))
    gap = np.hypot(dense[:, None, 0] - centres[:, 0], dense[:, None, 1] - centres[:, 1])
    return int(np.sum((gap - radii).min(axis=0) < radii))


def piece_count(problem: Problem, route: FloatArray) -> int:
    """K from the scene: one piece per :data:`DISCS_PER_PIECE` discs near the route
    (:func:`near_discs`), at least two."""
    wanted = max(2, math.ceil(near_discs(problem, route) / DISCS_PER_PIECE))
    return next((k for k in PIECE_COUNTS if k >= wanted), PIECE_COUNTS[-1])


def order(problem: Problem, route: FloatArray | None) -> str:
    """When pieces are tried, from the discs the route passes (:func:`near_discs`):

    - ``pieces_first`` from :data:`PIECES_FIRST` discs: a degree-11 curve rarely bends round
      more (docs/tuning.md);
    - ``quick_curve_first`` from :data:`PIECES_EARLY`: one curve from the route with the fast
      paths only, then pieces, and only then the curve's other guesses and Ipopt, whose
      solves there run to their iteration cap;
    - ``curve_first`` otherwise, and where there is no route: pieces only if no curve is safe.
    """
    if route is None or len(problem.obstacles) < PIECES_EARLY:
        return "curve_first"
    near = near_discs(problem, route)
    if near >= PIECES_FIRST:
        return "pieces_first"
    return "quick_curve_first" if near >= PIECES_EARLY else "curve_first"


def _discs(problem: Problem) -> tuple[FloatArray, FloatArray]:
    return problem.disc_centres, np.asarray(problem.inflated_radii, dtype=float)


def _resample(route: FloatArray, count: int) -> FloatArray:
    """``count`` points evenly spaced in arc length along a polyline."""
    steps = np.linalg.norm(np.diff(route, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    at = np.linspace(0.0, along[-1], count)
    return np.column_stack([np.interp(at, along, route[:, 0]), np.interp(at, along, route[:, 1])])


def piece_shape(problem: Problem, pieces: int, slots: int) -> SolverShape:
    """The solver shape of a plan of ``pieces`` pieces with ``slots`` disc slots each."""
    return SolverShape(
        degree=PIECE_DEGREE,
        slots=slots_for(slots),
        constraint_samples=PIECE_LIMIT_SAMPLES,
        disc_samples=PIECE_DISC_SAMPLES,
        quadrature_intervals=PIECE_QUADRATURE,
        rest_start=problem.start.v == 0.0,
        rest_end=problem.goal.v == 0.0,
        limits=problem.limits.active(),
        speed_floor=True,
        pieces=pieces,
    )


def fit(problem: Problem, shape: SolverShape, route: FloatArray, final_time: float) -> FloatArray:
    """Decision vector whose pieces follow ``route``, each 1/K of ``final_time`` along the
    guess's time law (:func:`planner.guess.time_law`), by least squares on everything but
    the durations (the control points are affine in it for fixed durations).

    Equal times, not equal shares of the discs near the route: on the 12 long fields of
    20 m, equal times made 10 plans optimal in pieces, equal shares 6 (docs/tuning.md)."""
    e_start = np.array([math.cos(problem.start.theta), math.sin(problem.start.theta)])
    e_goal = np.array([math.cos(problem.goal.theta), math.sin(problem.goal.theta)])
    local = np.linspace(0.0, 1.0, 4 * shape.degree + 1)
    basis = bezier.basis_matrix(shape.degree, local)
    global_tau = (np.arange(shape.pieces)[:, None] + local) / shape.pieces
    power = guess.law_power(problem)
    law = guess.time_law(global_tau, shape.rest_start, shape.rest_end, power, cruise=True)
    target = guess.smooth_path(route, e_start, e_goal, law.ravel()).reshape(shape.pieces, -1, 2)
    return _fit_points(problem, shape, target, basis, final_time, mu_floor(problem, shape, route))


def _fit_points(
    problem: Problem,
    shape: SolverShape,
    target: FloatArray,
    basis: FloatArray,
    final_time: float,
    mu_least: float,
) -> FloatArray:
    """The least-squares decision vector whose pieces, each 1/K of ``final_time`` long, pass
    through ``target`` (K, samples, 2) at the rows of ``basis`` (samples, n + 1); mu at
    least twice ``mu_least``."""
    layout = shape.piecewise
    p = problem_vector(problem)
    base = np.zeros(layout.size)
    base[list(layout.durations)] = final_time / shape.pieces
    # The curves at base and at base plus each unit vector past the durations, in one go.
    steps = np.tile(base[:, None], (1, 1 + layout.size - shape.pieces))
    steps[shape.pieces :, 1:] += np.eye(layout.size - shape.pieces)
    curves = _curves(shape, steps, p, basis)  # (K, samples, 2, columns)
    offset = curves[..., 0]
    matrix = (curves[..., 1:] - offset[..., None]).reshape(-1, layout.size - shape.pieces)
    x = base.copy()
    x[shape.pieces :], *_ = np.linalg.lstsq(matrix, (target - offset).ravel(), rcond=None)
    for k in layout.mu:
        x[k] = max(x[k], 2.0 * mu_least)
    return x


def _curves(shape: SolverShape, x: FloatArray, p: FloatArray, basis: FloatArray) -> FloatArray:
    """Every piece sampled on the fit grid for each column of ``x`` (size, columns): shape
    (K, samples, 2, columns)."""
    pieces = piece_points(shape, x, p)
    return np.stack(
        [np.einsum("sn,ndc->sdc", basis, np.stack(np.broadcast_arrays(*pts))) for pts in pieces]
    )


def mu_floor(problem: Problem, shape: SolverShape, route: FloatArray) -> float:
    """Lower bound of mu at a rest end, as for one curve with the first piece's share of
    the route (see :func:`planner.planning._mu_min`)."""
    n = shape.degree
    return 0.5 * guess.path_length(route) / shape.pieces / (n * (n - 1))


def problem_vector(problem: Problem) -> FloatArray:
    """The problem-wide part of the parameter vector (:func:`planner.planning`)."""
    from planner.planning import _problem_parameters  # the one place it is built

    return _problem_parameters(problem)


def points_of(shape: SolverShape, x: FloatArray, p: FloatArray) -> list[FloatArray]:
    """Control points (n + 1, 2) of every piece."""
    return [np.stack(np.broadcast_arrays(*pts)).astype(float) for pts in piece_points(shape, x, p)]


def place_slots(problem: Problem, pieces: list[FloatArray]) -> PieceSlots:
    """Give each piece the discs its curve passes within reach of, with sample windows.

    The reach is generous (:data:`REACH`), because the solve moves the curve; a disc a
    piece crosses later is added by :func:`refine`.
    """
    centres, radii = _discs(problem)
    discs, times, margins = [], [], []
    for k, points in enumerate(pieces):
        z = bezier.evaluate(points, _LENGTH_GRID)[0]
        length = _polygon_length(z)
        gap = (
            (np.hypot(z[:, None, 0] - centres[:, 0], z[:, None, 1] - centres[:, 1]) - radii).min(
                axis=0
            )
            if radii.size
            else np.zeros(0)
        )
        chosen = np.flatnonzero(gap < _reach(radii, length))
        own_ends = (k == 0, k == len(pieces) - 1)
        windows = _windows(centres[chosen], radii[chosen], points, length, own_ends)
        discs.append(chosen)
        times.append(windows.times)
        margins.append(windows.margins)
    return PieceSlots(discs, times, margins)


def _reach(radii: FloatArray, length: float) -> FloatArray:
    """How near (m) a piece of ``length`` m comes to a disc for it to be given the disc."""
    return np.maximum(2.0 * radii, REACH * length)


def _polygon_length(z: FloatArray) -> float:
    """Length (m) of the polygon through points ``z`` (N, 2): a piece's, sampled densely."""
    return float(np.sum(np.linalg.norm(np.diff(z, axis=0), axis=1)))


def _windows(
    centres: FloatArray,
    radii: FloatArray,
    points: FloatArray,
    length: float,
    own_ends: tuple[bool, bool],
) -> DiscWindows:
    """Each disc's samples over all of the piece (``length`` m) within reach of it: the
    solve moves the curve, and a window as narrow as one curve's lets it slip through
    between. ``own_ends``: which of the piece's ends are the plan's start and goal."""
    reach = _reach(radii, length)
    return disc_windows(centres, radii, points, PIECE_DISC_SAMPLES, reach, own_ends)


def parameters(problem: Problem, shape: SolverShape, line: _Line) -> FloatArray:
    """The solver's parameter vector: the problem (limits tightened by the line's
    ``limit_scale``, the speed floor a share of the guess's mean speed), then each piece's
    slots; unused slots are switched off."""
    slots, limit_scale = line.slots, line.limit_scale
    fixed = problem_vector(problem)
    layout = shape.parameters
    # A floor under the slowest speed the limits allow (v_max as tightened), never above it.
    speed_cap = fixed[layout.index("v_max")] if problem.limits.v_max is not None else math.inf
    fixed[layout.index("w_min")] = SPEED_FLOOR * min(line.mean_speed, 0.5 * speed_cap)
    for name, scale in limit_scale.items():
        fixed[layout.index(name)] *= scale
    shift_speed_rows(shape, fixed, problem.limits.v_max)
    per_piece, count = shape.slots, shape.slots * shape.pieces
    all_centres, all_radii = _discs(problem)
    centres, radii = np.zeros((count, 2)), np.ones(count)
    times = np.tile(np.linspace(0.0, 1.0, shape.disc_samples), (count, 1))
    active = np.zeros(count, dtype=bool)
    for k, chosen in enumerate(slots.discs):
        at = slice(k * per_piece, k * per_piece + len(chosen))
        centres[at], times[at] = all_centres[chosen], slots.times[k]
        radii[at] = all_radii[chosen] + slots.margins[k]
        active[at] = True
    p = layout.pack(fixed, centres, radii, times)
    table = p[PROBLEM_PARAMETER_SIZE:].reshape(count, layout.slot_size)
    table[~active, 0:4] = 0.0
    return p


def bounds(
    problem: Problem, shape: SolverShape, route: FloatArray, guess_durations: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(lbx, ubx): each duration at least :data:`MIN_DURATION` of the guess's, mu above
    its floor."""
    layout = shape.piecewise
    lbx, ubx = np.full(layout.size, -np.inf), np.full(layout.size, np.inf)
    lbx[: shape.pieces] = MIN_DURATION * guess_durations
    ubx[: shape.pieces] = problem.time_window[1]
    for k in layout.mu:
        lbx[k] = mu_floor(problem, shape, route)
    return lbx, ubx


@dataclass
class _Line:
    """One route's line of solves: the shape, the last solution, the slots and limits."""

    route: FloatArray
    shape: SolverShape
    x: FloatArray  # where the next solve starts
    slots: PieceSlots
    mean_speed: float
    guess_durations: FloatArray
    limit_scale: dict[str, float] = field(default_factory=dict)
    refinements: int = 0
    #: The last converged solve's multipliers, while the constraint rows stay the same.
    warm: Multipliers | None = None
    #: Whether a line of more pieces follows where this one stalls (:func:`plan_pieces`).
    escalates: bool = False
    #: Set where a limit was far over its bound (:data:`RESAMPLE_EXCESS`): the line waits,
    #: refined, until the lines of more pieces have had their turn.
    paused: bool = False


def plan_pieces(
    problem: Problem,
    route: FloatArray,
    cache: SolverCache,
    budget: Budget,
    chain: SolverChain | None = None,
) -> Plan | None:
    """The best plan of pieces along ``route`` (K, 2) within the budget (see the module
    docstring); None if the budget allows no solve. ``chain`` solves each NLP (the
    interior point, then Ipopt, by default).

    A piece of degree :data:`PIECE_DEGREE` bends round a few discs at most; where one
    cannot, its line stalls however its margins grow. So the line of
    :func:`piece_count` pieces is first solved with the interior point alone, and where
    that gives no optimal plan, lines of more pieces (:func:`more_pieces`) follow, each with
    ``max_attempts`` solves more; a line paused far over a limit (:func:`refine`) goes on
    after them; only then does Ipopt take the first line's NLPs, whose solves on a stalled
    line run for seconds.
    """
    if chain is None:
        from planner.planning import SolverChain  # planning imports this module

        chain = SolverChain()
    count = piece_count(problem, route)
    lines: list[tuple[int, SolverChain]] = [(count, chain)]
    if chain.fast_paths and chain.ipopt:
        quick = replace(chain, ipopt=False)
        lines = [(k, quick) for k in (count, *more_pieces(count))] + lines
    best: Plan | None = None
    paused: list[tuple[_Line, SolverChain]] = []
    for index, (pieces, line_chain) in enumerate(lines):
        if line_chain.ipopt and paused:  # more pieces gave no optimal plan: resume those
            best = _resume(problem, paused, best, cache, budget)
            if best is not None and best.status == "optimal":
                break
        if index > 0:  # the caller gave the first line its solves
            budget.max_solves += problem.options.max_attempts
        line = start_line(problem, route, pieces)
        line.escalates = index + 1 < len(lines) and lines[index + 1][0] > pieces
        best = better_plan(best, _plan_line(problem, line, cache, budget, line_chain))
        if best is not None and best.status == "optimal":
            break
        if line.paused:
            paused.append((line, line_chain))
    return best


def _resume(
    problem: Problem,
    paused: list[tuple[_Line, SolverChain]],
    best: Plan | None,
    cache: SolverCache,
    budget: Budget,
) -> Plan | None:
    """Go on with the lines paused far over a limit (already tightened), each with
    ``max_attempts`` solves more, until one is optimal; the best plan so far."""
    while paused:
        line, chain = paused.pop(0)
        line.paused = line.escalates = False
        budget.max_solves += problem.options.max_attempts
        best = better_plan(best, _plan_line(problem, line, cache, budget, chain))
        if best is not None and best.status == "optimal":
            break
    return best


def more_pieces(count: int) -> tuple[int, ...]:
    """The piece counts tried after ``count`` where its line stalls: each the first of
    :data:`PIECE_COUNTS` from 1.5 times the one before (or the largest),
    :data:`ESCALATIONS` of them at most."""
    counts: list[int] = []
    for _ in range(ESCALATIONS):
        last = counts[-1] if counts else count
        wanted = math.ceil(1.5 * last)
        larger = next((k for k in PIECE_COUNTS if k >= wanted), PIECE_COUNTS[-1])
        if larger <= last:
            break
        counts.append(larger)
    return tuple(counts)


def _plan_line(
    problem: Problem, line: _Line, cache: SolverCache, budget: Budget, chain: SolverChain
) -> Plan | None:
    """Solve, judge and refine one line until its plan is optimal, it stalls or the budget
    ends; its best plan (None if no solve ran)."""
    best: Plan | None = None
    while budget.allows_solve() and line.refinements <= MAX_REFINEMENTS:
        solved, params = _solve(problem, line, cache, budget, chain)
        plan, points = judge(problem, solved, params, budget, line)
        best = better_plan(best, plan)
        if plan.status == "optimal":
            break
        line.refinements += 1
        if solved.status in CAPPED:  # out of iterations: go on from where it stopped
            line.x, line.warm = solved.x, None
            continue
        rows = line.shape.slots
        if solved.status not in SETTLED or not refine(problem, line, plan, points, solved):
            break  # it broke down, or nothing can be tightened
        line.x = solved.x
        line.warm = solved.multipliers if line.shape.slots == rows else None
        if line.paused:  # far over a limit: the lines of more pieces first
            break
    return best


def start_line(problem: Problem, route: FloatArray, pieces: int | None = None) -> _Line:
    """The fitted guess of a route in ``pieces`` pieces (:func:`piece_count` by default)
    and its first slots."""
    if pieces is None:
        pieces = piece_count(problem, route)
    shape = piece_shape(problem, pieces, 1)
    length = guess.path_length(route)
    final_time = guess.guess_time(problem, length)
    if problem.limits.v_max is not None:  # the guess's peak speed within v_max
        lo, hi = problem.time_window
        power = guess.law_power(problem)
        peak = guess.law_peak_speed(shape.rest_start, shape.rest_end, power, cruise=True)
        peak *= length
        final_time = min(max(final_time, peak / problem.limits.v_max, lo), hi)
    line = _line(problem, route, fit(problem, shape, route, final_time), shape, final_time)
    line.limit_scale.update(first_limit_scales(problem))
    return line


def first_limit_scales(problem: Problem) -> dict[str, float]:
    """The scale of each limit set on a route line's first solve: :data:`FIRST_LIMIT_SCALE`,
    but never below a moving end's speed over a speed or wheel-speed bound
    (:func:`end_speed_share`): under it the end's wheel rows cannot hold, and the plan
    must slow down at once (at 0.98, a start at v_max came out 0.5% dearer)."""
    return {
        name: min(1.0, max(FIRST_LIMIT_SCALE, end_speed_share(problem, name)))
        for name in ("v_max", "omega_max", "a_max", "wheel_speed_max")
        if getattr(problem.limits, name) is not None
    }


def end_speed_share(problem: Problem, name: str) -> float:
    """A moving end's speed over the bound of limit ``name``, for a speed or wheel-speed
    bound (0 for the other limits)."""
    bound = getattr(problem.limits, name)
    if name not in ("v_max", "wheel_speed_max") or not bound:
        return 0.0
    return max(problem.start.v, problem.goal.v) / bound


def end_speed_floor(problem: Problem, name: str) -> float:
    """The least scale of limit ``name`` at which a moving end still meets its own rows:
    :func:`end_speed_share` for the wheel-speed bound, whose rows at an end also hold its
    turn rate; 0 for the others (the speed row stands inside the curve at an end,
    :func:`planner.limit_rows.shift_speed_rows`)."""
    return end_speed_share(problem, name) if name == "wheel_speed_max" else 0.0


def curve_line(problem: Problem, curve: BezierCurve, pieces: int) -> _Line:
    """The line of ``pieces`` pieces fitted to one curve, its path and its time law: piece
    k follows the curve over :math:`t \\in [k T / K, (k + 1) T / K]`."""
    shape = piece_shape(problem, pieces, 1)
    local = np.linspace(0.0, 1.0, 4 * shape.degree + 1)
    global_tau = ((np.arange(pieces)[:, None] + local) / pieces).ravel()
    target = bezier.evaluate(curve.points, global_tau)[0].reshape(pieces, -1, 2)
    route = bezier.evaluate(curve.points, _LENGTH_GRID)[0]
    basis = bezier.basis_matrix(shape.degree, local)
    least = mu_floor(problem, shape, route)
    x = _fit_points(problem, shape, target, basis, curve.final_time, least)
    return _line(problem, route, x, shape, curve.final_time)


def _line(
    problem: Problem, route: FloatArray, x: FloatArray, shape: SolverShape, final_time: float
) -> _Line:
    """The line that starts at ``x``, a fit of ``route`` over ``final_time`` s, with the
    slots of the discs its pieces pass."""
    slots = place_slots(problem, points_of(shape, x, problem_vector(problem)))
    # A slot to spare, so that a disc added by refinement rarely needs a solver of its own.
    shape = piece_shape(problem, shape.pieces, _with_spare(slots.per_piece))
    speed = guess.path_length(route) / final_time
    return _Line(route, shape, x, slots, speed, x[: shape.pieces].copy())


def _with_spare(discs: int) -> int:
    """Slots for ``discs`` discs and one to spare, within the largest slot count (a piece
    within reach of every disc a problem may have keeps none to spare)."""
    return min(discs + 1, SLOT_SIZES[-1])


def _solve(
    problem: Problem, line: _Line, cache: SolverCache, budget: Budget, chain: SolverChain
) -> tuple[SolveResult, FloatArray]:
    params = parameters(problem, line.shape, line)
    lbx, ubx = bounds(problem, line.shape, line.route, line.guess_durations)
    # Only Ipopt's options tell a warm shape from a cold one: a chain without Ipopt
    # solves on the cold shape's build, and builds no second one.
    shape = replace(line.shape, warm=line.warm is not None and chain.ipopt)
    assert shape.pieces > 1, "one piece is the single-curve NLP, whose last row is no T_f"
    with cache.lease(shape) as compiled:
        assert compiled.derivatives is not None, "a plan of pieces is built with them"
        lbg, ubg = _row_bounds(
            problem, line.slots, compiled.constraint_count, compiled.derivatives.slot_rows
        )
        nlp = Nlp(compiled, params, lbx, ubx, lbg, ubg)
        try:
            solved = chain.solve(nlp, np.clip(line.x, lbx, ubx), line.warm)
        finally:  # what this solve built is this plan's, even if it raised
            budget.build_ms += 1e3 * compiled.unbilled_build_time()
    budget.charge(solved)
    return solved, params


def _row_bounds(
    problem: Problem, slots: PieceSlots, rows: int, slot_rows: NDArray[np.intp]
) -> tuple[FloatArray, FloatArray]:
    """(lbg, ubg): every row g >= 0, but an unused slot's rows free (Ipopt then carries no
    slack for them) and the last row, T_f = sum T_k, within the problem's time window.
    ``slot_rows`` (K slots, disc_samples) are the rows of each slot, piece by piece
    (:attr:`planner.derivatives.PieceDerivatives.slot_rows`)."""
    lbg, ubg = np.zeros(rows), np.full(rows, np.inf)
    per_piece = slot_rows.shape[0] // len(slots.discs)
    for k, given in enumerate(slots.discs):
        lbg[slot_rows[k * per_piece + len(given) : (k + 1) * per_piece]] = -np.inf
    lbg[-1], ubg[-1] = problem.time_window
    return lbg, ubg


def judge(
    problem: Problem, solved: SolveResult, params: FloatArray, budget: Budget, line: _Line
) -> tuple[Plan, list[FloatArray]]:
    """The plan of one solve of ``line``, judged independently of the solver, and its
    pieces' points."""
    shape = line.shape
    points = points_of(shape, solved.x, params)
    items, clock = [], 0.0
    for k, pts in enumerate(points):
        duration = float(solved.x[k])
        items.append(Drive(clock, BezierCurve(pts, duration)))
        clock += duration
    stats = SolverStats(
        iterations=budget.iterations,
        wall_time_ms=0.0,
        return_status=solved.status,
        solves=budget.solves,
        objective=float(solved.f) if np.isfinite(solved.f) else None,
        build_time_ms=budget.build_ms,
    )
    options = {
        **vars(problem.options),
        "pieces": shape.pieces,
        "piece_degree": shape.degree,
        "limit_scale": dict(line.limit_scale),
    }
    plan = plan_of_phases(problem, "optimal", Phases(tuple(items)), None, stats, options)
    plan.status = solver_status(solved.status, solved.converged, plan.assessment)
    if plan.status == "optimal" and objective_fooled(stats.objective, plan.cost):
        plan.status = "feasible"  # constraints hold, but the optimum was of a wrong cost
    return plan, points


def refine(
    problem: Problem, line: _Line, plan: Plan, points: list[FloatArray], solved: SolveResult
) -> bool:
    """Change the line for its next solve; False if nothing can be changed.

    A piece that crosses a disc it was not given gets it; one that crosses a disc it has
    gets that disc's window moved to the crossing, or its margin grown by
    :data:`MARGIN_STEP` times the deficit where the crossing lies inside the window. A limit
    exceeded is tightened by 1.5 times its excess; one exceeded by more than
    :data:`RESAMPLE_EXCESS` also pauses a line that a line of more pieces follows
    (:func:`plan_pieces` resumes it where those give no optimal plan). The quadrature nodes
    double where the solver's objective was not the accurate cost.
    """
    changed = _refine_discs(problem, line, points)
    far_over = False  # pieces too long for their samples: more pieces first
    for v in plan.assessment.violations:
        if v.constraint.startswith("limits."):
            name = v.constraint.split(".", 1)[1]
            bound = getattr(problem.limits, name)
            far_over = far_over or (bool(bound) and v.amount > RESAMPLE_EXCESS * bound)
            if bound:
                scale = line.limit_scale.get(name, 1.0)
                tightened = max(0.5 * scale, scale * (1 - 1.5 * v.amount / bound))
                # Never below a moving end's wheel rows (the speed row is shifted instead):
                # the NLP would have no point left.
                tightened = max(tightened, end_speed_floor(problem, name))
                if tightened < scale:
                    line.limit_scale[name] = tightened
                    changed = True
    objective = solved.f if np.isfinite(solved.f) else None
    if objective_fooled(objective, plan.cost):
        line.shape = replace(line.shape, quadrature_intervals=2 * line.shape.quadrature_intervals)
        changed = True
    if line.slots.per_piece > line.shape.slots:
        line.shape = replace(line.shape, slots=slots_for(_with_spare(line.slots.per_piece)))
    line.paused = changed and far_over and line.escalates
    return changed


def _refine_discs(problem: Problem, line: _Line, points: list[FloatArray]) -> bool:
    """The disc part of :func:`refine`, piece by piece."""
    centres, radii = _discs(problem)
    changed = False
    slots = line.slots
    for k, pts in enumerate(points):
        bound = clearance.certified_clearance(pts, centres, radii, 1e-5, enough=0.0)
        crossed = np.flatnonzero(bound < 0.0)
        length = _polygon_length(bezier.evaluate(pts, _LENGTH_GRID)[0]) if crossed.size else 0.0
        for i in crossed:
            deficit = float(-bound[i])
            where = np.flatnonzero(slots.discs[k] == i)
            own_ends = (k == 0, k == len(points) - 1)
            placed = _windows(centres[i : i + 1], radii[i : i + 1], pts, length, own_ends)
            if where.size == 0:
                slots.discs[k] = np.append(slots.discs[k], i)
                slots.times[k] = np.vstack([slots.times[k], placed.times])
                slots.margins[k] = np.append(slots.margins[k], placed.margins)
            else:
                j = int(where[0])
                window = slots.times[k][j]
                if window[0] <= _closest_time(pts, centres[i]) <= window[-1]:
                    # Inside the window the dip lies between samples, and the next solve
                    # moves the curve too: 1.5 times the deficit closed only half of it.
                    slots.margins[k][j] += MARGIN_STEP * deficit + 1e-6
                else:
                    slots.times[k][j] = placed.times[0]
                    slots.margins[k][j] = max(slots.margins[k][j], placed.margins[0])
            changed = True
    return changed


def _closest_time(points: FloatArray, centre: FloatArray) -> float:
    """Normalised time where a piece passes closest to ``centre``."""
    grid = np.linspace(0.0, 1.0, 2001)
    z = bezier.evaluate(points, grid)[0]
    return float(grid[int(np.argmin(np.hypot(z[:, 0] - centre[0], z[:, 1] - centre[1])))])


def rides_limits(limits: Limits, curve: BezierCurve) -> bool:
    """Whether a limit of :data:`RIDDEN` binds on ``curve``: its certified peak
    (:func:`planner.limits.certified_peaks`) is within :data:`BINDING` of its bound."""
    if all(getattr(limits, name) is None for name in RIDDEN):
        return False
    peaks = certified_peaks(limits, Phases((Drive(0.0, curve),)))
    return any(
        peaks[name] >= (1.0 - BINDING) * getattr(limits, name) for name in RIDDEN if name in peaks
    )


def along_curve(
    problem: Problem, curve: BezierCurve, cache: SolverCache, budget: Budget, chain: SolverChain
) -> Plan | None:
    """The plan of :data:`LIMIT_PIECES` pieces from one curve fitted to them
    (:func:`curve_line`), or None if the budget allows no solve.

    One polynomial cannot hold a speed (or a turn rate, or a wheel speed) at its bound over
    a stretch and leave it smoothly; pieces joined C2 come close to the exact optimum, which
    rides the bound (about 2% cheaper on the exam's problem, docs/benchmarks.md).
    """
    line = curve_line(problem, curve, LIMIT_PIECES)
    return _plan_line(problem, line, cache, budget, chain)
