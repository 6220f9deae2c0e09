"""Closed-loop tracking of a plan: the feedback-linearization controller of Exercise 4.

The controlled point P lies a distance :math:`\\varepsilon` ahead of the wheel contact point:

.. math:: x_P = x + \\varepsilon \\cos\\theta, \\qquad y_P = y + \\varepsilon \\sin\\theta.

Its velocity is :math:`\\dot p_P = R(\\theta) \\operatorname{diag}(1, \\varepsilon) (v, \\omega)`,
which inverts to the linearizing law

.. math::
    v = v_{Px} \\cos\\theta + v_{Py} \\sin\\theta, \\qquad
    \\omega = (v_{Py} \\cos\\theta - v_{Px} \\sin\\theta) / \\varepsilon,

so that in closed loop P is two integrators, :math:`\\dot p_P = v_P`. The outer loop is
:math:`v_P = \\dot p_{P,ref} + K (p_{P,ref} - p_P)` with
:math:`p_{P,ref} = p_{ref} + \\varepsilon e` and
:math:`\\dot p_{P,ref} = v_{ref} e + \\varepsilon \\omega_{ref} e^\\perp`, where
:math:`e = (\\cos\\theta_{ref}, \\sin\\theta_{ref})`, all from the plan. The P error then
obeys :math:`\\dot e = -K e`, so :math:`|e(t)| = |e(0)| e^{-K t}` without saturation.
:math:`e(0)` is the offset of P, which includes :math:`\\varepsilon` times the heading error.
The heading itself is internal dynamics: it settles while the reference moves forward, and a
heading error left when the reference stops stays.

The unicycle is integrated with fixed-step RK4. By default the controller acts in continuous
time (evaluated at every RK4 stage). With ``sample_time`` it is a digital controller: its
command is computed from the measured state every ``sample_time`` and held (zero-order hold),
which leaves a tracking error of order ``sample_time``. Steps are of at most ``dt``, with the
plan's final time on the grid (see :func:`time_grid`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from planner import schema
from planner.curve import BezierCurve, MonomialCurve, curve_from_dict, sample
from planner.errors import FieldError, InvalidProblem, raise_if_any
from planner.flat import wrap_angle
from planner.phases import Phases
from planner.problem import Disc
from planner.schema import CONTROLLER, NOISE, ROLLOUT, ROLLOUT_LIMITS

FloatArray = NDArray[np.float64]

#: Most RK4 steps one rollout may take (duration / dt); the response holds every step.
MAX_STEPS = 50_000
#: dt may be at most this fraction of the plan's final time.
MAX_DT_FRACTION = 0.1
#: gain x dt (and gain x sample_time) at most this: the P error loop e' = -K e is stable
#: under RK4 up to K dt = 2.78 and under a zero-order hold up to K T = 2.
MAX_GAIN_STEP = 1.0
#: (K + |v| / epsilon) x dt at most this. The heading's own loop: omega = (v_P . n) / epsilon
#: with n = (-sin theta, cos theta), and d omega / d theta = -K - (v_P . e) / epsilon, where
#: v_P . e = v is the commanded speed. So the heading settles at a rate K + |v| / epsilon,
#: which RK4 follows up to rate x dt = 2.78; 2 leaves room for a speed above the plan's
#: (the initial error's share of v_P) or between the samples the peak is taken at.
MAX_HEADING_STEP = 2.0
#: The same rate x sample_time at most this: a held command is unstable past 2.
MAX_HEADING_HOLD = 1.5
#: Instants at which the plan's peak speed is read for the heading's rate.
SPEED_SAMPLES = 1025
#: A plan's final_time and its flat outputs' may differ by this fraction (their digits).
FINAL_TIME_RTOL = 1e-6


@dataclass(frozen=True)
class ReferencePoint:
    """The plan at one instant: pose (m, rad) and inputs (m/s, rad/s)."""

    x: float
    y: float
    theta: float
    v: float
    omega: float


class Controller(Protocol):
    """A tracking law: measured pose and reference in, (v, omega) out (m/s, rad/s)."""

    def __call__(
        self, x: float, y: float, theta: float, ref: ReferencePoint
    ) -> tuple[float, float]: ...


@dataclass(frozen=True)
class FeedbackLinearization:
    """The controller of Exercise 4.

    Attributes
    ----------
    epsilon : float
        Distance of P ahead of the wheel point, m (> 0).
    gain : float
        K of the outer loop, 1/s (>= 0): the P error decays as exp(-K t).
    """

    epsilon: float = CONTROLLER["epsilon"].default
    gain: float = CONTROLLER["gain"].default

    def point(self, x: float, y: float, theta: float) -> tuple[float, float]:
        """Point P of a pose, m."""
        return x + self.epsilon * math.cos(theta), y + self.epsilon * math.sin(theta)

    def velocity_of_p(
        self, x: float, y: float, theta: float, ref: ReferencePoint
    ) -> tuple[float, float]:
        """Desired velocity of P: feed-forward of the reference's P plus K times the error."""
        eps = self.epsilon
        c, s = math.cos(ref.theta), math.sin(ref.theta)
        ref_px, ref_py = ref.x + eps * c, ref.y + eps * s
        # d/dt (p_ref + eps e(theta_ref)) = v_ref e + eps omega_ref e_perp
        ff_x = ref.v * c - eps * ref.omega * s
        ff_y = ref.v * s + eps * ref.omega * c
        px, py = self.point(x, y, theta)
        return ff_x + self.gain * (ref_px - px), ff_y + self.gain * (ref_py - py)

    def linearize(self, theta: float, vpx: float, vpy: float) -> tuple[float, float]:
        """(v, omega) that give P the velocity (vpx, vpy) at heading theta."""
        c, s = math.cos(theta), math.sin(theta)
        return vpx * c + vpy * s, (vpy * c - vpx * s) / self.epsilon

    def __call__(
        self, x: float, y: float, theta: float, ref: ReferencePoint
    ) -> tuple[float, float]:
        return self.linearize(theta, *self.velocity_of_p(x, y, theta, ref))


@dataclass(frozen=True)
class Noise:
    """Gaussian measurement noise on the pose the controller sees, drawn from ``seed``.

    Attributes
    ----------
    position_std : float
        m, on x and y each.
    heading_std : float
        rad.
    seed : int
    """

    position_std: float = NOISE["position_std"].default
    heading_std: float = NOISE["heading_std"].default
    seed: int = NOISE["seed"].default


@dataclass(frozen=True)
class RolloutRequest:
    """A closed-loop simulation of a plan (the contract's Rollout request).

    Attributes
    ----------
    curve : BezierCurve, MonomialCurve or Phases
        The plan: its exact flat outputs, or its phases (drive pieces and turns in place).
    controller : FeedbackLinearization
    initial_error : (float, float, float)
        World-frame offset (m, m, rad) of the robot's pose from the reference at t = 0.
    dt : float
        RK4 step, s.
    sample_time : float or None
        Period of a digital controller, s (rounded to a whole number of steps); None for
        continuous control.
    duration : float or None
        Simulated time, s; None means the plan's final time plus 5 / gain.
    noise : Noise
    v_max, omega_max : float or None
        Saturation of |v| (m/s) and |omega| (rad/s).
    obstacles : tuple of Disc
    robot_radius : float
        m; with obstacles, the tracked path's clearance is reported.
    """

    curve: BezierCurve | MonomialCurve | Phases
    controller: FeedbackLinearization = field(default_factory=FeedbackLinearization)
    initial_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dt: float = ROLLOUT["dt"].default
    sample_time: float | None = ROLLOUT["sample_time"].default
    duration: float | None = ROLLOUT["duration"].default
    noise: Noise = field(default_factory=Noise)
    v_max: float | None = ROLLOUT_LIMITS["v_max"].default
    omega_max: float | None = ROLLOUT_LIMITS["omega_max"].default
    obstacles: tuple[Disc, ...] = ()
    robot_radius: float = ROLLOUT["robot_radius"].default

    def __post_init__(self) -> None:
        # Built in Python: its numbers are read against the same table as the wire's.
        _, errors = schema.read(ROLLOUT, _wire_view(self))
        raise_if_any(errors or _conflicts(self))

    @property
    def total_time(self) -> float:
        """Simulated time, s."""
        if self.duration is not None:
            return self.duration
        margin = 5.0 / self.controller.gain if self.controller.gain > 0 else 5.0
        return self.curve.final_time + margin

    @property
    def steps(self) -> int:
        """RK4 steps the rollout takes (see :func:`time_grid`), counted without building it."""
        final_time, total, dt = self.curve.final_time, self.total_time, self.dt
        with np.errstate(over="ignore"):
            if total <= final_time:
                count = total / dt
                head, tail = (count, 0.0)
            else:
                head, tail = final_time / dt, (total - final_time) / dt
        if not (math.isfinite(head) and math.isfinite(tail)) or head + tail > 10 * MAX_STEPS:
            return 10 * MAX_STEPS + 1  # far past the budget; no need to count exactly
        return max(1, math.ceil(head - 1e-9)) + max(0, math.ceil(tail - 1e-9))

    @classmethod
    def from_dict(cls, data: Any) -> RolloutRequest:
        """Build from the contract's Rollout request JSON.

        Raises
        ------
        InvalidProblem
            Naming every bad field (``dt``, ``plan.flat_outputs``, ``obstacles.0.radius``).
        """
        if not isinstance(data, dict):
            raise InvalidProblem(FieldError("body", "must be an object"))
        values, errors = schema.read(ROLLOUT, {k: v for k, v in data.items() if k != "plan"})
        if "plan" not in data:
            errors.insert(0, FieldError("plan", "field required"))
            raise InvalidProblem(errors)
        try:
            curve = curve_of_plan(data["plan"])
        except InvalidProblem as exc:
            raise InvalidProblem(exc.errors + errors) from None
        raise_if_any(errors)
        return cls.from_valid_fields(curve=curve, **_fields_of(values))

    @classmethod
    def from_valid_fields(cls, **fields: Any) -> RolloutRequest:
        """Build from dataclass fields whose every number already meets ``planner.schema``.

        For a caller that has checked the numbers against the same tables (the service's
        pydantic models do): only what the tables cannot say is checked here, the step and
        the controller's period against the plan and the gain, and the step budget.

        Raises
        ------
        InvalidProblem
            Naming the field to change (``dt``, ``controller.gain``, ``duration``, ...).
        """
        request = schema.without_checks(cls, fields)
        raise_if_any(_conflicts(request))
        return request


@dataclass(frozen=True)
class Rollout:
    """A simulated run: robot and reference on one grid, inputs applied, and metrics.

    Attributes
    ----------
    t : ndarray, shape (N,)
        s.
    state : ndarray, shape (3, N)
        Robot (wheel point) x, y (m) and theta (rad, in (-pi, pi]).
    reference : ndarray, shape (5, N)
        Plan x, y, theta, v, omega on the same grid (held after the plan ends).
    inputs : ndarray, shape (2, N)
        v (m/s) and omega (rad/s) applied at each instant, after saturation (the last
        column repeats the one before).
    p_error : ndarray, shape (N,)
        |p_P,ref - p_P|, m.
    saturated : ndarray of bool, shape (N,)
        Whether a command was clipped.
    metrics : dict
    """

    t: FloatArray
    state: FloatArray
    reference: FloatArray
    inputs: FloatArray
    p_error: FloatArray
    saturated: NDArray[np.bool_]
    metrics: dict[str, float | None]

    def to_dict(self) -> dict[str, Any]:
        """The contract's Rollout response."""
        names = ("x", "y", "theta")
        trajectory = {
            "t": self.t.tolist(),
            **{k: self.state[i].tolist() for i, k in enumerate(names)},
            "v": self.inputs[0].tolist(),
            "omega": self.inputs[1].tolist(),
        }
        reference = {
            "t": self.t.tolist(),
            **{
                k: self.reference[i].tolist()
                for i, k in enumerate(("x", "y", "theta", "v", "omega"))
            },
        }
        return {"trajectory": trajectory, "reference": reference, "metrics": dict(self.metrics)}


def rollout(request: RolloutRequest, controller: Controller | None = None) -> Rollout:
    """Simulate the unicycle tracking a plan.

    Parameters
    ----------
    request : RolloutRequest
    controller : Controller, optional
        Another tracking law to compare; by default ``request.controller``.

    Returns
    -------
    Rollout
    """
    law: Controller = request.controller if controller is None else controller
    t = time_grid(request.curve.final_time, request.total_time, request.dt)
    plan = _PlanOnGrid.of(request.curve, t)
    state, inputs, saturated = _simulate(request, law, t, plan)
    reference = np.stack(plan.grid)
    p_error = _p_error(request.controller.epsilon, state, reference)
    metrics = _metrics(state, reference, inputs, saturated, p_error)
    metrics["min_clearance"] = _min_clearance(state, request.obstacles, request.robot_radius)
    state[2] = wrap_angle(state[2])
    reference[2] = wrap_angle(reference[2])
    return Rollout(t, state, reference, inputs, p_error, saturated, metrics)


#: RK4's stages: the fraction of the step, the grid step (0 or 1 past the current) and where
#: on the step the reference is taken.
_STAGES = ((0.0, 0, "start"), (0.5, 0, "mid"), (0.5, 0, "mid"), (1.0, 1, "end"))


@dataclass(frozen=True)
class _PlanOnGrid:
    """The plan (x, y, theta, v, omega) at every grid point, step start and step midpoint.

    At a step's start it is one-sided at the plan's end: a step that starts at T already sees
    the pose held at rest.
    """

    grid: tuple[FloatArray, ...]
    start: tuple[FloatArray, ...]
    mid: tuple[FloatArray, ...]

    @classmethod
    def of(cls, curve: BezierCurve | MonomialCurve | Phases, t: FloatArray) -> _PlanOnGrid:
        return cls(
            _reference(curve, t),
            _reference(curve, t[:-1], leaving=True),
            _reference(curve, 0.5 * (t[:-1] + t[1:])),
        )

    def at(self, k: int, where: str) -> ReferencePoint:
        source = self.start if where == "start" else self.mid if where == "mid" else self.grid
        return ReferencePoint(*(float(r[k]) for r in source))


def _simulate(
    request: RolloutRequest, law: Controller, t: FloatArray, plan: _PlanOnGrid
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """RK4 of the closed loop: the states, and the inputs applied at each step's start."""
    steps = t.size - 1
    dx, dy, dtheta = request.initial_error
    state = np.zeros((3, steps + 1))
    state[:, 0] = (plan.grid[0][0] + dx, plan.grid[1][0] + dy, plan.grid[2][0] + dtheta)
    inputs = np.zeros((2, steps + 1))
    saturated = np.zeros(steps + 1, dtype=bool)
    hold_every = (
        None if request.sample_time is None else max(1, round(request.sample_time / request.dt))
    )
    loop = _Loop(law, plan, request.v_max, request.omega_max)
    held: tuple[float, float, bool] | None = None
    offsets = _measurement_offsets(request.noise)
    for k in range(steps):
        offset = next(offsets)
        x, y, theta = state[:, k]
        if hold_every is not None and k % hold_every == 0:
            held = loop.command((x, y, theta), k, "start", offset)  # sample, hold until next
        h = t[k + 1] - t[k]
        slopes, (v, omega, clipped) = _rk4_slopes((x, y, theta), h, loop, k, offset, held)
        inputs[:, k] = (v, omega)
        saturated[k] = clipped
        for i in range(3):
            state[i, k + 1] = state[i, k] + h / 6 * (
                slopes[0][i] + 2 * slopes[1][i] + 2 * slopes[2][i] + slopes[3][i]
            )
    inputs[:, -1] = inputs[:, -2]
    saturated[-1] = saturated[-2]
    return state, inputs, saturated


@dataclass(frozen=True)
class _Loop:
    """The tracking law in the loop: a measured pose in, a saturated command out."""

    law: Controller
    plan: _PlanOnGrid
    v_max: float | None
    omega_max: float | None

    def command(
        self,
        pose: tuple[float, float, float],
        k: int,
        where: str,
        offset: tuple[float, float, float],
    ) -> tuple[float, float, bool]:
        """(v, omega, whether clipped) at pose, measured with offset, against step k's plan."""
        x, y, theta = pose
        v, omega = self.law(x + offset[0], y + offset[1], theta + offset[2], self.plan.at(k, where))
        return _saturate(v, omega, self.v_max, self.omega_max)


def _measurement_offsets(noise: Noise) -> Iterator[tuple[float, float, float]]:
    """The offset of the measured pose from the true one at each step, m, m, rad."""
    rng = np.random.default_rng(noise.seed)
    noisy = noise.position_std > 0 or noise.heading_std > 0
    while True:
        if noisy:
            yield (
                rng.normal(0, noise.position_std),
                rng.normal(0, noise.position_std),
                rng.normal(0, noise.heading_std),
            )
        else:
            yield (0.0, 0.0, 0.0)


def _rk4_slopes(
    pose: tuple[float, float, float],
    h: float,
    loop: _Loop,
    k: int,
    offset: tuple[float, float, float],
    held: tuple[float, float, bool] | None,
) -> tuple[list[tuple[float, float, float]], tuple[float, float, bool]]:
    """Slopes of x' = v cos theta, y' = v sin theta, theta' = omega at RK4's four stages.

    The command is the loop's at every stage, or ``held`` throughout for a digital
    controller. Returns the slopes and the first stage's command (the input applied at step
    k, s long ``h``).
    """
    x, y, theta = pose
    slopes: list[tuple[float, float, float]] = []
    first: tuple[float, float, bool] = (0.0, 0.0, False)
    probe = pose
    for stage, (frac, ahead, where) in enumerate(_STAGES):
        if stage > 0:
            prev = slopes[-1]
            probe = (x + frac * h * prev[0], y + frac * h * prev[1], theta + frac * h * prev[2])
        v, omega, clipped = loop.command(probe, k + ahead, where, offset) if held is None else held
        if stage == 0:
            first = (v, omega, clipped)
        slopes.append((v * math.cos(probe[2]), v * math.sin(probe[2]), omega))
    return slopes, first


def _p_error(epsilon: float, state: FloatArray, reference: FloatArray) -> FloatArray:
    """|p_P,ref - p_P| at each instant, m: the error of the controlled point P."""
    px = state[0] + epsilon * np.cos(state[2])
    py = state[1] + epsilon * np.sin(state[2])
    rpx = reference[0] + epsilon * np.cos(reference[2])
    rpy = reference[1] + epsilon * np.sin(reference[2])
    return np.hypot(rpx - px, rpy - py)


def _metrics(
    state: FloatArray,
    reference: FloatArray,
    inputs: FloatArray,
    saturated: NDArray[np.bool_],
    p_error: FloatArray,
) -> dict[str, float | None]:
    """The contract's metrics (m, rad, m/s, rad/s), but the clearance."""
    heading_error = wrap_angle(state[2] - reference[2])
    steps = state.shape[1] - 1
    return {
        "max_position_error": float(p_error.max()),
        "rms_position_error": float(np.sqrt(np.mean(p_error**2))),
        "final_position_error": float(p_error[-1]),
        "final_heading_error": float(abs(heading_error[-1])),
        "final_wheel_position_error": float(
            math.hypot(state[0, -1] - reference[0, -1], state[1, -1] - reference[1, -1])
        ),
        "max_abs_v": float(np.abs(inputs[0]).max()),
        "max_abs_omega": float(np.abs(inputs[1]).max()),
        "saturated_fraction": float(saturated[:-1].mean()) if steps else 0.0,
        "min_clearance": None,
    }


def _min_clearance(
    state: FloatArray, obstacles: tuple[Disc, ...], robot_radius: float
) -> float | None:
    """The tracked path's least distance to an inflated disc, m; None without discs."""
    if not obstacles:
        return None
    radii = np.array([d.radius + robot_radius for d in obstacles])
    centres = np.array([[d.x, d.y] for d in obstacles])
    dist = np.hypot(state[0][None] - centres[:, :1], state[1][None] - centres[:, 1:])
    return float((dist - radii[:, None]).min())


def time_grid(final_time: float, total: float, dt: float) -> FloatArray:
    """Steps of at most dt, with the plan's final time on the grid when it is inside.

    The reference's turn rate jumps to zero where the plan ends at rest, so no RK4 step may
    straddle that instant: [0, T] gets ceil(T / dt) equal steps, the rest steps of dt.
    """
    if total <= final_time:
        return np.linspace(0.0, total, max(1, math.ceil(total / dt - 1e-9)) + 1)
    head = np.linspace(0.0, final_time, max(1, math.ceil(final_time / dt - 1e-9)) + 1)
    extra = max(0, math.ceil((total - final_time) / dt - 1e-9))
    tail = final_time + dt * np.arange(1, extra + 1)
    return np.concatenate([head, tail])


def _saturate(
    v: float, omega: float, v_max: float | None, omega_max: float | None
) -> tuple[float, float, bool]:
    clipped = False
    if v_max is not None and abs(v) > v_max:
        v, clipped = math.copysign(v_max, v), True
    if omega_max is not None and abs(omega) > omega_max:
        omega, clipped = math.copysign(omega_max, omega), True
    return v, omega, clipped


def _reference(
    curve: BezierCurve | MonomialCurve | Phases, t: FloatArray, leaving: bool = False
) -> tuple[FloatArray, ...]:
    """Plan pose and inputs at times t; past the end it holds the final pose at rest.

    At t = T the inputs are the plan's own (the limit from before) unless ``leaving``, which
    takes the limit from after: zero, the pose held.
    """
    inside = np.minimum(t, curve.final_time)
    traj = curve.sample(inside) if isinstance(curve, Phases) else sample(curve, inside)
    after = t >= curve.final_time if leaving else t > curve.final_time
    v = np.where(after, 0.0, traj.v)
    omega = np.where(after, 0.0, traj.omega)
    return traj.x, traj.y, np.unwrap(traj.theta), v, omega


# --- validation ----------------------------------------------------------------------------


def curve_of_plan(plan: Any) -> BezierCurve | MonomialCurve | Phases:
    """The exact plan of a Plan JSON: its ``flat_outputs`` where they are given, otherwise its
    ``phases`` (a plan of several pieces or with turns in place has null flat outputs).

    Raises
    ------
    InvalidProblem
        On ``plan``, ``plan.flat_outputs`` or ``plan.phases`` (naming the phase and field),
        if the plan holds no sane curve.
    """
    if plan is None:
        plan = {}
    if not isinstance(plan, dict):
        raise InvalidProblem(FieldError("plan", "must be an object"))
    flat_outputs = plan.get("flat_outputs")
    if flat_outputs is None and plan.get("phases") is not None:
        final_time = plan.get("final_time")
        if isinstance(final_time, bool) or not isinstance(final_time, (int, float)):
            raise InvalidProblem(FieldError("plan.final_time", "field required (a number)"))
        return Phases.from_dicts(plan["phases"], float(final_time))
    if not isinstance(flat_outputs, dict):
        message = "field required (an object), or null with the plan's phases"
        raise InvalidProblem(FieldError("plan.flat_outputs", message))
    final_time = plan.get("final_time", flat_outputs.get("final_time"))
    raise_if_any(_final_time_conflicts(final_time, flat_outputs.get("final_time")))
    try:
        return curve_from_dict({**flat_outputs, "final_time": final_time})
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidProblem(FieldError("plan.flat_outputs", str(exc))) from None


def _final_time_conflicts(plan_time: Any, curve_time: Any) -> list[FieldError]:
    """A plan's final time against its flat outputs': the rollout would follow one and the
    caller may mean the other (a curve of 1000 s cut at 7.8 s, or held at rest from 7.8 s).

    Only two finite numbers are compared; anything else is the curve's check to name.
    """
    times = (plan_time, curve_time)
    if any(isinstance(t, bool) or not isinstance(t, (int, float)) for t in times):
        return []
    if not all(math.isfinite(t) for t in times):
        return []
    if abs(plan_time - curve_time) <= FINAL_TIME_RTOL * max(abs(plan_time), abs(curve_time)):
        return []
    agree = f"they must agree to a relative {FINAL_TIME_RTOL:g}"
    return [
        FieldError(
            "plan.final_time",
            f"{plan_time:g} s disagrees with plan.flat_outputs.final_time ({curve_time:g} s); "
            + agree,
        ),
        FieldError(
            "plan.flat_outputs.final_time",
            f"{curve_time:g} s disagrees with plan.final_time ({plan_time:g} s); " + agree,
        ),
    ]


def _fields_of(values: dict[str, Any]) -> dict[str, Any]:
    """The dataclass fields (but the curve) of a request read by :func:`planner.schema.read`."""
    error = values["initial_error"]
    return {
        "controller": FeedbackLinearization(**values["controller"]),
        "initial_error": (error["x"], error["y"], error["theta"]),
        "dt": values["dt"],
        "sample_time": values["sample_time"],
        "duration": values["duration"],
        "noise": Noise(**values["noise"]),
        "v_max": values["limits"]["v_max"],
        "omega_max": values["limits"]["omega_max"],
        "obstacles": tuple(Disc(**d) for d in values["obstacles"]),
        "robot_radius": values["robot_radius"],
    }


def _wire_view(r: RolloutRequest) -> dict[str, Any]:
    """The request in the contract's shape, but its plan, for :func:`planner.schema.read`."""
    return {
        "controller": {"epsilon": r.controller.epsilon, "gain": r.controller.gain},
        "initial_error": dict(zip(("x", "y", "theta"), r.initial_error, strict=True)),
        "dt": r.dt,
        "sample_time": r.sample_time,
        "duration": r.duration,
        "noise": asdict(r.noise),
        "limits": {"v_max": r.v_max, "omega_max": r.omega_max},
        "obstacles": [asdict(d) for d in r.obstacles],
        "robot_radius": r.robot_radius,
    }


def _conflicts(r: RolloutRequest) -> list[FieldError]:
    """Numbers valid one by one that do not go together, then the step budget."""
    errors = _step_conflicts(r) + _period_conflicts(r)
    if not errors:
        errors = _stiffness_conflicts(r)
    if not errors and r.steps > MAX_STEPS:
        errors.append(
            FieldError(
                "duration",
                f"the rollout would take {r.steps} steps; at most {MAX_STEPS} "
                "(raise dt or shorten duration)",
            )
        )
    return errors


def _step_conflicts(r: RolloutRequest) -> list[FieldError]:
    """dt against the plan's length, and the gain against RK4's stable range."""
    limit = MAX_DT_FRACTION * r.curve.final_time
    if r.dt > limit:
        message = (
            f"too large for the plan: at most {MAX_DT_FRACTION:g} x its final time ({limit:.4g} s)"
        )
        return [FieldError("dt", message)]
    if r.controller.gain * r.dt > MAX_GAIN_STEP:
        message = (
            f"gain x dt = {r.controller.gain * r.dt:.3g} is past RK4's stable range "
            f"(at most {MAX_GAIN_STEP:g}): lower the gain or dt"
        )
        return [FieldError("controller.gain", message)]
    return []


def _stiffness_conflicts(r: RolloutRequest) -> list[FieldError]:
    """epsilon against dt (or the controller's period) and the plan's speed.

    A small epsilon makes the heading's loop fast, K + |v| / epsilon (see
    :data:`MAX_HEADING_STEP`): past what the step can follow the error grows instead of
    decaying, with |omega| of order 1 / epsilon.
    """
    eps, gain = r.controller.epsilon, r.controller.gain
    t = np.linspace(0.0, r.curve.final_time, SPEED_SAMPLES)
    traj = r.curve.sample(t) if isinstance(r.curve, Phases) else sample(r.curve, t)
    speed = float(np.abs(traj.v).max())
    step, limit, name = r.dt, MAX_HEADING_STEP, "dt"
    if r.sample_time is not None and (gain + speed / eps) * r.sample_time > MAX_HEADING_HOLD:
        step, limit, name = r.sample_time, MAX_HEADING_HOLD, "sample_time"
    with np.errstate(over="ignore"):
        rate = gain + speed / eps
    if rate * step <= limit:
        return []
    stable = "RK4 is stable to about 2.8" if name == "dt" else "a held command, to 2"
    # gain x step <= MAX_GAIN_STEP < limit (checked before), so the least epsilon is finite.
    least = _round_up(speed / (limit / step - gain))
    message = (
        f"epsilon = {eps:.3g} m is too small for {name} = {step:.3g} s and the plan's speed "
        f"(|v| up to {speed:.3g} m/s): the heading settles at a rate K + |v| / epsilon = "
        f"{rate:.3g} 1/s, and rate x {name} = {rate * step:.3g} must be at most {limit:g} "
        f"({stable}); use epsilon >= {least:g} m, or a smaller {name}"
    )
    return [FieldError("controller.epsilon", message)]


def _round_up(value: float) -> float:
    """value rounded up to 3 significant digits: a bound that, as printed, still holds."""
    unit = 10.0 ** (math.floor(math.log10(value)) - 2)
    return math.ceil(value / unit * (1 - 1e-12)) * unit


def _period_conflicts(r: RolloutRequest) -> list[FieldError]:
    """A digital controller's period against dt and the gain."""
    if r.sample_time is None:
        return []
    if r.sample_time < r.dt:
        return [FieldError("sample_time", "must be >= dt")]
    if r.controller.gain * r.sample_time > MAX_GAIN_STEP:
        message = (
            f"gain x sample_time = {r.controller.gain * r.sample_time:.3g}: a held "
            f"command is unstable past {MAX_GAIN_STEP:g}"
        )
        return [FieldError("sample_time", message)]
    return []
