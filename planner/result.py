"""The plan a planner returns, and the checks that decide its status.

Whatever the method, a plan is judged on its final curve alone: the cost by an accurate
quadrature, clearance by dense samples and by a proof over all t
(:mod:`planner.clearance`), limits on a dense grid, and the end conditions at both ends with
the heading taken as its limit at rest. Nothing is copied from a solver's own view.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from planner import bezier, clearance, quadrature
from planner.curve import (
    BezierCurve,
    FlatCurve,
    MonomialCurve,
    PiecewiseHodograph,
    sample_normalised,
)
from planner.flat import UnicycleTrajectory, wrap_angle
from planner.limits import certified_peaks
from planner.phases import Drive, Phases, Turn
from planner.problem import Limits, Problem

FloatArray = NDArray[np.float64]
Status = Literal["optimal", "feasible", "infeasible", "timeout", "failed"]

#: End conditions must hold to this (m, rad, m/s).
BOUNDARY_TOLERANCE = 1e-6
#: Limits must hold on the dense grid to this relative tolerance.
LIMIT_TOLERANCE = 1e-6
#: The proven clearance bound is tightened to within this of the true minimum, m.
CLEARANCE_TOLERANCE = 1e-5
#: Points of the dense grid for clearance and limit checks.
DENSE_POINTS = 2001
#: A heading change of more than this (rad) between dense-grid neighbours that the turn rate
#: does not explain is a reversal (cusp).
REVERSAL_TOLERANCE = 0.3
#: Accurate quadrature: graded Gauss intervals (shared among the pieces between speed
#: minima, at least ACCURATE_MIN_INTERVALS each) and points per interval.
ACCURATE_INTERVALS = 200
ACCURATE_MIN_INTERVALS = 24
ACCURATE_ORDER = 8
ACCURATE_GRADING = 0.95
#: Each piece's end intervals are split geometrically over this many decades (to ~1e-14 T).
ACCURATE_END_DECADES = 10
#: The accurate cost is reported only if it agrees with the rule of twice the nodes to this
#: (relative); beyond it the plan carries a ``cost_accuracy`` violation of the gap.
COST_TOLERANCE = 1e-3
#: Speed minima are bracketed on this many points of tau, then bisected.
SPEED_GRID = 4097
#: Halvings of a grid step that bracket a speed minimum: 2^-12 down to about 2^-48.
BISECTIONS = 36
#: Newton steps that polish an eigenvalue root of the speed's slope.
NEWTON_POLISH = 2
#: A speed minimum inside the curve below this fraction of its peak speed is a near-stop;
#: if the heading turns by more than pi / 2 across it, the plan hides a turn in place
#: (``forward_motion``): there Z' ~ a + b dtau with a . b = 0, so the turn across
#: +-STOP_LAYER |a| / |b| is 2 atan(STOP_LAYER), about pi.
NEAR_STOP = 1e-3
STOP_LAYER = 10.0


@dataclass(frozen=True)
class Violation:
    """A constraint the plan does not meet: the contract path it concerns and by how much.

    Attributes
    ----------
    constraint : str
        ``obstacles.3``, ``limits.v_max``, ``goal.theta``, ...
    amount : float
        Size of the violation in the constraint's units (m, rad, m/s, ...).
    """

    constraint: str
    amount: float

    @property
    def unit(self) -> str:
        """The unit of :attr:`amount` (:func:`violation_unit`)."""
        return violation_unit(self.constraint)


#: The unit of a violation's amount, by its constraint (``obstacles.N`` share one).
_UNITS = {
    "obstacles": "m",
    "start": "m",
    "goal": "m",
    "start.theta": "rad",
    "goal.theta": "rad",
    "start.v": "m/s",
    "goal.v": "m/s",
    "forward_motion": "rad",
    "limits.v_max": "m/s",
    "limits.omega_max": "rad/s",
    "limits.a_max": "m/s^2",
    "limits.wheel_speed_max": "m/s",
}


def violation_unit(constraint: str) -> str:
    """The unit of a violation's amount: ``m`` for ``obstacles.3``, ``m/s`` for
    ``limits.v_max``, ...; empty for a constraint this version does not know."""
    if constraint in _UNITS:
        return _UNITS[constraint]
    return _UNITS.get(constraint.split(".")[0], "") if constraint.startswith("obstacles.") else ""


@dataclass(frozen=True)
class Assessment:
    """What the final curve achieves, measured independently of any solver."""

    effort: float
    min_sampled: float | None
    certified_lower_bound: float | None
    per_disc_certified: FloatArray
    boundary_position: float
    boundary_heading: float
    boundary_speed: float
    limit_ratios: dict[str, float]
    violations: tuple[Violation, ...]
    #: Each limit that is set: its ``bound``, its ``certified_peak`` over all t
    #: (:mod:`planner.limits`) and the ``margin`` between, in the limit's SI units. A limit
    #: whose peak could not be proven finite is left out (and is a violation).
    limit_margins: dict[str, dict[str, float]] = field(default_factory=dict)


@lru_cache(maxsize=8)
def _dense_grid(points: int) -> FloatArray:
    grid = np.linspace(0.0, 1.0, points)
    grid.setflags(write=False)
    return grid


def speed_minima(curve: FlatCurve) -> FloatArray:
    """Normalised times of the local minima of the speed inside (0, 1), ascending.

    They are the sign changes from - to + of :math:`g = Z' \\cdot Z''` (half of
    d|Z'|^2/dtau, a polynomial of degree 2n - 3) on SPEED_GRID points, bisected to machine
    precision on its power forms about the two ends. Two minima closer than the grid's step
    may merge; the doubled rule of :func:`effort_and_gap` then disagrees, and says so.
    """
    points = curve.bezier_points()
    if points.shape[0] < 3:
        return np.zeros(0)
    q = bezier.derivative_points(points)
    r = bezier.derivative_points(q)
    g = bezier.product(q[:, 0], r[:, 0]) + bezier.product(q[:, 1], r[:, 1])
    # Power forms about each end, each used on its half, where it is accurate: g(tau) about
    # tau = 0, and g(1 - u) (the coefficients reversed) about tau = 1, where a rest end's
    # rounding would otherwise make spurious sign changes.
    to_power = bezier.power_matrix(g.size - 1)
    near_start, near_goal = to_power @ g, to_power @ g[::-1]
    polyval = np.polynomial.polynomial.polyval

    def slope(tau: FloatArray) -> FloatArray:
        out = np.empty(tau.size)
        first = tau <= 0.5
        out[first] = polyval(tau[first], near_start)
        out[~first] = polyval(1.0 - tau[~first], near_goal)
        return out

    grid = _dense_grid(SPEED_GRID)
    values = bezier.basis_matrix(g.size - 1, grid) @ g  # the grid's basis is cached
    # A rest goal ends the curve with g = 0 exactly: that is the end, not a minimum inside.
    index = np.nonzero((values[:-1] < 0.0) & (values[1:] >= 0.0))[0]
    if values[-1] == 0.0:
        index = index[index < grid.size - 2]
    if index.size == 0:
        return np.zeros(0)
    lo, hi = grid[index].copy(), grid[index + 1].copy()
    roots = _bracketed_roots(lo, hi, near_start, near_goal)
    missing = np.isnan(roots)
    if np.any(missing):  # no eigenvalue root in its bracket (rounding): bisect there
        a, b = lo[missing], hi[missing]
        for _ in range(BISECTIONS):  # from the grid's step down to rounding
            mid = 0.5 * (a + b)
            falling = slope(mid) < 0.0
            a, b = np.where(falling, mid, a), np.where(falling, b, mid)
        roots[missing] = 0.5 * (a + b)
    return roots[(roots > 1e-12) & (roots < 1.0 - 1e-12)]


def _bracketed_roots(
    lo: FloatArray, hi: FloatArray, near_start: FloatArray, near_goal: FloatArray
) -> FloatArray:
    """A real root of g in each bracket [lo, hi] from the eigenvalues of its power forms
    (about tau = 0 for brackets in the first half, about 1 for the second), polished by
    Newton steps on that form; NaN where none falls within a step of the bracket."""
    out = np.full(lo.size, np.nan)
    step = float(np.max(hi - lo))
    poly = np.polynomial.polynomial
    for power, first in ((near_start, True), (near_goal, False)):
        which = np.flatnonzero((lo <= 0.5) == first)
        if which.size == 0:
            continue
        candidates = poly.polyroots(power)
        tiny = np.abs(candidates.imag) <= 1e-6 * np.maximum(1.0, np.abs(candidates))
        local = candidates.real[tiny]  # in tau about the start, in 1 - tau about the goal
        target = local if first else 1.0 - local
        slope = poly.polyder(power)
        for k in which:
            near = local[(target >= lo[k] - step) & (target <= hi[k] + step)]
            if near.size == 0:
                continue
            u = float(near[0])
            for _ in range(NEWTON_POLISH):
                derivative = float(poly.polyval(u, slope))
                if derivative == 0.0:
                    break
                u -= float(poly.polyval(u, power)) / derivative
            root = u if first else 1.0 - u
            if lo[k] - step <= root <= hi[k] + step:
                out[k] = root
    return out


def _effort_on(hodograph: PiecewiseHodograph, omega_weight: float, halves: int) -> float:
    """The effort on ``halves`` / 2 of the accurate rule's intervals (1: the base, 2: the
    rule reported)."""
    breaks = hodograph.breaks
    pieces = breaks.size - 1
    intervals = halves * max(ACCURATE_MIN_INTERVALS // 2, -(-ACCURATE_INTERVALS // (2 * pieces)))
    rule = (intervals, ACCURATE_ORDER, ACCURATE_GRADING, ACCURATE_END_DECADES)
    _, weights = quadrature.piecewise_rule(breaks, *rule)
    v, omega = hodograph.speed_and_turn_rate(quadrature.gauss_rule(*rule)[0])
    return float(hodograph.final_time * np.dot(weights, v * v + omega_weight * omega * omega))


def effort_and_gap(
    curve: FlatCurve, omega_weight: float, minima: FloatArray | None = None
) -> tuple[float, float]:
    r""":math:`\int_0^T (v^2 + w_\omega \omega^2) dt` and its relative error estimate.

    The rule does not depend on any solver option. Its breakpoints are both ends and every
    speed minimum (:func:`speed_minima`): where the curve nearly stops, the heading swings in
    a layer of width about v_min / |dv|, and the omega^2 there can dominate the cost (the
    planning notes). Each piece gets graded Gauss intervals whose end intervals are split
    geometrically down to about 1e-14 of the piece, so such a layer gets nodes at its own
    scale. The result is the rule of twice the intervals; the gap is its relative
    difference from the base rule.
    """
    minima = speed_minima(curve) if minima is None else minima
    hodograph = PiecewiseHodograph.of(curve, np.concatenate([[0.0], minima, [1.0]]))
    base = _effort_on(hodograph, omega_weight, 1)
    refined = _effort_on(hodograph, omega_weight, 2)
    scale = max(abs(refined), abs(base))
    gap = abs(refined - base) / scale if scale > 0.0 else 0.0
    return refined, float(gap) if math.isfinite(gap) else math.inf


def accurate_effort(curve: FlatCurve, omega_weight: float) -> float:
    """The effort of :func:`effort_and_gap`, without its error estimate."""
    return effort_and_gap(curve, omega_weight)[0]


def stop_turn(curve: FlatCurve, minima: FloatArray | None = None) -> float:
    """The largest heading turn across a near-stop inside the curve, rad (0 if none).

    A near-stop is a speed minimum below NEAR_STOP of the peak speed: a forward drive that
    slows almost to rest and swings round there is a turn in place in disguise, which no
    grid of fixed step sees when the layer is thinner than the step.
    """
    minima = speed_minima(curve) if minima is None else minima
    if minima.size == 0:
        return 0.0
    hodograph = bezier.derivative_points(curve.bezier_points())
    values = bezier.evaluate(hodograph, minima, 1)
    speed = np.linalg.norm(values[0], axis=1)
    # The hodograph's control points bound the peak speed from above (convex hull): minima
    # clear of NEAR_STOP of that bound need no dense look for the peak itself.
    if speed.min() >= NEAR_STOP * float(np.linalg.norm(hodograph, axis=1).max()):
        return 0.0
    peak = float(np.abs(bezier.evaluate(hodograph, _dense_grid(SPEED_GRID))[0]).max())
    bend = np.maximum(np.linalg.norm(values[1], axis=1), 1e-300)
    near = speed < NEAR_STOP * peak
    if not near.any():
        return 0.0
    width = np.clip(STOP_LAYER * speed[near] / bend[near], 1e-9, None)
    before = bezier.evaluate(hodograph, np.clip(minima[near] - width, 0.0, 1.0))[0]
    after = bezier.evaluate(hodograph, np.clip(minima[near] + width, 0.0, 1.0))[0]
    turn = wrap_angle(np.arctan2(after[:, 1], after[:, 0]) - np.arctan2(before[:, 1], before[:, 0]))
    return float(np.abs(turn).max())


def assess(problem: Problem, curve: FlatCurve) -> Assessment:
    """Measure cost, clearance, limits and end conditions of a curve for a problem."""
    minima = speed_minima(curve)  # shared by the cost's breakpoints and the stop check
    effort, gap = effort_and_gap(curve, problem.weights.omega, minima)
    traj = sample_normalised(curve, _dense_grid(max(DENSE_POINTS, problem.samples)))
    violations: list[Violation] = []
    _judge_effort(gap, stop_turn(curve, minima), violations)
    clearances = _disc_clearances(problem, curve, traj, violations)
    reversal = _unexplained_turn(traj.theta, traj.omega, curve.final_time)
    peaks = _peaks(problem.limits, Phases.of(curve))
    return _assessment(problem, effort, traj, clearances, reversal, peaks, violations)


def _judge_effort(gap: float, turn: float, violations: list[Violation]) -> None:
    """Add ``cost_accuracy`` if the cost's two rules disagree beyond COST_TOLERANCE, and
    ``forward_motion`` if the curve swings round at a near-stop (:func:`stop_turn`)."""
    if gap > COST_TOLERANCE:
        violations.append(Violation("cost_accuracy", gap))
    if turn > 0.5 * math.pi:
        violations.append(Violation("forward_motion", turn))


def _peaks(limits: Limits, phases: Phases) -> dict[str, float]:
    return certified_peaks(limits, phases) if any(limits.active()) else {}


def _assessment(
    problem: Problem,
    effort: float,
    traj: UnicycleTrajectory,
    clearances: tuple[float | None, float | None, FloatArray],
    reversal: float,
    peaks: dict[str, float],
    violations: list[Violation],
) -> Assessment:
    """The assessment of a plan sampled as ``traj`` whose discs are judged already: its end
    errors, its reversal (rad, the largest unexplained turn) and its limits on top."""
    min_sampled, certified, per_disc = clearances
    position, heading, speed = _boundary_errors(problem, traj, violations)
    if reversal > REVERSAL_TOLERANCE:
        violations.append(Violation("forward_motion", reversal))
    ratios = _limit_ratios(problem.limits, traj, peaks, violations)
    return Assessment(
        effort=float(effort),
        min_sampled=min_sampled,
        certified_lower_bound=certified,
        per_disc_certified=per_disc,
        boundary_position=position,
        boundary_heading=heading,
        boundary_speed=speed,
        limit_ratios=ratios,
        violations=tuple(violations),
        limit_margins={
            name: {
                "bound": float(getattr(problem.limits, name)),
                "certified_peak": peak,
                "margin": float(getattr(problem.limits, name)) - peak,
            }
            for name, peak in peaks.items()
            if math.isfinite(peak)
        },
    )


def _disc_clearances(
    problem: Problem, curve: FlatCurve, traj: UnicycleTrajectory, violations: list[Violation]
) -> tuple[float | None, float | None, FloatArray]:
    """Sampled and certified clearance (None without discs) and each disc's certified one,
    m; a disc the curve may touch is added to ``violations``."""
    min_sampled = certified = None
    per_disc = np.zeros(0)
    if problem.obstacles:
        centres = [(d.x, d.y) for d in problem.obstacles]
        radii = problem.inflated_radii
        min_sampled = clearance.least_sampled_clearance(traj.x, traj.y, centres, radii)
        # Discs proven clear of the sampled minimum (plus 1 cm) need no tighter bound.
        per_disc = clearance.certified_clearance(
            curve.bezier_points(),
            centres,
            radii,
            CLEARANCE_TOLERANCE,
            enough=max(min_sampled, 0.0) + 0.01,
        )
        certified = float(per_disc.min())
        for i, value in enumerate(per_disc):
            if value < 0.0:
                violations.append(Violation(f"obstacles.{i}", float(-value)))
    return min_sampled, certified, per_disc


def _boundary_errors(
    problem: Problem, traj: UnicycleTrajectory, violations: list[Violation]
) -> tuple[float, float, float]:
    """The larger end error of position (m), heading (rad) and speed (m/s); an end condition
    missed beyond tolerance is added to ``violations``."""
    s, g = problem.start, problem.goal
    position = max(
        math.hypot(traj.x[0] - s.x, traj.y[0] - s.y), math.hypot(traj.x[-1] - g.x, traj.y[-1] - g.y)
    )
    heading_start = abs(float(wrap_angle(traj.theta[0] - s.theta)))
    heading_goal = abs(float(wrap_angle(traj.theta[-1] - g.theta)))
    speed_start = abs(traj.v[0] - s.v)
    speed_goal = abs(traj.v[-1] - g.v)
    for name, value, tol in (
        ("start", math.hypot(traj.x[0] - s.x, traj.y[0] - s.y), BOUNDARY_TOLERANCE),
        ("goal", math.hypot(traj.x[-1] - g.x, traj.y[-1] - g.y), BOUNDARY_TOLERANCE),
        ("start.theta", heading_start, BOUNDARY_TOLERANCE),
        ("goal.theta", heading_goal, BOUNDARY_TOLERANCE),
        ("start.v", speed_start, BOUNDARY_TOLERANCE),
        ("goal.v", speed_goal, BOUNDARY_TOLERANCE),
    ):
        if value > tol:
            violations.append(Violation(name, float(value)))
    return (
        float(position),
        max(heading_start, heading_goal),
        float(max(speed_start, speed_goal)),
    )


def _limit_ratios(
    lim: Limits, traj: UnicycleTrajectory, peaks: dict[str, float], violations: list[Violation]
) -> dict[str, float]:
    """Proven peak (``peaks``, :func:`planner.limits.certified_peaks`) over bound of each
    limit set; a limit not proven within tolerance is added to ``violations``, by how much
    its proven peak exceeds it (where no finite peak could be proven, by its sampled peak
    on ``traj``)."""
    ratios: dict[str, float] = {}
    checks: list[tuple[str, float | None, FloatArray]] = [
        ("v_max", lim.v_max, traj.v),
        ("omega_max", lim.omega_max, np.abs(traj.omega)),
        ("a_max", lim.a_max, np.abs(traj.accel)),
    ]
    if lim.wheel_speed_max is not None and lim.track_width is not None:
        rim = np.maximum(
            np.abs(traj.v + traj.omega * lim.track_width / 2),
            np.abs(traj.v - traj.omega * lim.track_width / 2),
        )
        checks.append(("wheel_speed_max", lim.wheel_speed_max, rim))
    for name, bound, values in checks:
        if bound is None:
            continue
        peak = peaks.get(name, math.inf)
        ratios[name] = peak / bound
        if peak > bound * (1 + LIMIT_TOLERANCE):
            excess = peak - bound if math.isfinite(peak) else float(values.max()) - bound
            violations.append(Violation(f"limits.{name}", max(excess, 0.0)))
    return ratios


def _unexplained_turn(theta: FloatArray, omega: FloatArray, final_time: float) -> float:
    """Largest heading change between grid neighbours that omega does not account for, rad.

    Where the flat outputs stop and reverse (a cusp), the heading jumps by pi while the flat
    omega stays finite (zero on a straight line): a turn in place, which a forward plan must
    not hide. Smooth motion leaves only the trapezoid rule's small error here.
    """
    step = final_time / (theta.size - 1)
    turned = wrap_angle(np.diff(theta))
    integrated = 0.5 * step * (omega[1:] + omega[:-1])
    return float(np.max(np.abs(wrap_angle(turned - integrated)), initial=0.0))


@dataclass(frozen=True)
class InfeasibleReason:
    """Why no safe plan was returned, beyond the violations of the best attempt.

    Attributes
    ----------
    code : str
        ``no_route`` (the discs wall in an end), ``end_speed`` (an end's speed cannot be
        met under the limits), ``moving_ends`` (no safe plan found for an end that moves),
        ``route_time`` (the route driven within the limits takes longer than allowed),
        ``route_unproven`` (a route exists, but the plan along it was not proven safe),
        ``closed_form`` (a ``cubic`` or ``seed`` baseline, which does not look at discs,
        limits or end headings, breaks one).
    message : str
        The same for people, with the numbers (SI units).
    proven : bool
        Whether no plan can exist (``no_route``, ``end_speed``, a ``route_time`` beyond the
        straight line at the speed limit), not only that none was found.
    obstacles : tuple of int
        The discs concerned (for ``no_route``: the wall).
    """

    code: str
    message: str
    proven: bool
    obstacles: tuple[int, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "code": self.code,
            "message": self.message,
            "proven": self.proven,
            "obstacles": list(self.obstacles),
        }


@dataclass(frozen=True)
class SolverStats:
    """What the numerical solver did.

    Attributes
    ----------
    iterations : int
        Solver iterations (Ipopt, Newton or interior point), summed over every solve the plan
        took.
    wall_time_ms : float
        Wall time of the whole planning call, ms.
    return_status : str
        Ipopt's status of the solve that produced the plan, ``Newton_Converged`` when it was
        the Newton fast path of a problem without constraints (:mod:`planner.newton`), or
        ``Interior_Point_Converged`` when it was the interior-point fast path of one curve
        whose constraints are discs, limits and bounds (:mod:`planner.interior`).
    solves : int
        NLP solves made (margin refinements and alternative guesses included).
    objective : float
        The solver's own objective value, for comparison with the accurate ``cost.total``.
    """

    iterations: int
    wall_time_ms: float
    return_status: str
    solves: int = 1
    objective: float | None = None
    build_time_ms: float = 0.0


@dataclass
class Plan:
    """A planned trajectory, shaped like the contract's Plan JSON (:meth:`to_dict`).

    Attributes
    ----------
    method : str
    status : {"optimal", "feasible", "infeasible", "timeout", "failed"}
    curve : BezierCurve, MonomialCurve or None
        The exact flat outputs of a plan of one piece (``curve.final_time`` is T_f in s);
        None for a plan of several pieces or with turns in place.
    cost_effort : float
        :math:`\\int (v^2 + w_\\omega \\omega^2) dt`, m^2/s (with omega in rad/s).
    cost_time : float
        :math:`w_T T_f`.
    times : ndarray, shape (samples,)
        Instants of the sampled trajectory, s.
    assessment : Assessment
    solver : SolverStats or None
    options : dict
        Options that shaped the plan, for reproduction.
    phases : Phases
        The plan as phases (:mod:`planner.phases`): one drive piece, ``curve``, for a plan of
        one piece.
    infeasible_reason : InfeasibleReason or None
        Why no safe plan was returned (:mod:`planner.fallback`), where it is known.
    """

    method: str
    status: Status
    curve: BezierCurve | MonomialCurve | None
    cost_effort: float
    cost_time: float
    times: FloatArray
    assessment: Assessment
    solver: SolverStats | None
    options: dict[str, Any] = field(default_factory=dict)
    warm: Any = field(default=None, repr=False, compare=False)
    phases: Phases = field(default=None)  # type: ignore[assignment]  # set from curve
    infeasible_reason: InfeasibleReason | None = None

    def __post_init__(self) -> None:
        if self.phases is None:
            if self.curve is None:
                raise ValueError("a plan needs a curve or its phases")
            self.phases = Phases.of(self.curve)

    @property
    def final_time(self) -> float:
        return float(self.phases.final_time)

    @property
    def cost(self) -> float:
        """Total cost, effort plus time term."""
        return self.cost_effort + self.cost_time

    @property
    def violations(self) -> tuple[Violation, ...]:
        return self.assessment.violations

    def trajectory(self) -> dict[str, FloatArray]:
        """The sampled trajectory: t (s), x, y (m), theta (rad), v (m/s), omega (rad/s)."""
        traj = self.phases.sample(self.times)
        return {
            "t": self.times,
            "x": traj.x,
            "y": traj.y,
            "theta": traj.theta,
            "v": traj.v,
            "omega": traj.omega,
        }

    def to_dict(self) -> dict[str, Any]:
        """The contract's Plan JSON (plain Python types, finite numbers)."""
        from planner import __version__

        a = self.assessment
        return {
            "method": self.method,
            "status": self.status,
            "final_time": self.final_time,
            "cost": {"total": self.cost, "effort": self.cost_effort, "time": self.cost_time},
            "trajectory": {
                k: np.asarray(v, dtype=float).tolist() for k, v in self.trajectory().items()
            },
            "flat_outputs": None if self.curve is None else self.curve.to_dict(),
            "phases": self.phases.to_dicts(),
            "clearance": None
            if a.certified_lower_bound is None
            else {
                "min_sampled": a.min_sampled,
                "certified_lower_bound": a.certified_lower_bound,
            },
            "boundary_error": {
                "position": a.boundary_position,
                "heading": a.boundary_heading,
                "speed": a.boundary_speed,
            },
            "violations": [
                {"constraint": v.constraint, "amount": v.amount, "unit": v.unit}
                for v in a.violations
            ],
            "limit_margins": a.limit_margins,
            "infeasible_reason": None
            if self.infeasible_reason is None
            else self.infeasible_reason.to_dict(),
            "solver": None
            if self.solver is None
            else {
                "iterations": self.solver.iterations,
                "wall_time_ms": self.solver.wall_time_ms,
                "return_status": self.solver.return_status,
                "solves": self.solver.solves,
                "objective": self.solver.objective,
                "build_time_ms": self.solver.build_time_ms,
            },
            "planner": {"version": __version__, "options": dict(self.options)},
        }


def closed_form_status(assessment: Assessment) -> Status:
    """Status of a plan no solver produced: feasible if every constraint holds."""
    return "infeasible" if assessment.violations else "feasible"


def make_plan(
    problem: Problem,
    method: str,
    curve: BezierCurve | MonomialCurve,
    status: Status | None,
    solver: SolverStats | None,
    options: dict[str, Any],
    assessment: Assessment | None = None,
    warm: Any = None,
) -> Plan:
    """Assemble a Plan; ``status=None`` means "decide from the assessment alone"."""
    a = assessment if assessment is not None else assess(problem, curve)
    final_status: Status = closed_form_status(a) if status is None else status
    times = np.linspace(0.0, curve.final_time, problem.samples)
    return Plan(
        method=method,
        status=final_status,
        curve=curve,
        cost_effort=a.effort,
        cost_time=problem.weights.time * curve.final_time,
        times=times,
        assessment=a,
        solver=solver,
        options=options,
        warm=warm,
    )


#: Statuses from best to worst, for choosing between plans (then by cost).
STATUS_RANK: dict[str, int] = {
    "optimal": 0,
    "feasible": 1,
    "timeout": 2,
    "infeasible": 3,
    "failed": 4,
}


def plan_rank(plan: Plan) -> tuple[int, float]:
    """A plan's place among others: safer first (:data:`STATUS_RANK`), then cheaper."""
    return STATUS_RANK[plan.status], plan.cost


def better_plan(first: Plan | None, second: Plan | None) -> Plan | None:
    """The better of two plans by :func:`plan_rank`; the first where they tie, the other
    where one is None."""
    if first is None or second is None:
        return second if first is None else first
    return second if plan_rank(second) < plan_rank(first) else first


#: The solver's objective must match the accurate cost of its curve to this relative gap;
#: beyond it the quadrature was fooled (a near-stop), and the plan is not ``optimal``.
OBJECTIVE_GAP = 1e-4


def objective_fooled(objective: float | None, accurate: float) -> bool:
    """Whether a solver's ``objective`` is not the ``accurate`` cost of its curve
    (:data:`OBJECTIVE_GAP`); False where the solver gave none."""
    if objective is None:
        return False
    return abs(objective - accurate) > OBJECTIVE_GAP * max(abs(accurate), 1e-9)


#: Ipopt statuses that mean the solver broke down rather than stopped.
BREAKDOWNS = frozenset(
    {
        "Invalid_Number_Detected",
        "Error_In_Step_Computation",
        "Internal_Error",
        "Insufficient_Memory",
        "Invalid_Problem_Definition",
        "Invalid_Option",
        "Unrecoverable_Exception",
        "NonIpopt_Exception_Thrown",
        "Not_Enough_Degrees_Of_Freedom",
    }
)
TIMEOUTS = frozenset({"Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded"})
#: ``return_status`` of a plan whose last solve was the Newton fast path (:mod:`planner.newton`).
NEWTON_CONVERGED = "Newton_Converged"
#: ``return_status`` of a plan whose last solve was the interior-point fast path
#: (:mod:`planner.interior`).
INTERIOR_CONVERGED = "Interior_Point_Converged"
#: Statuses of a solve that converged to a local optimum: Ipopt's, and the fast paths'
#: (Newton for problems without constraints, interior point for discs and limits).
CONVERGED = frozenset({"Solve_Succeeded", NEWTON_CONVERGED, INTERIOR_CONVERGED})


def solver_status(return_status: str, success: bool, assessment: Assessment) -> Status:
    """Status of a solver's plan, from Ipopt's word and the independent assessment.

    ``optimal`` needs both a converged solver and every constraint proven on the final curve;
    ``feasible`` is every constraint proven without a certificate of optimality.
    """
    if return_status in TIMEOUTS:
        return "timeout"
    if return_status in BREAKDOWNS:
        return "failed"
    if assessment.violations:
        return "infeasible"
    return "optimal" if success and return_status in CONVERGED else "feasible"


def plan_of_phases(
    problem: Problem,
    method: str,
    phases: Phases,
    status: Status | None,
    solver: SolverStats | None,
    options: dict[str, Any],
) -> Plan:
    """Assemble a Plan of several phases; ``status=None`` decides from the assessment."""
    a = assess_phases(problem, phases)
    final_status: Status = closed_form_status(a) if status is None else status
    return Plan(
        method=method,
        status=final_status,
        curve=phases.single_curve,
        cost_effort=a.effort,
        cost_time=problem.weights.time * phases.final_time,
        times=np.linspace(0.0, phases.final_time, problem.samples),
        assessment=a,
        solver=solver,
        options=options,
        phases=phases,
    )


def assess_phases(problem: Problem, phases: Phases) -> Assessment:
    """:func:`assess` for a plan of phases: each drive piece's cost, clearance proof and
    reversal check as for one curve, each turn's cost exact, limits and clearance sampled
    densely on every phase, the end conditions at the plan's two ends."""
    curve = phases.single_curve
    if curve is not None:
        return assess(problem, curve)
    # Each drive's speed minima serve its cost's breakpoints and its stop check.
    minima = [speed_minima(d.curve) for d in phases.drives]
    judged = [
        effort_and_gap(d.curve, problem.weights.omega, m)
        for d, m in zip(phases.drives, minima, strict=True)
    ]
    effort = sum(e for e, _ in judged)
    effort += problem.weights.omega * sum(turn.turn_integral() for turn in phases.turns)
    points = max(DENSE_POINTS, problem.samples)
    # One tau grid for every phase: its bases are computed once (cached), not per phase.
    samples = [p.sample_normalised(_dense_grid(points)) for p in phases.items]
    traj = UnicycleTrajectory(
        **{
            f.name: np.concatenate([getattr(s, f.name) for s in samples])
            for f in dataclasses.fields(UnicycleTrajectory)
        }
    )
    violations: list[Violation] = []
    _judge_effort(
        max((g for _, g in judged), default=0.0),
        max(
            (stop_turn(d.curve, m) for d, m in zip(phases.drives, minima, strict=True)),
            default=0.0,
        ),
        violations,
    )
    clearances = _phase_clearances(problem, phases, traj, violations)
    reversal = (
        max(
            _unexplained_turn(s.theta, s.omega, p.duration)
            for p, s in zip(phases.items, samples, strict=True)
            if isinstance(p, Drive)
        )
        if phases.drives
        else 0.0
    )
    peaks = _peaks(problem.limits, phases)
    return _assessment(problem, effort, traj, clearances, reversal, peaks, violations)


def _phase_clearances(
    problem: Problem, phases: Phases, traj: UnicycleTrajectory, violations: list[Violation]
) -> tuple[float | None, float | None, FloatArray]:
    """:func:`_disc_clearances` over every phase: a drive piece's proof as for one curve,
    a turn's clearance exact (the robot stands still)."""
    if not problem.obstacles:
        return None, None, np.zeros(0)
    centres = problem.disc_centres
    radii = np.asarray(problem.inflated_radii, dtype=float)
    min_sampled = clearance.least_sampled_clearance(traj.x, traj.y, centres, radii)
    per_disc = np.full(radii.size, np.inf)
    for phase in phases.items:
        if isinstance(phase, Turn):
            gap = np.hypot(phase.x - centres[:, 0], phase.y - centres[:, 1]) - radii
        else:
            gap = clearance.certified_clearance(
                phase.curve.bezier_points(),
                centres,
                radii,
                CLEARANCE_TOLERANCE,
                enough=max(min_sampled, 0.0) + 0.01,
            )
        per_disc = np.minimum(per_disc, gap)
    for i, value in enumerate(per_disc):
        if value < 0.0:
            violations.append(Violation(f"obstacles.{i}", float(-value)))
    return min_sampled, float(per_disc.min()), per_disc
