"""The wire format as pydantic models, shared by the service and the client.

Only pydantic is imported here: the client uses these models without FastAPI, CasADi or
numpy. Units are SI (m, s, rad); every number must be finite (``allow_inf_nan=False``).
Size bounds: at most :data:`MAX_OBSTACLES` discs, :data:`MAX_SAMPLES` trajectory samples.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

MAX_OBSTACLES = 64
MAX_SAMPLES = 10_001
#: Longest coefficient list accepted in a plan's flat outputs.
MAX_COEFFICIENTS = 64


class _Wire(BaseModel):
    """Strict about unknown fields and non-finite numbers."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class _Loose(BaseModel):
    """Responses: new fields may appear, numbers are finite."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False)


Coordinate = Annotated[float, Field(ge=-1e5, le=1e5, description="m")]
Timeout = Annotated[
    float | None,
    Field(
        ge=0.1,
        le=3600,
        description="request deadline, s (at least 0.1; capped by the "
        "server's UNIPLAN_MAX_TIMEOUT_S)",
    ),
]


class Pose(_Wire):
    x: Coordinate
    y: Coordinate
    theta: float = Field(0.0, ge=-1e4, le=1e4, description="heading, rad")
    v: float = Field(0.0, ge=0, le=1e3, description="forward speed, m/s; 0 means rest")


class Disc(_Wire):
    x: Coordinate
    y: Coordinate
    radius: float = Field(gt=0, le=1e5, description="m")


class Weights(_Wire):
    omega: float = Field(0.1, ge=0, le=1e6, description="weight on omega^2")
    time: float = Field(1.0, ge=0, le=1e6, description="weight on the final time")


class Limits(_Wire):
    v_max: float | None = Field(None, gt=0, le=1e6, description="bound on v, m/s")
    omega_max: float | None = Field(None, gt=0, le=1e6, description="bound on |omega|, rad/s")
    a_max: float | None = Field(None, gt=0, le=1e6, description="bound on |dv/dt|, m/s^2")
    wheel_speed_max: float | None = Field(
        None, gt=0, le=1e6, description="wheel rim speed bound, m/s"
    )
    track_width: float | None = Field(None, gt=0, le=1e6, description="distance between wheels, m")


class PlannerOptions(_Wire):
    degree: int = Field(11, ge=5, le=20, description="Bezier degree")
    constraint_samples: int = Field(40, ge=4, le=100)
    disc_samples: int = Field(12, ge=4, le=40)
    quadrature_intervals: int = Field(16, ge=2, le=100)
    max_attempts: int = Field(6, ge=1, le=20)
    max_wall_time: float = Field(5.0, gt=0, le=600, description="Ipopt limit per solve, s")


class Problem(_Wire):
    """The body of ``POST /v1/plans``."""

    start: Pose
    goal: Pose
    obstacles: list[Disc] = Field(default_factory=list, max_length=MAX_OBSTACLES)
    robot_radius: float = Field(0.0, ge=0, le=1e5, description="m, inflates every disc")
    method: Literal["optimal", "cubic", "seed"] = "optimal"
    weights: Weights = Field(default_factory=Weights)
    final_time: float | None = Field(None, ge=1e-3, le=3600, description="fixed T_f, s")
    final_time_bounds: tuple[
        Annotated[float, Field(ge=1e-3, le=3600)], Annotated[float, Field(ge=1e-3, le=3600)]
    ] = (0.1, 60.0)
    limits: Limits = Field(default_factory=Limits)
    samples: int = Field(101, ge=2, le=MAX_SAMPLES)
    options: PlannerOptions = Field(default_factory=PlannerOptions)
    timeout_s: Timeout = None


class FlatOutputs(_Loose):
    basis: Literal["bezier", "monomial"]
    final_time: float = Field(gt=0)
    x: list[float] = Field(min_length=1, max_length=MAX_COEFFICIENTS)
    y: list[float] = Field(min_length=1, max_length=MAX_COEFFICIENTS)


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
    flat_outputs: FlatOutputs
    clearance: Clearance | None
    boundary_error: BoundaryError
    violations: list[Violation] = Field(default_factory=list)
    solver: SolverInfo | None
    planner: PlannerInfo


class PlanRef(_Wire):
    """The part of a Plan a rollout reads; other Plan fields are accepted and ignored."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)
    final_time: float = Field(gt=0, le=3600)
    flat_outputs: FlatOutputs


class Controller(_Wire):
    epsilon: float = Field(0.1, gt=0, le=100, description="m, distance of P ahead")
    gain: float = Field(2.0, ge=0, le=1e4, description="1/s")


class InitialError(_Wire):
    x: float = Field(0.0, ge=-1e4, le=1e4, description="m")
    y: float = Field(0.0, ge=-1e4, le=1e4, description="m")
    theta: float = Field(0.0, ge=-1e3, le=1e3, description="rad")


class Noise(_Wire):
    position_std: float = Field(0.0, ge=0, le=1e3, description="m")
    heading_std: float = Field(0.0, ge=0, le=1e3, description="rad")
    seed: int = Field(0, ge=0, le=2**63 - 1)


class RolloutLimits(_Wire):
    v_max: float | None = Field(None, gt=0, description="saturation of |v|, m/s")
    omega_max: float | None = Field(None, gt=0, description="saturation of |omega|, rad/s")


class RolloutRequest(_Wire):
    """The body of ``POST /v1/rollouts``."""

    plan: PlanRef
    controller: Controller = Field(default_factory=Controller)
    initial_error: InitialError = Field(default_factory=InitialError)
    dt: float = Field(0.01, gt=0, le=10, description="RK4 step, s")
    sample_time: float | None = Field(None, gt=0, le=100, description="digital period, s")
    duration: float | None = Field(None, gt=0, le=36_000, description="s")
    noise: Noise = Field(default_factory=Noise)
    limits: RolloutLimits = Field(default_factory=RolloutLimits)
    obstacles: list[Disc] = Field(default_factory=list, max_length=MAX_OBSTACLES)
    robot_radius: float = Field(0.0, ge=0, le=1e5)
    timeout_s: Timeout = None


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


class Health(_Loose):
    status: str
