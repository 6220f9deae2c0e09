"""The wire format as pydantic models, shared by the service and the client.

Only pydantic and :mod:`planner.schema` (pure Python) are imported here: the client uses
these models without FastAPI, CasADi or numpy. Each request field's default, bounds and unit
come from ``planner.schema``'s tables, which the library reads with too, so the two cannot
drift. Units are SI (m, s, rad); every number must be finite (``allow_inf_nan=False``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict
from pydantic_core import PydanticCustomError

from planner.schema import (
    CONTROLLER,
    DISC,
    FLAT_OUTPUTS,
    INITIAL_ERROR,
    LIMITS,
    MAX_COEFFICIENTS,
    MAX_PHASES,
    NOISE,
    PLAN_REF,
    PLANNER_OPTIONS,
    POSE,
    PROBLEM,
    REQUIRED,
    ROLLOUT,
    ROLLOUT_LIMITS,
    TIMEOUT,
    WEIGHTS,
    ListOf,
    Method,
    Number,
    RideLimits,
    Spec,
    Turns,
)


def _integer(value: Any) -> Any:
    """Refuse what pydantic's lax int would coerce from JSON: a bool or a string. An integral
    float (``3.0``) stays an integer, as the library reads it."""
    if isinstance(value, bool | str):
        raise PydanticCustomError("int_type", "Input should be a valid integer")
    return value


#: A number of a request. JSON's ``true`` is not 1 and ``"1.5"`` is not 1.5: strict floats
#: take only JSON numbers (integers included); the library refuses the same.
Float = Annotated[float, Strict()]
#: An integer of a request: a JSON integer (or an integral float), never a bool or a string.
Int = Annotated[int, BeforeValidator(_integer)]


def _field(spec: Spec) -> Any:
    """The pydantic ``Field`` of a number of ``planner.schema``: its default, bounds, text."""
    if not isinstance(spec, Number):
        raise TypeError(f"not a number field: {spec!r}")
    default = {} if spec.default is REQUIRED else {"default": spec.default}
    return Field(**default, ge=spec.ge, gt=spec.gt, le=spec.le, description=spec.text or None)


def _list(spec: Spec) -> Any:
    """The pydantic ``Field`` of a list of ``planner.schema``: empty by default, bounded."""
    if not isinstance(spec, ListOf):
        raise TypeError(f"not a list field: {spec!r}")
    return Field(default_factory=list, max_length=spec.max_length)


class _Wire(BaseModel):
    """Strict about unknown fields and non-finite numbers."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class _Loose(BaseModel):
    """Responses: new fields may appear, numbers are finite."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False)


class Pose(_Wire):
    x: Float = _field(POSE["x"])
    y: Float = _field(POSE["y"])
    theta: Float = _field(POSE["theta"])
    v: Float = _field(POSE["v"])


class Disc(_Wire):
    x: Float = _field(DISC["x"])
    y: Float = _field(DISC["y"])
    radius: Float = _field(DISC["radius"])


class Weights(_Wire):
    omega: Float = _field(WEIGHTS["omega"])
    time: Float = _field(WEIGHTS["time"])


class Limits(_Wire):
    v_max: Float | None = _field(LIMITS["v_max"])
    omega_max: Float | None = _field(LIMITS["omega_max"])
    a_max: Float | None = _field(LIMITS["a_max"])
    wheel_speed_max: Float | None = _field(LIMITS["wheel_speed_max"])
    track_width: Float | None = _field(LIMITS["track_width"])


class PlannerOptions(_Wire):
    degree: Int = _field(PLANNER_OPTIONS["degree"])
    constraint_samples: Int = _field(PLANNER_OPTIONS["constraint_samples"])
    disc_samples: Int = _field(PLANNER_OPTIONS["disc_samples"])
    quadrature_intervals: Int = _field(PLANNER_OPTIONS["quadrature_intervals"])
    max_attempts: Int = _field(PLANNER_OPTIONS["max_attempts"])
    max_wall_time: Float | None = _field(PLANNER_OPTIONS["max_wall_time"])
    turns: Turns = Field(
        default=PLANNER_OPTIONS["turns"].default,
        description="at_rest: turn in place at a start or goal at rest where that is cheaper; "
        "none: one drive from end to end",
    )
    ride_limits: RideLimits = Field(
        default=PLANNER_OPTIONS["ride_limits"].default,
        description="pieces: where one curve touches a speed, turn-rate or wheel bound, plan "
        "its drive again as pieces that ride the bound, kept where cheaper; none: the one curve",
    )


_TimeBound = Annotated[Float, _field(PROBLEM["final_time_bounds"].item)]


class Problem(_Wire):
    """The body of ``POST /v1/plans``."""

    start: Pose
    goal: Pose
    obstacles: list[Disc] = _list(PROBLEM["obstacles"])
    robot_radius: Float = _field(PROBLEM["robot_radius"])
    method: Method = PROBLEM["method"].default
    weights: Weights = Field(default_factory=Weights)
    final_time: Float | None = _field(PROBLEM["final_time"])
    final_time_bounds: tuple[_TimeBound, _TimeBound] = PROBLEM["final_time_bounds"].default
    limits: Limits = Field(default_factory=Limits)
    samples: Int = _field(PROBLEM["samples"])
    options: PlannerOptions = Field(default_factory=PlannerOptions)
    timeout_s: Float | None = _field(TIMEOUT)


class FlatOutputs(_Loose):
    basis: Literal["bezier", "monomial"]
    final_time: Float = _field(FLAT_OUTPUTS["final_time"])
    x: list[Float] = Field(min_length=1, max_length=MAX_COEFFICIENTS)
    y: list[Float] = Field(min_length=1, max_length=MAX_COEFFICIENTS)


class DrivePhase(_Loose):
    """A piece of flat outputs over ``[start_time, end_time]`` s: ``x(t) = sum_k x[k]
    B_{k,n}(tau)``, tau = (t - start_time) / (end_time - start_time) (or monomial in seconds
    from start_time)."""

    kind: Literal["drive"]
    start_time: Float
    end_time: Float
    basis: Literal["bezier", "monomial"]
    x: list[Float] = Field(min_length=1, max_length=MAX_COEFFICIENTS)
    y: list[Float] = Field(min_length=1, max_length=MAX_COEFFICIENTS)


class TurnPhase(_Loose):
    """A turn in place at rest at (x, y) m; the heading ``theta(t) = sum_k theta[k]
    B_{k,n}(tau)`` rad, unwrapped."""

    kind: Literal["turn"]
    start_time: Float
    end_time: Float
    x: Float
    y: Float
    basis: Literal["bezier"] = "bezier"
    theta: list[Float] = Field(min_length=1, max_length=MAX_COEFFICIENTS)


#: A plan's phase, told apart by its ``kind``.
Phase = Annotated[DrivePhase | TurnPhase, Field(discriminator="kind")]


class Trajectory(_Loose):
    t: list[float]
    x: list[float]
    y: list[float]
    theta: list[float]
    v: list[float]
    omega: list[float]


class Cost(_Loose):
    total: float
    effort: float
    time: float


class Clearance(_Loose):
    min_sampled: float
    certified_lower_bound: float


class BoundaryError(_Loose):
    position: float
    heading: float
    speed: float


class Violation(_Loose):
    constraint: str
    amount: float


class InfeasibleReason(_Loose):
    """Why no safe plan was returned (``planner.result.InfeasibleReason``)."""

    code: str
    message: str
    proven: bool
    obstacles: list[int] = Field(default_factory=list)


class SolverInfo(_Loose):
    iterations: int
    wall_time_ms: float
    return_status: str
    solves: int | None = None
    objective: float | None = None
    build_time_ms: float | None = None


class PlannerInfo(_Loose):
    version: str
    options: dict[str, Any]


class Plan(_Loose):
    """The 200 response of ``POST /v1/plans``."""

    method: str
    status: Literal["optimal", "feasible", "infeasible", "timeout", "failed"]
    final_time: float
    cost: Cost
    trajectory: Trajectory
    flat_outputs: FlatOutputs | None
    phases: list[Phase] = Field(default_factory=list)
    clearance: Clearance | None
    boundary_error: BoundaryError
    violations: list[Violation] = Field(default_factory=list)
    infeasible_reason: InfeasibleReason | None = None
    solver: SolverInfo | None
    planner: PlannerInfo


class PlanRef(_Wire):
    """The part of a Plan a rollout reads; other Plan fields are accepted and ignored."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)
    final_time: Float = _field(PLAN_REF["final_time"])
    flat_outputs: FlatOutputs | None = None
    #: Read where ``flat_outputs`` is null (a plan of several pieces or with turns in place).
    phases: list[Phase] | None = Field(None, max_length=MAX_PHASES)


class Controller(_Wire):
    epsilon: Float = _field(CONTROLLER["epsilon"])
    gain: Float = _field(CONTROLLER["gain"])


class InitialError(_Wire):
    x: Float = _field(INITIAL_ERROR["x"])
    y: Float = _field(INITIAL_ERROR["y"])
    theta: Float = _field(INITIAL_ERROR["theta"])


class Noise(_Wire):
    position_std: Float = _field(NOISE["position_std"])
    heading_std: Float = _field(NOISE["heading_std"])
    seed: Int = _field(NOISE["seed"])


class RolloutLimits(_Wire):
    v_max: Float | None = _field(ROLLOUT_LIMITS["v_max"])
    omega_max: Float | None = _field(ROLLOUT_LIMITS["omega_max"])


class RolloutRequest(_Wire):
    """The body of ``POST /v1/rollouts``."""

    plan: PlanRef
    controller: Controller = Field(default_factory=Controller)
    initial_error: InitialError = Field(default_factory=InitialError)
    dt: Float = _field(ROLLOUT["dt"])
    sample_time: Float | None = _field(ROLLOUT["sample_time"])
    duration: Float | None = _field(ROLLOUT["duration"])
    noise: Noise = Field(default_factory=Noise)
    limits: RolloutLimits = Field(default_factory=RolloutLimits)
    obstacles: list[Disc] = _list(ROLLOUT["obstacles"])
    robot_radius: Float = _field(ROLLOUT["robot_radius"])
    timeout_s: Float | None = _field(TIMEOUT)


class Rollout(_Loose):
    """The 200 response of ``POST /v1/rollouts``."""

    trajectory: Trajectory
    reference: Trajectory
    metrics: dict[str, float | None]


class FieldProblem(_Loose):
    field: str
    message: str


class ProblemDetails(_Loose):
    """Every 4xx and 5xx body, ``application/problem+json``."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str = ""
    errors: list[FieldProblem] = Field(default_factory=list)
    request_id: str | None = None
    #: Field errors past the first 50 (a 422 lists no more), counted; absent when none.
    errors_omitted: int | None = None


class Health(_Loose):
    status: str
