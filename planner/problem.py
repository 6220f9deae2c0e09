"""The planning problem: poses, discs, weights, limits, and their validation.

The dataclasses mirror the contract's Problem JSON (``../shared/CONTRACT.md``); all
quantities are SI (m, s, rad). :meth:`Problem.from_dict` is the one way in from untrusted data
and raises :class:`planner.InvalidProblem` naming each bad field.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from planner.errors import FieldError, InvalidProblem

Method = Literal["optimal", "cubic", "seed"]
METHODS: tuple[str, ...] = ("optimal", "cubic", "seed")

#: Bounds on sizes, so that no request can make the planner crash or hang.
MAX_OBSTACLES = 64
MAX_SAMPLES = 10_001
MIN_SAMPLES = 2
MAX_DEGREE = 20
MIN_DEGREE = 5
#: Positions (and disc radii) beyond this (m) are refused.
MAX_COORDINATE = 1e5
#: Headings beyond +-this (rad) are refused: past it, double precision loses the angle.
MAX_HEADING = 1e4
#: Speeds (m/s), weights and limits beyond these are refused.
MAX_SPEED = 1e3
MAX_WEIGHT = 1e6
MAX_LIMIT = 1e6
#: Final times (fixed or bounds) must lie in [MIN_TIME, MAX_TIME] s.
MIN_TIME = 1e-3
MAX_TIME = 3600.0
#: Start and goal closer than this (m) count as the same position.
SAME_POSITION = 1e-9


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
    theta: float = 0.0
    v: float = 0.0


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

    omega: float = 0.1
    time: float = 1.0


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

    v_max: float | None = None
    omega_max: float | None = None
    a_max: float | None = None
    wheel_speed_max: float | None = None
    track_width: float | None = None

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
    max_wall_time : float
        Time budget of one plan, s: no new solve starts after it (each solve is also capped
        by Ipopt at ``planner.optimal.IPOPT_WALL_TIME``). A plan cut short this way that
        proved nothing has status ``timeout``. Building a solver (the first plan of a shape
        in a process) does not count against it, so a plan does not depend on the cache.
    """

    degree: int = 11
    constraint_samples: int = 40
    disc_samples: int = 12
    quadrature_intervals: int = 16
    max_attempts: int = 6
    max_wall_time: float = 5.0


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
    robot_radius: float = 0.0
    method: Method = "optimal"
    weights: Weights = field(default_factory=Weights)
    final_time: float | None = None
    final_time_bounds: tuple[float, float] = (0.1, 60.0)
    limits: Limits = field(default_factory=Limits)
    samples: int = 101
    options: PlannerOptions = field(default_factory=PlannerOptions)

    def __post_init__(self) -> None:
        errors = _check(self)
        if errors:
            raise InvalidProblem(errors)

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
        return _parse(data)

    def to_dict(self) -> dict[str, Any]:
        """The contract's Problem JSON."""
        out = asdict(self)
        out["obstacles"] = [asdict(d) for d in self.obstacles]
        out["final_time_bounds"] = list(self.final_time_bounds)
        return out


# --- parsing -------------------------------------------------------------------------------


class _Reader:
    """Collects field errors while reading untrusted JSON-like data."""

    def __init__(self) -> None:
        self.errors: list[FieldError] = []

    def fail(self, path: str, message: str) -> None:
        self.errors.append(FieldError(path, message))

    def number(self, obj: dict[str, Any], key: str, path: str, default: Any = ...) -> Any:
        if key not in obj or (obj[key] is None and default is None):
            if default is ...:
                self.fail(path, "field required")
                return math.nan
            return default
        value = obj[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, "must be a number")
            return math.nan
        try:
            number = float(value)  # a huge JSON integer overflows here
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            self.fail(path, "must be a finite number")
            return math.nan
        return number

    def mapping(self, obj: Any, path: str, allowed: set[str]) -> dict[str, Any]:
        if not isinstance(obj, dict):
            self.fail(path or "body", "must be an object")
            return {}
        for key in obj:
            if key not in allowed:
                self.fail(f"{path}.{key}" if path else str(key), "unknown field")
        return obj


def _parse(data: Any) -> Problem:
    r = _Reader()
    top = r.mapping(
        data,
        "",
        {
            "start",
            "goal",
            "obstacles",
            "robot_radius",
            "method",
            "weights",
            "final_time",
            "final_time_bounds",
            "limits",
            "samples",
            "options",
            "timeout_s",
        },
    )
    poses = {}
    for name in ("start", "goal"):
        if name not in top:
            r.fail(name, "field required")
            poses[name] = Pose(math.nan, math.nan)
            continue
        obj = r.mapping(top[name], name, {"x", "y", "theta", "v"})
        poses[name] = Pose(
            r.number(obj, "x", f"{name}.x"),
            r.number(obj, "y", f"{name}.y"),
            r.number(obj, "theta", f"{name}.theta", 0.0),
            r.number(obj, "v", f"{name}.v", 0.0),
        )
    discs = []
    raw_obstacles = top.get("obstacles", [])
    if raw_obstacles is None:
        raw_obstacles = []
    if not isinstance(raw_obstacles, list):
        r.fail("obstacles", "must be a list")
        raw_obstacles = []
    for i, item in enumerate(raw_obstacles[: MAX_OBSTACLES + 1]):
        obj = r.mapping(item, f"obstacles.{i}", {"x", "y", "radius"})
        discs.append(
            Disc(
                r.number(obj, "x", f"obstacles.{i}.x"),
                r.number(obj, "y", f"obstacles.{i}.y"),
                r.number(obj, "radius", f"obstacles.{i}.radius"),
            )
        )
    method = top.get("method", "optimal")
    if method not in METHODS:
        r.fail("method", f"must be one of {', '.join(METHODS)}")
        method = "optimal"
    w = r.mapping(top.get("weights", {}) or {}, "weights", {"omega", "time"})
    weights = Weights(
        r.number(w, "omega", "weights.omega", 0.1), r.number(w, "time", "weights.time", 1.0)
    )
    lim = r.mapping(
        top.get("limits", {}) or {},
        "limits",
        {"v_max", "omega_max", "a_max", "wheel_speed_max", "track_width"},
    )
    limits = Limits(
        **{
            k: r.number(lim, k, f"limits.{k}", None)
            for k in ("v_max", "omega_max", "a_max", "wheel_speed_max", "track_width")
        }
    )
    bounds_raw = top.get("final_time_bounds", [0.1, 60.0])
    if bounds_raw is None:
        bounds_raw = [0.1, 60.0]
    if not isinstance(bounds_raw, (list, tuple)) or len(bounds_raw) != 2:
        r.fail("final_time_bounds", "must be a list of two numbers [min, max]")
        bounds = (0.1, 60.0)
    else:
        pair = {"0": bounds_raw[0], "1": bounds_raw[1]}
        bounds = (
            r.number(pair, "0", "final_time_bounds.0"),
            r.number(pair, "1", "final_time_bounds.1"),
        )
    samples = top.get("samples", 101)
    if isinstance(samples, bool) or not isinstance(samples, int):
        if isinstance(samples, float) and samples.is_integer():
            samples = int(samples)
        else:
            r.fail("samples", "must be an integer")
            samples = 101
    opts = r.mapping(
        top.get("options", {}) or {}, "options", set(PlannerOptions.__dataclass_fields__)
    )
    option_values: dict[str, Any] = {}
    for key, spec in PlannerOptions.__dataclass_fields__.items():
        if key in opts:
            value = r.number(opts, key, f"options.{key}")
            if spec.type == "int" or isinstance(spec.default, int):
                if math.isfinite(value) and not float(value).is_integer():
                    r.fail(f"options.{key}", "must be an integer")
                value = int(value) if math.isfinite(value) else spec.default
            option_values[key] = value
    timeout = top.get("timeout_s")
    if timeout is not None:
        r.number(top, "timeout_s", "timeout_s")
    robot_radius = r.number(top, "robot_radius", "robot_radius", 0.0)
    final_time = r.number(top, "final_time", "final_time", None)
    fields = dict(
        start=poses["start"],
        goal=poses["goal"],
        obstacles=tuple(discs),
        robot_radius=robot_radius,
        method=method,
        weights=weights,
        final_time=final_time,
        final_time_bounds=bounds,
        limits=limits,
        samples=samples,
        options=PlannerOptions(**option_values),
    )
    if r.errors:
        # Report the semantic errors of the fields that did parse, too: one entry per field.
        unchecked = object.__new__(Problem)
        for key, value in fields.items():
            object.__setattr__(unchecked, key, value)
        seen = {e.field for e in r.errors}

        def reported(field: str) -> bool:  # the field, or one that contains it (start.x)
            return any(field == f or field.startswith(f + ".") for f in seen)

        extra = [e for e in _check(unchecked) if not reported(e.field)]
        raise InvalidProblem(r.errors + extra)
    return Problem(**fields)


# --- semantic checks -----------------------------------------------------------------------


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check(p: Problem) -> list[FieldError]:
    errors: list[FieldError] = []

    def fail(path: str, message: str) -> None:
        errors.append(FieldError(path, message))

    def number(
        path: str, value: Any, low: float, high: float, low_open: bool = False, null: bool = False
    ) -> None:
        """A finite number in [low, high] (or (low, high] with low_open), or None if null."""
        if value is None and null:
            return
        if not _finite(value):
            fail(path, "must be a finite number" + (" or null" if null else ""))
        elif value < low or (low_open and value == low):
            fail(
                path,
                f"must be {'>' if low_open else '>='} {low:g}"
                + (" (null means no limit)" if null else ""),
            )
        elif value > high:
            fail(path, f"must be <= {high:g}")

    for name, pose in (("start", p.start), ("goal", p.goal)):
        for key in ("x", "y"):
            value = getattr(pose, key)
            if not _finite(value):
                fail(f"{name}.{key}", "must be a finite number")
            elif abs(value) > MAX_COORDINATE:
                fail(f"{name}.{key}", f"must lie within +-{MAX_COORDINATE:g} m")
        number(f"{name}.theta", pose.theta, -MAX_HEADING, MAX_HEADING)
        if _finite(pose.v) and pose.v < 0:
            fail(f"{name}.v", "must be >= 0: motion is forward only")
        else:
            number(f"{name}.v", pose.v, 0.0, MAX_SPEED)
    if len(p.obstacles) > MAX_OBSTACLES:
        fail("obstacles", f"at most {MAX_OBSTACLES} discs")
    number("robot_radius", p.robot_radius, 0.0, MAX_COORDINATE)
    for i, d in enumerate(p.obstacles[:MAX_OBSTACLES]):
        number(f"obstacles.{i}.x", d.x, -MAX_COORDINATE, MAX_COORDINATE)
        number(f"obstacles.{i}.y", d.y, -MAX_COORDINATE, MAX_COORDINATE)
        number(f"obstacles.{i}.radius", d.radius, 0.0, MAX_COORDINATE, low_open=True)
    if p.method not in METHODS:
        fail("method", f"must be one of {', '.join(METHODS)}")
    for key in ("omega", "time"):
        number(f"weights.{key}", getattr(p.weights, key), 0.0, MAX_WEIGHT)
    for key in ("v_max", "omega_max", "a_max", "wheel_speed_max", "track_width"):
        number(f"limits.{key}", getattr(p.limits, key), 0.0, MAX_LIMIT, low_open=True, null=True)
    if (p.limits.wheel_speed_max is None) != (p.limits.track_width is None):
        missing = "track_width" if p.limits.track_width is None else "wheel_speed_max"
        fail(f"limits.{missing}", "wheel_speed_max and track_width must be given together")
    lo, hi = p.final_time_bounds
    before = len(errors)
    number("final_time_bounds.0", lo, MIN_TIME, MAX_TIME)
    number("final_time_bounds.1", hi, MIN_TIME, MAX_TIME)
    if len(errors) == before and lo > hi:
        fail("final_time_bounds", f"inverted bounds: min {lo:g} > max {hi:g}")
    number("final_time", p.final_time, MIN_TIME, MAX_TIME, null=True)
    if p.final_time is None and p.method == "cubic":
        fail("final_time", 'method "cubic" needs a final_time: the cubic has no free time')
    if not (isinstance(p.samples, int) and MIN_SAMPLES <= p.samples <= MAX_SAMPLES):
        fail("samples", f"must be an integer in [{MIN_SAMPLES}, {MAX_SAMPLES}]")
    o = p.options
    if not (MIN_DEGREE <= o.degree <= MAX_DEGREE):
        fail("options.degree", f"must be in [{MIN_DEGREE}, {MAX_DEGREE}]")
    # Bounds that keep a solver build to seconds and a plan to minutes.
    for key, low, high in (
        ("constraint_samples", 4, 100),
        ("disc_samples", 4, 40),
        ("quadrature_intervals", 2, 100),
        ("max_attempts", 1, 20),
    ):
        if not (low <= getattr(o, key) <= high):
            fail(f"options.{key}", f"must be in [{low}, {high}]")
    number("options.max_wall_time", o.max_wall_time, 0.0, 600.0, low_open=True)
    if errors:
        return errors

    # Geometry, once every number is known to be sane.
    dx, dy = p.goal.x - p.start.x, p.goal.y - p.start.y
    if math.hypot(dx, dy) <= SAME_POSITION:
        dtheta = abs(math.remainder(p.goal.theta - p.start.theta, 2 * math.pi))
        if dtheta <= 1e-9:
            fail("goal", "goal is the start pose: there is nothing to plan")
        else:
            fail(
                "goal",
                "goal is at the start position with another heading: that is a turn in "
                "place, which a forward flat plan cannot make",
            )
    for i, (d, radius) in enumerate(zip(p.obstacles, p.inflated_radii, strict=False)):
        for name, pose in (("start", p.start), ("goal", p.goal)):
            if math.hypot(pose.x - d.x, pose.y - d.y) <= radius:
                fail(
                    name,
                    f"lies inside obstacle {i} inflated by the robot radius "
                    f"(centre ({d.x:g}, {d.y:g}), radius {radius:g} m)",
                )
    return errors
