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
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from planner.curve import BezierCurve, MonomialCurve, curve_from_dict, sample
from planner.errors import FieldError, InvalidProblem
from planner.flat import wrap_angle
from planner.problem import MAX_OBSTACLES, Disc

FloatArray = NDArray[np.float64]

#: Most RK4 steps one rollout may take (duration / dt); the response holds every step.
MAX_STEPS = 50_000
#: dt may be at most this fraction of the plan's final time.
MAX_DT_FRACTION = 0.1
#: gain x dt (and gain x sample_time) at most this: the P error loop e' = -K e is stable
#: under RK4 up to K dt = 2.78 and under a zero-order hold up to K T = 2.
MAX_GAIN_STEP = 1.0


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

    epsilon: float = 0.1
    gain: float = 2.0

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

    position_std: float = 0.0
    heading_std: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class RolloutRequest:
    """A closed-loop simulation of a plan (the contract's Rollout request).

    Attributes
    ----------
    curve : BezierCurve or MonomialCurve
        The plan's exact flat outputs.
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

    curve: BezierCurve | MonomialCurve
    controller: FeedbackLinearization = field(default_factory=FeedbackLinearization)
    initial_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dt: float = 0.01
    sample_time: float | None = None
    duration: float | None = None
    noise: Noise = field(default_factory=Noise)
    v_max: float | None = None
    omega_max: float | None = None
    obstacles: tuple[Disc, ...] = ()
    robot_radius: float = 0.0

    def __post_init__(self) -> None:
        errors = _check(self)
        if errors:
            raise InvalidProblem(errors)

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
        """Build from the contract's Rollout request JSON; raises InvalidProblem."""
        return _parse(data)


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
    steps = t.size - 1
    # The reference at every step and midpoint, from the exact flat outputs.
    # One-sided at the plan's end: a step that starts at T already sees the held pose.
    ref_grid = _reference(request.curve, t)
    ref_start = _reference(request.curve, t[:-1], leaving=True)
    ref_mid = _reference(request.curve, 0.5 * (t[:-1] + t[1:]))

    def ref_at(k: int, where: str) -> ReferencePoint:
        if where == "start":
            return ReferencePoint(*(float(r[k]) for r in ref_start))
        source = ref_mid if where == "mid" else ref_grid
        return ReferencePoint(*(float(r[k]) for r in source))

    dx, dy, dtheta = request.initial_error
    state = np.zeros((3, steps + 1))
    state[:, 0] = (ref_grid[0][0] + dx, ref_grid[1][0] + dy, ref_grid[2][0] + dtheta)
    inputs = np.zeros((2, steps + 1))
    saturated = np.zeros(steps + 1, dtype=bool)
    rng = np.random.default_rng(request.noise.seed)
    noise = request.noise
    noisy = noise.position_std > 0 or noise.heading_std > 0
    hold_every = (
        None if request.sample_time is None else max(1, round(request.sample_time / request.dt))
    )
    held: tuple[float, float, bool] = (0.0, 0.0, False)

    def command(
        x: float, y: float, theta: float, ref: ReferencePoint, offset: tuple[float, float, float]
    ) -> tuple[float, float, bool]:
        v, omega = law(x + offset[0], y + offset[1], theta + offset[2], ref)
        return _saturate(v, omega, request.v_max, request.omega_max)

    for k in range(steps):
        h = t[k + 1] - t[k]
        offset = (
            (
                rng.normal(0, noise.position_std),
                rng.normal(0, noise.position_std),
                rng.normal(0, noise.heading_std),
            )
            if noisy
            else (0.0, 0.0, 0.0)
        )
        x, y, theta = state[:, k]
        if hold_every is not None and k % hold_every == 0:
            held = command(x, y, theta, ref_at(k, "start"), offset)  # sample, hold until next
        # RK4 on x' = v cos theta, y' = v sin theta, theta' = omega.
        slopes: list[tuple[float, float, float]] = []
        probe = (x, y, theta)
        stages = ((0.0, k, "start"), (0.5, k, "mid"), (0.5, k, "mid"), (1.0, k + 1, "end"))
        for stage, (frac, index, where) in enumerate(stages):
            if stage > 0:
                prev = slopes[-1]
                probe = (x + frac * h * prev[0], y + frac * h * prev[1], theta + frac * h * prev[2])
            if hold_every is None:
                v, omega, clipped = command(*probe, ref_at(index, where), offset)
            else:
                v, omega, clipped = held
            if stage == 0:
                inputs[:, k] = (v, omega)
                saturated[k] = clipped
            slopes.append((v * math.cos(probe[2]), v * math.sin(probe[2]), omega))
        for i in range(3):
            state[i, k + 1] = state[i, k] + h / 6 * (
                slopes[0][i] + 2 * slopes[1][i] + 2 * slopes[2][i] + slopes[3][i]
            )
    inputs[:, -1] = inputs[:, -2]
    saturated[-1] = saturated[-2]
    reference = np.stack(ref_grid)
    eps = request.controller.epsilon
    px = state[0] + eps * np.cos(state[2])
    py = state[1] + eps * np.sin(state[2])
    rpx = reference[0] + eps * np.cos(reference[2])
    rpy = reference[1] + eps * np.sin(reference[2])
    p_error = np.hypot(rpx - px, rpy - py)
    heading_error = wrap_angle(state[2] - reference[2])
    metrics: dict[str, float | None] = {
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
    if request.obstacles:
        radii = np.array([d.radius + request.robot_radius for d in request.obstacles])
        centres = np.array([[d.x, d.y] for d in request.obstacles])
        dist = np.hypot(state[0][None] - centres[:, :1], state[1][None] - centres[:, 1:])
        metrics["min_clearance"] = float((dist - radii[:, None]).min())
    state[2] = wrap_angle(state[2])
    reference[2] = wrap_angle(reference[2])
    return Rollout(t, state, reference, inputs, p_error, saturated, metrics)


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
    curve: BezierCurve | MonomialCurve, t: FloatArray, leaving: bool = False
) -> tuple[FloatArray, ...]:
    """Plan pose and inputs at times t; past the end it holds the final pose at rest.

    At t = T the inputs are the plan's own (the limit from before) unless ``leaving``, which
    takes the limit from after: zero, the pose held.
    """
    inside = np.minimum(t, curve.final_time)
    traj = sample(curve, inside)
    after = t >= curve.final_time if leaving else t > curve.final_time
    v = np.where(after, 0.0, traj.v)
    omega = np.where(after, 0.0, traj.omega)
    return traj.x, traj.y, np.unwrap(traj.theta), v, omega


# --- validation ----------------------------------------------------------------------------


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check(r: RolloutRequest) -> list[FieldError]:
    errors: list[FieldError] = []

    def fail(path: str, message: str) -> None:
        errors.append(FieldError(path, message))

    c = r.controller
    if not _finite(c.epsilon):
        fail("controller.epsilon", "must be a finite number")
    elif c.epsilon <= 0:
        fail("controller.epsilon", "must be > 0 (P must lie ahead of the wheel point)")
    if not _finite(c.gain):
        fail("controller.gain", "must be a finite number")
    elif c.gain < 0:
        fail("controller.gain", "must be >= 0")
    for i, name in enumerate(("x", "y", "theta")):
        if not _finite(r.initial_error[i]):
            fail(f"initial_error.{name}", "must be a finite number")
    final_time = r.curve.final_time
    if not _finite(r.dt):
        fail("dt", "must be a finite number")
    elif r.dt <= 0:
        fail("dt", "must be > 0")
    elif r.dt > MAX_DT_FRACTION * final_time:
        fail(
            "dt",
            f"too large for the plan: at most {MAX_DT_FRACTION:g} x its final time "
            f"({MAX_DT_FRACTION * final_time:.4g} s)",
        )
    elif _finite(c.gain) and c.gain * r.dt > MAX_GAIN_STEP:
        fail(
            "controller.gain",
            f"gain x dt = {c.gain * r.dt:.3g} is past RK4's stable range "
            f"(at most {MAX_GAIN_STEP:g}): lower the gain or dt",
        )
    if r.sample_time is not None:
        if not _finite(r.sample_time):
            fail("sample_time", "must be a finite number or null")
        elif _finite(r.dt) and r.dt > 0 and r.sample_time < r.dt:
            fail("sample_time", "must be >= dt")
        elif _finite(c.gain) and c.gain * r.sample_time > MAX_GAIN_STEP:
            fail(
                "sample_time",
                f"gain x sample_time = {c.gain * r.sample_time:.3g}: a held "
                f"command is unstable past {MAX_GAIN_STEP:g}",
            )
    if r.duration is not None:
        if not _finite(r.duration):
            fail("duration", "must be a finite number or null")
        elif r.duration <= 0:
            fail("duration", "must be > 0")
    for name in ("position_std", "heading_std"):
        value = getattr(r.noise, name)
        if not _finite(value):
            fail(f"noise.{name}", "must be a finite number")
        elif value < 0:
            fail(f"noise.{name}", "must be >= 0")
    if isinstance(r.noise.seed, bool) or not isinstance(r.noise.seed, int) or r.noise.seed < 0:
        fail("noise.seed", "must be a non-negative integer")
    for name in ("v_max", "omega_max"):
        value = getattr(r, name)
        if value is None:
            continue
        if not _finite(value):
            fail(f"limits.{name}", "must be a finite number or null")
        elif value <= 0:
            fail(f"limits.{name}", "must be > 0 (null means no limit)")
    if len(r.obstacles) > MAX_OBSTACLES:
        fail("obstacles", f"at most {MAX_OBSTACLES} discs")
    for i, d in enumerate(r.obstacles[:MAX_OBSTACLES]):
        for key in ("x", "y", "radius"):
            if not _finite(getattr(d, key)):
                fail(f"obstacles.{i}.{key}", "must be a finite number")
        if _finite(d.radius) and d.radius <= 0:
            fail(f"obstacles.{i}.radius", "must be > 0")
    if not _finite(r.robot_radius) or r.robot_radius < 0:
        fail("robot_radius", "must be a finite number >= 0")
    if not errors and r.steps > MAX_STEPS:
        fail(
            "duration",
            f"the rollout would take {r.steps} steps; at most {MAX_STEPS} "
            "(raise dt or shorten duration)",
        )
    return errors


def _parse(data: Any) -> RolloutRequest:
    errors: list[FieldError] = []

    def obj(value: Any, path: str) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            errors.append(FieldError(path, "must be an object"))
            return {}
        return value

    def num(source: dict[str, Any], key: str, path: str, default: Any) -> Any:
        value = source.get(key, default)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            errors.append(FieldError(path, "must be a number"))
            return default if default is not None else math.nan
        try:
            return float(value)
        except OverflowError:
            errors.append(FieldError(path, "must be a finite number"))
            return default if default is not None else math.nan

    top = obj(data, "body")
    known = {
        "plan",
        "controller",
        "initial_error",
        "dt",
        "sample_time",
        "duration",
        "noise",
        "limits",
        "obstacles",
        "robot_radius",
        "timeout_s",
    }
    for key in top:
        if key not in known:
            errors.append(FieldError(key, "unknown field"))
    plan_obj = obj(top.get("plan"), "plan")
    curve = None
    if "plan" not in top:
        errors.append(FieldError("plan", "field required"))
    else:
        flat_outputs = plan_obj.get("flat_outputs")
        if not isinstance(flat_outputs, dict):
            errors.append(FieldError("plan.flat_outputs", "field required (an object)"))
        else:
            try:
                curve = curve_from_dict(
                    {
                        **flat_outputs,
                        "final_time": plan_obj.get("final_time", flat_outputs.get("final_time")),
                    }
                )
            except (KeyError, TypeError, ValueError) as exc:
                errors.append(FieldError("plan.flat_outputs", str(exc)))
    ctrl = obj(top.get("controller"), "controller")
    init = obj(top.get("initial_error"), "initial_error")
    noise = obj(top.get("noise"), "noise")
    limits = obj(top.get("limits"), "limits")
    discs = []
    raw = top.get("obstacles") or []
    if not isinstance(raw, list):
        errors.append(FieldError("obstacles", "must be a list"))
        raw = []
    for i, item in enumerate(raw[: MAX_OBSTACLES + 1]):
        d = obj(item, f"obstacles.{i}")
        discs.append(
            Disc(
                num(d, "x", f"obstacles.{i}.x", math.nan),
                num(d, "y", f"obstacles.{i}.y", math.nan),
                num(d, "radius", f"obstacles.{i}.radius", math.nan),
            )
        )
    seed = noise.get("seed", 0)
    if isinstance(seed, float) and seed.is_integer():
        seed = int(seed)
    fields = {
        "controller": FeedbackLinearization(
            num(ctrl, "epsilon", "controller.epsilon", 0.1),
            num(ctrl, "gain", "controller.gain", 2.0),
        ),
        "initial_error": (
            num(init, "x", "initial_error.x", 0.0),
            num(init, "y", "initial_error.y", 0.0),
            num(init, "theta", "initial_error.theta", 0.0),
        ),
        "dt": num(top, "dt", "dt", 0.01),
        "sample_time": num(top, "sample_time", "sample_time", None),
        "duration": num(top, "duration", "duration", None),
        "noise": Noise(
            num(noise, "position_std", "noise.position_std", 0.0),
            num(noise, "heading_std", "noise.heading_std", 0.0),
            seed,
        ),
        "v_max": num(limits, "v_max", "limits.v_max", None),
        "omega_max": num(limits, "omega_max", "limits.omega_max", None),
        "obstacles": tuple(discs),
        "robot_radius": num(top, "robot_radius", "robot_radius", 0.0),
    }
    if errors or curve is None:
        raise InvalidProblem(errors or [FieldError("plan", "invalid plan")])
    return RolloutRequest(curve=curve, **fields)
