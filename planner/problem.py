"""The planning problem: poses, discs, weights, limits, and their validation.

The dataclasses mirror the contract's Problem JSON (``../shared/CONTRACT.md``); all
quantities are SI (m, s, rad). :meth:`Problem.from_dict` is the one way in from untrusted data
and raises :class:`planner.InvalidProblem` naming each bad field.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner import schema
from planner.errors import FieldError, raise_if_any
from planner.schema import (
    LIMITS,
    PLANNER_OPTIONS,
    POSE,
    PROBLEM,
    WEIGHTS,
    Method,
    RideLimits,
    Turns,
)

#: Start and goal closer than this (m) count as the same position.
SAME_POSITION = 1e-9
#: Start and goal headings closer than this (rad, modulo 2 pi) count as the same.
SAME_HEADING = 1e-9


@dataclass(frozen=True)
class Pose:
    """A pose with forward speed.

    Attributes
    ----------
    x, y : float
        Position, m.
    theta : float
        Heading, rad.
    v : float
        Forward speed along the heading, m/s, >= 0; 0 means rest.
    """

    x: float
    y: float
    theta: float = POSE["theta"].default
    v: float = POSE["v"].default


@dataclass(frozen=True)
class Disc:
    """A circular obstacle: centre (x, y) in m and radius in m (> 0)."""

    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class Weights:
    """Cost weights: ``integral (v^2 + omega * omega_rate^2) dt + time * T_f``.

    Attributes
    ----------
    omega : float
        Weight on omega^2, (m/rad)^2, >= 0. The seed's 0.1 by default.
    time : float
        Weight on the final time, m^2/s^2, >= 0. Without it a free final time has no optimum
        (the effort decays like 1/T_f).
    """

    omega: float = WEIGHTS["omega"].default
    time: float = WEIGHTS["time"].default


@dataclass(frozen=True)
class Limits:
    """Optional bounds; ``None`` means no limit.

    Attributes
    ----------
    v_max : float or None
        Bound on v, m/s.
    omega_max : float or None
        Bound on |omega|, rad/s.
    a_max : float or None
        Bound on |dv/dt|, m/s^2.
    wheel_speed_max : float or None
        Bound on both wheel rim speeds |v +- omega b / 2|, m/s; needs ``track_width``.
    track_width : float or None
        Distance b between the wheels, m.
    """

    v_max: float | None = LIMITS["v_max"].default
    omega_max: float | None = LIMITS["omega_max"].default
    a_max: float | None = LIMITS["a_max"].default
    wheel_speed_max: float | None = LIMITS["wheel_speed_max"].default
    track_width: float | None = LIMITS["track_width"].default

    def active(self) -> tuple[bool, bool, bool, bool]:
        """Which of (v, omega, acceleration, wheel speed) are bounded."""
        return (
            self.v_max is not None,
            self.omega_max is not None,
            self.a_max is not None,
            self.wheel_speed_max is not None,
        )


@dataclass(frozen=True)
class PlannerOptions:
    """Numerical options of the optimal planner (added to the contract, all optional).

    Attributes
    ----------
    degree : int
        Bezier degree of each flat output.
    constraint_samples : int
        Evenly spaced instants where the NLP enforces limits (and a speed floor if needed).
    disc_samples : int
        Instants per disc where the NLP enforces clearance, placed where the curve passes the
        disc; clearance between them is certified afterwards and the NLP re-solved with a
        margin (or moved samples) where needed.
    quadrature_intervals : int
        Gauss intervals of the cost integral inside the NLP.
    max_attempts : int
        Solves allowed, counting margin refinements and alternative initial guesses.
    max_wall_time : float or None
        The caller's deadline of one plan, s, or None (the default) for none. The budget
        is counted in solves (``max_attempts``) and iterations (each solver's cap), so the
        same problem and options give the same plan on any machine and under any load; a
        deadline only cuts that search short: no new solve starts after it, and a plan cut
        this way has status ``timeout`` (a solve already under way runs to its iteration
        cap). Building a solver (the first plan of a shape in a process) does not count
        against it, so a plan does not depend on the cache.
    turns : {"at_rest", "none"}
        ``"at_rest"``: the plan may turn in place at a start or goal at rest where that
        makes it cheaper (:mod:`planner.turns`); ``"none"``: one drive from end to end.
    ride_limits : {"pieces", "none"}
        ``"pieces"``: where the plan's drive is one curve that touches a speed, turn-rate
        or wheel bound, it is planned again as pieces that ride the bound, and kept where
        cheaper (:func:`planner.pieces.along_curve`; about 1% cheaper at the median of the
        benchmark's limit scenes, at several times the time); ``"none"``: the one curve.
    """

    degree: int = PLANNER_OPTIONS["degree"].default
    constraint_samples: int = PLANNER_OPTIONS["constraint_samples"].default
    disc_samples: int = PLANNER_OPTIONS["disc_samples"].default
    quadrature_intervals: int = PLANNER_OPTIONS["quadrature_intervals"].default
    max_attempts: int = PLANNER_OPTIONS["max_attempts"].default
    max_wall_time: float | None = PLANNER_OPTIONS["max_wall_time"].default
    turns: Turns = PLANNER_OPTIONS["turns"].default  # type: ignore[assignment]
    ride_limits: RideLimits = PLANNER_OPTIONS["ride_limits"].default  # type: ignore[assignment]


@dataclass(frozen=True)
class Problem:
    """A point-to-point planning problem for a unicycle.

    Attributes
    ----------
    start, goal : Pose
    obstacles : tuple of Disc
    robot_radius : float
        Added to every disc radius, m, >= 0.
    method : {"optimal", "cubic", "seed"}
    weights : Weights
    final_time : float or None
        Fixed T_f in s, or None for free within ``final_time_bounds``.
    final_time_bounds : (float, float)
        Bounds on a free T_f, s.
    limits : Limits
    samples : int
        Points in the returned trajectory, both ends included.
    options : PlannerOptions
    """

    start: Pose
    goal: Pose
    obstacles: tuple[Disc, ...] = ()
    robot_radius: float = PROBLEM["robot_radius"].default
    method: Method = PROBLEM["method"].default
    weights: Weights = field(default_factory=Weights)
    final_time: float | None = PROBLEM["final_time"].default
    final_time_bounds: tuple[float, float] = PROBLEM["final_time_bounds"].default
    limits: Limits = field(default_factory=Limits)
    samples: int = PROBLEM["samples"].default
    options: PlannerOptions = field(default_factory=PlannerOptions)

    def __post_init__(self) -> None:
        # Built in Python: its numbers are read against the same table as the wire's.
        _, errors = schema.read(PROBLEM, self.to_dict())
        raise_if_any(_with_checks_across_fields(self, errors))

    @property
    def time_window(self) -> tuple[float, float]:
        """(shortest, longest) final time a plan may take, s: ``final_time`` twice where it
        is fixed, else ``final_time_bounds``."""
        if self.final_time is not None:
            return self.final_time, self.final_time
        return self.final_time_bounds

    @property
    def disc_centres(self) -> NDArray[np.float64]:
        """Disc centres, shape (M, 2), m."""
        return np.array([(d.x, d.y) for d in self.obstacles], dtype=float).reshape(-1, 2)

    @property
    def inflated_radii(self) -> list[float]:
        """Disc radii plus the robot radius, m."""
        return [d.radius + self.robot_radius for d in self.obstacles]

    @classmethod
    def from_dict(cls, data: Any) -> Problem:
        """Build and validate a problem from the contract's JSON object.

        Raises
        ------
        InvalidProblem
            Naming every bad field (``start.x``, ``obstacles.2.radius``, ...).
        """
        values, errors = schema.read(PROBLEM, data)
        problem = schema.without_checks(cls, _fields_of(values))
        raise_if_any(_with_checks_across_fields(problem, errors))
        return problem

    @classmethod
    def from_valid_fields(cls, **fields: Any) -> Problem:
        """Build from dataclass fields whose every number already meets ``planner.schema``.

        For a caller that has checked the numbers against the same tables (the service's
        pydantic models do): only what the tables cannot say is checked here, the relations
        between fields and the geometry.

        Raises
        ------
        InvalidProblem
            Naming every field in conflict (``goal``, ``final_time_bounds``, ...).
        """
        problem = schema.without_checks(cls, fields)
        raise_if_any(_with_checks_across_fields(problem, []))
        return problem

    def to_dict(self) -> dict[str, Any]:
        """The contract's Problem JSON."""
        out = asdict(self)
        out["obstacles"] = [asdict(d) for d in self.obstacles]
        out["final_time_bounds"] = list(self.final_time_bounds)
        return out


# --- what a table cannot say --------------------------------------------------------------


def _fields_of(values: dict[str, Any]) -> dict[str, Any]:
    """The dataclass fields of a problem read by :func:`planner.schema.read`."""
    return {
        "start": Pose(**values["start"]),
        "goal": Pose(**values["goal"]),
        "obstacles": tuple(Disc(**d) for d in values["obstacles"]),
        "robot_radius": values["robot_radius"],
        "method": values["method"],
        "weights": Weights(**values["weights"]),
        "final_time": values["final_time"],
        "final_time_bounds": values["final_time_bounds"],
        "limits": Limits(**values["limits"]),
        "samples": values["samples"],
        "options": PlannerOptions(**values["options"]),
    }


def _with_checks_across_fields(p: Problem, errors: list[FieldError]) -> list[FieldError]:
    """``errors`` (of single fields), those between fields, and the geometry's.

    A conflict between fields is left out where one of its fields is already reported (one
    entry per field); the geometry is checked once every number is known to be sane.
    """
    named = [e.field for e in errors]
    errors = errors + [e for e in _conflicts(p) if not _overlaps(e.field, named)]
    return errors or _geometry(p)


def _overlaps(path: str, named: list[str]) -> bool:
    """Whether ``path`` is one of ``named``, inside one, or holds one."""
    return any(path == n or path.startswith(n + ".") or n.startswith(path + ".") for n in named)


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _conflicts(p: Problem) -> list[FieldError]:
    """Fields valid one by one that do not go together."""
    errors: list[FieldError] = []
    if (p.limits.wheel_speed_max is None) != (p.limits.track_width is None):
        missing = "track_width" if p.limits.track_width is None else "wheel_speed_max"
        errors.append(
            FieldError(
                f"limits.{missing}", "wheel_speed_max and track_width must be given together"
            )
        )
    lo, hi = p.final_time_bounds
    if _finite(lo) and _finite(hi) and lo > hi:
        errors.append(FieldError("final_time_bounds", f"inverted bounds: min {lo:g} > max {hi:g}"))
    if p.final_time is None and p.method == "cubic":
        errors.append(
            FieldError(
                "final_time", 'method "cubic" needs a final_time: the cubic has no free time'
            )
        )
    return errors


def same_position(p: Problem) -> bool:
    """Whether the goal stands where the start does."""
    return math.hypot(p.goal.x - p.start.x, p.goal.y - p.start.y) <= SAME_POSITION


def turns_in_place_only(p: Problem) -> bool:
    """Whether the plan is one turn in place: the goal at the start's position with another
    heading, both at rest, by the optimal method with turns allowed."""
    return (
        same_position(p)
        and p.method == "optimal"
        and p.start.v == 0.0
        and p.goal.v == 0.0
        and p.options.turns == "at_rest"
    )


def _geometry(p: Problem) -> list[FieldError]:
    """A goal at the start, and ends inside an inflated disc."""
    errors: list[FieldError] = []
    if same_position(p):
        dtheta = abs(math.remainder(p.goal.theta - p.start.theta, 2 * math.pi))
        if dtheta <= SAME_HEADING:
            errors.append(FieldError("goal", "goal is the start pose: there is nothing to plan"))
        elif not turns_in_place_only(p):
            errors.append(
                FieldError(
                    "goal",
                    "goal is at the start position with another heading: that is a turn in "
                    "place, which only the optimal method plans (both ends at rest, "
                    "options.turns at_rest); a forward flat plan cannot make it",
                )
            )
    for i, (d, radius) in enumerate(zip(p.obstacles, p.inflated_radii, strict=True)):
        for name, pose in (("start", p.start), ("goal", p.goal)):
            if math.hypot(pose.x - d.x, pose.y - d.y) <= radius:
                errors.append(
                    FieldError(
                        name,
                        f"lies inside obstacle {i} inflated by the robot radius "
                        f"(centre ({d.x:g}, {d.y:g}), radius {radius:g} m)",
                    )
                )
    return errors
