"""The wire schema: every field of the contract's requests, its bounds, default and unit, once.

The contract (``../shared/CONTRACT.md``) fixes the JSON shape; this module fixes what each
number may be. It is pure Python (no numpy), so that the service's pydantic models
(``api/models.py``) build their ``Field(ge=..., le=...)`` from these tables without loading
the planner's numerics, and the library reads untrusted dicts with :func:`read` against the
same tables. What a schema cannot say (a start inside a disc, inverted bounds, a cubic
without a final time) is checked by the dataclasses that use these tables.

Units are SI (m, s, rad) unless a field's name says otherwise.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, TypeVar, get_args

from planner.errors import FieldError

Method = Literal["optimal", "cubic", "seed"]
METHODS: tuple[str, ...] = get_args(Method)
#: Where the optimal planner may turn in place: at a start or goal at rest where that makes
#: the plan cheaper (planner.turns), or nowhere (one drive from end to end).
Turns = Literal["at_rest", "none"]
TURNS: tuple[str, ...] = get_args(Turns)
#: Whether the optimal planner re-plans a drive whose one curve touches a speed, turn-rate or
#: wheel bound as pieces that ride the bound (planner.pieces.along_curve), or keeps the curve.
RideLimits = Literal["pieces", "none"]
RIDE_LIMITS: tuple[str, ...] = get_args(RideLimits)

T = TypeVar("T")

#: Sizes bounded so that no request can make the planner crash or hang.
MAX_OBSTACLES = 64
MAX_SAMPLES = 10_001
#: Longest coefficient list accepted in a plan's flat outputs.
MAX_COEFFICIENTS = 64
#: Most phases (drive pieces and turns in place) a plan from outside may have.
MAX_PHASES = 512
#: Positions (and disc radii) beyond this (m) are refused.
MAX_COORDINATE = 1e5
#: Headings beyond +-this (rad) are refused: past it, double precision loses the angle.
MAX_HEADING = 1e4
#: Speeds (m/s), weights and limits beyond these are refused.
MAX_SPEED = 1e3
MAX_WEIGHT = 1e6
MAX_LIMIT = 1e6
#: Final times (fixed or bounds) and a plan's length lie in [MIN_TIME, MAX_TIME] s.
MIN_TIME = 1e-3
MAX_TIME = 3600.0


class _Required:
    """The default of a field that has none: it must be given."""

    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()


@dataclass(frozen=True)
class Number:
    """One numeric field: its default, bounds, unit and what to say when it is wrong.

    Attributes
    ----------
    default : float, int, None or REQUIRED
        The value of an absent field; ``None`` also makes ``null`` valid (no value).
    ge, gt, le : float or None
        Lower bound (inclusive or exclusive) and upper bound; ``None`` for none.
    integer : bool
        Whether the value is an integer (an integral float is read as one).
    unit, description : str
        For documentation (the service's OpenAPI schema).
    hint : str
        Appended to the message of a value under its lower bound: why the bound is there.
    outside : str
        Replaces the messages of a value out of bounds, if given.
    """

    default: Any = REQUIRED
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    integer: bool = False
    unit: str = ""
    description: str = ""
    hint: str = ""
    outside: str = ""

    @property
    def text(self) -> str:
        """Description and unit, as one line of documentation."""
        return ", ".join(part for part in (self.description, self.unit) if part)


@dataclass(frozen=True)
class Choice:
    """A string field that takes one of ``options``."""

    options: tuple[str, ...]
    default: str


@dataclass(frozen=True)
class Object:
    """A nested object of the fields in ``table``; absent or null means every default."""

    table: Mapping[str, Spec]
    required: bool = False


@dataclass(frozen=True)
class ListOf:
    """A list of at most ``max_length`` objects of ``table``; absent or null means empty."""

    table: Mapping[str, Spec]
    max_length: int
    noun: str


@dataclass(frozen=True)
class Pair:
    """``[min, max]``: two numbers of ``item``; absent or null means ``default``."""

    item: Number
    default: tuple[float, float]


Spec = Number | Choice | Object | ListOf | Pair


def _coordinate(description: str, default: Any = REQUIRED, bound: float = MAX_COORDINATE) -> Number:
    return Number(default, ge=-bound, le=bound, unit="m", description=description)


def _limit(description: str, unit: str) -> Number:
    return Number(
        None,
        gt=0.0,
        le=MAX_LIMIT,
        unit=unit,
        description=description,
        hint=" (null means no limit)",
    )


def _time(description: str, default: Any = None) -> Number:
    return Number(default, ge=MIN_TIME, le=MAX_TIME, unit="s", description=description)


def _option(default: int, low: int, high: int, description: str) -> Number:
    return Number(default, ge=low, le=high, integer=True, description=description)


_POSITION = Number(
    ge=-MAX_COORDINATE,
    le=MAX_COORDINATE,
    unit="m",
    description="position",
    outside=f"must lie within +-{MAX_COORDINATE:g} m",
)
POSE: dict[str, Spec] = {
    "x": _POSITION,
    "y": _POSITION,
    "theta": Number(0.0, ge=-MAX_HEADING, le=MAX_HEADING, unit="rad", description="heading"),
    "v": Number(
        0.0,
        ge=0.0,
        le=MAX_SPEED,
        unit="m/s",
        description="forward speed; 0 means rest",
        hint=": motion is forward only",
    ),
}
DISC: dict[str, Spec] = {
    "x": _coordinate("centre"),
    "y": _coordinate("centre"),
    "radius": Number(gt=0.0, le=MAX_COORDINATE, unit="m", description="radius"),
}
WEIGHTS: dict[str, Spec] = {
    "omega": Number(0.1, ge=0.0, le=MAX_WEIGHT, unit="(m/rad)^2", description="weight on omega^2"),
    "time": Number(
        1.0, ge=0.0, le=MAX_WEIGHT, unit="m^2/s^2", description="weight on the final time"
    ),
}
LIMITS: dict[str, Spec] = {
    "v_max": _limit("bound on v", "m/s"),
    "omega_max": _limit("bound on |omega|", "rad/s"),
    "a_max": _limit("bound on |dv/dt|", "m/s^2"),
    "wheel_speed_max": _limit("wheel rim speed bound", "m/s"),
    "track_width": _limit("distance between wheels", "m"),
}
# Bounds that keep a solver build to seconds and a plan to minutes.
PLANNER_OPTIONS: dict[str, Spec] = {
    "degree": _option(11, 5, 20, "Bezier degree"),
    "constraint_samples": _option(40, 4, 100, "instants where limits are enforced"),
    "disc_samples": _option(12, 4, 40, "instants per disc where clearance is enforced"),
    "quadrature_intervals": _option(16, 2, 100, "Gauss intervals of the cost"),
    "max_attempts": _option(6, 1, 20, "solves allowed"),
    "max_wall_time": Number(
        None,
        gt=0.0,
        le=600.0,
        unit="s",
        description="the caller's deadline of a plan (status timeout if it cuts the search); "
        "null means none: the budget is max_attempts solves of capped iterations",
    ),
    "turns": Choice(TURNS, "at_rest"),
    "ride_limits": Choice(RIDE_LIMITS, "pieces"),
}
TIMEOUT = Number(
    None,
    ge=0.1,
    le=MAX_TIME,
    unit="s",
    description="request deadline (at least 0.1; capped by the server's UNIPLAN_MAX_TIMEOUT_S)",
)
PROBLEM: dict[str, Spec] = {
    "start": Object(POSE, required=True),
    "goal": Object(POSE, required=True),
    "obstacles": ListOf(DISC, MAX_OBSTACLES, "discs"),
    "robot_radius": Number(
        0.0, ge=0.0, le=MAX_COORDINATE, unit="m", description="inflates every disc"
    ),
    "method": Choice(METHODS, "optimal"),
    "weights": Object(WEIGHTS),
    "final_time": _time("fixed T_f; null leaves it free"),
    "final_time_bounds": Pair(_time("bound on a free T_f", REQUIRED), (0.1, 60.0)),
    "limits": Object(LIMITS),
    "samples": Number(
        101, ge=2, le=MAX_SAMPLES, integer=True, description="points of the returned trajectory"
    ),
    "options": Object(PLANNER_OPTIONS),
    "timeout_s": TIMEOUT,
}

FLAT_OUTPUTS: dict[str, Spec] = {
    "final_time": Number(gt=0.0, unit="s", description="length of the curve"),
}
PLAN_REF: dict[str, Spec] = {
    "final_time": Number(gt=0.0, le=MAX_TIME, unit="s", description="the plan's final time"),
}
CONTROLLER: dict[str, Spec] = {
    "epsilon": Number(
        0.1,
        gt=0.0,
        le=100.0,
        unit="m",
        description="distance of P ahead",
        hint=" (P must lie ahead of the wheel point)",
    ),
    "gain": Number(2.0, ge=0.0, le=1e4, unit="1/s", description="gain K of the outer loop"),
}
INITIAL_ERROR: dict[str, Spec] = {
    "x": _coordinate("offset", 0.0, 1e4),
    "y": _coordinate("offset", 0.0, 1e4),
    "theta": Number(0.0, ge=-1e3, le=1e3, unit="rad", description="offset"),
}
NOISE: dict[str, Spec] = {
    "position_std": Number(0.0, ge=0.0, le=1e3, unit="m", description="on x and y each"),
    "heading_std": Number(0.0, ge=0.0, le=1e3, unit="rad", description="on theta"),
    "seed": Number(0, ge=0, le=2**63 - 1, integer=True, description="of the noise generator"),
}
ROLLOUT_LIMITS: dict[str, Spec] = {
    "v_max": Number(
        None, gt=0.0, unit="m/s", description="saturation of |v|", hint=" (null means no limit)"
    ),
    "omega_max": Number(
        None,
        gt=0.0,
        unit="rad/s",
        description="saturation of |omega|",
        hint=" (null means no limit)",
    ),
}
#: The rollout request but its ``plan``, which is read as a curve (planner.tracking).
ROLLOUT: dict[str, Spec] = {
    "controller": Object(CONTROLLER),
    "initial_error": Object(INITIAL_ERROR),
    "dt": Number(0.01, gt=0.0, le=10.0, unit="s", description="RK4 step"),
    "sample_time": Number(
        None,
        gt=0.0,
        le=100.0,
        unit="s",
        description="period of a digital controller; null for continuous",
    ),
    "duration": Number(
        None,
        gt=0.0,
        le=36_000.0,
        unit="s",
        description="simulated time; null for the plan's plus 5 / gain",
    ),
    "noise": Object(NOISE),
    "limits": Object(ROLLOUT_LIMITS),
    "obstacles": ListOf(DISC, MAX_OBSTACLES, "discs"),
    "robot_radius": Number(
        0.0, ge=0.0, le=MAX_COORDINATE, unit="m", description="inflates every disc"
    ),
    "timeout_s": TIMEOUT,
}


# --- reading untrusted data ----------------------------------------------------------------


class _Reader:
    """Reads JSON-like data against a table, collecting one error per bad field."""

    def __init__(self) -> None:
        self.errors: list[FieldError] = []

    def fail(self, path: str, message: str) -> None:
        self.errors.append(FieldError(path, message))

    def table(self, table: Mapping[str, Spec], data: Any, path: str) -> dict[str, Any]:
        if not isinstance(data, dict):
            self.fail(path or "body", "must be an object")
            data = {}
        for key in data:
            if key not in table:
                self.fail(_join(path, str(key)), "unknown field")
        return {key: self.field(spec, data, key, _join(path, key)) for key, spec in table.items()}

    def field(self, spec: Spec, data: dict[str, Any], key: str, path: str) -> Any:
        present = key in data
        value = data.get(key)
        if isinstance(spec, Number):
            return self.number(spec, value, path, present)
        if isinstance(spec, Choice):
            return self.choice(spec, value, path, present)
        if isinstance(spec, Object):
            return self.object(spec, value, path, present)
        if isinstance(spec, ListOf):
            return self.list(spec, value, path)
        return self.pair(spec, value, path)

    def number(self, spec: Number, value: Any, path: str, present: bool) -> Any:
        if not present:
            if spec.default is REQUIRED:
                self.fail(path, "field required")
                return math.nan
            return spec.default
        if value is None and spec.default is None:
            return None
        message = number_error(spec, value)
        if message:
            self.fail(path, message)
            return math.nan
        return int(value) if spec.integer else float(value)

    def choice(self, spec: Choice, value: Any, path: str, present: bool) -> str:
        if not present:
            return spec.default
        if value not in spec.options:
            self.fail(path, f"must be one of {', '.join(spec.options)}")
            return spec.default
        return value

    def object(self, spec: Object, value: Any, path: str, present: bool) -> dict[str, Any]:
        if spec.required and not present:
            self.fail(path, "field required")
            return _Reader().table(spec.table, {}, path)  # placeholders; one error, not three
        return self.table(spec.table, {} if value is None else value, path)

    def list(self, spec: ListOf, value: Any, path: str) -> list[dict[str, Any]]:
        if value is None:
            return []
        if not isinstance(value, list):
            self.fail(path, "must be a list")
            return []
        if len(value) > spec.max_length:
            self.fail(path, f"at most {spec.max_length} {spec.noun}")
        # One past the bound is read, so that its errors show, and no more: bounded work.
        items = value[: spec.max_length + 1]
        return [self.table(spec.table, item, f"{path}.{i}") for i, item in enumerate(items)]

    def pair(self, spec: Pair, value: Any, path: str) -> tuple[Any, Any]:
        if value is None:
            return spec.default
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            self.fail(path, "must be a list of two numbers [min, max]")
            return spec.default
        low, high = (self.number(spec.item, v, f"{path}.{i}", True) for i, v in enumerate(value))
        return low, high


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def number_error(spec: Number, value: Any) -> str:
    """What is wrong with ``value`` as the number ``spec`` describes; "" if nothing."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "must be an integer" if spec.integer else "must be a number"
    if isinstance(value, float) and not math.isfinite(value):
        return "must be a finite number"
    if spec.integer and isinstance(value, float) and not value.is_integer():
        return "must be an integer"
    if not spec.integer and isinstance(value, int):
        try:
            float(value)
        except OverflowError:  # a JSON integer past the largest double
            return "must be a finite number"
    return _bound_error(spec, value)


def _bound_error(spec: Number, value: float) -> str:
    """Python compares int and float exactly, so a huge integer is judged as it is."""
    under = (spec.ge is not None and value < spec.ge) or (spec.gt is not None and value <= spec.gt)
    over = spec.le is not None and value > spec.le
    if not (under or over):
        return ""
    if spec.outside:
        return spec.outside
    if spec.integer and spec.ge is not None and spec.le is not None:
        return f"must be an integer in [{spec.ge}, {spec.le}]"
    if over:
        return f"must be <= {spec.le:g}"
    bound = f">= {spec.ge:g}" if spec.ge is not None else f"> {spec.gt:g}"
    return f"must be {bound}{spec.hint}"


def read(table: Mapping[str, Spec], data: Any) -> tuple[dict[str, Any], list[FieldError]]:
    """Read untrusted JSON-like ``data`` against ``table``.

    Parameters
    ----------
    table : mapping of str to Number, Choice, Object, ListOf or Pair
    data : any
        Parsed JSON, or a dataclass's wire view (``Problem.to_dict()``).

    Returns
    -------
    values : dict
        Every field of the table, defaults filled in; a bad or missing number reads as NaN.
    errors : list of FieldError
        One per bad field, named by its dotted path (``obstacles.2.radius``): wrong types
        (bools are not numbers), non-finite numbers, values out of bounds, unknown fields.
    """
    reader = _Reader()
    values = reader.table(table, data, "")
    return values, reader.errors


# --- building dataclasses ------------------------------------------------------------------


def without_checks(cls: type[T], values: Mapping[str, Any]) -> T:
    """An instance of the frozen dataclass ``cls`` from ``values``, ``__post_init__`` skipped.

    For data whose numbers were already read against a table (by :func:`read` or by the
    service's models): its class then runs only the checks a table cannot express. Fields
    absent from ``values`` take their defaults.
    """
    instance = object.__new__(cls)
    for spec in dataclasses.fields(cls):  # type: ignore[arg-type]
        if spec.name in values:
            value = values[spec.name]
        elif spec.default_factory is not dataclasses.MISSING:
            value = spec.default_factory()
        else:
            value = spec.default
        object.__setattr__(instance, spec.name, value)
    return instance
