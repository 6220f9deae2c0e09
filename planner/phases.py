"""A plan as phases: drive pieces of flat outputs, and turns in place at rest.

A unicycle plan of one polynomial is one :class:`Drive`. A plan that stops somewhere (to turn
in place, or at a corner of a route) is a sequence of phases that tile ``[0, T_f]``:

- :class:`Drive`: one flat-output curve (:mod:`planner.curve`) over its own time
  ``[0, duration]``, shifted to start at ``start_time``;
- :class:`Turn`: the robot stands at ``(x, y)`` while its heading follows
  :math:`\\theta(t) = \\sum_k \\theta_k B_{k,n}(\\tau)`,
  :math:`\\tau = (t - t_0) / d`, so that :math:`v = 0` and :math:`\\omega = \\theta'(\\tau)/d`.

Consecutive drives join C2 (position, velocity and acceleration continuous). A turn joins a
drive only where the drive is at rest, and its heading there is the drive's heading at rest.
These are the contract's ``phases`` (``../shared/CONTRACT.md``); :meth:`Phases.from_dicts`
reads them from untrusted JSON and checks the tiling and the joins.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner import bezier, flat
from planner.curve import BezierCurve, MonomialCurve, curve_from_dict, sample, sample_normalised
from planner.errors import FieldError, InvalidProblem
from planner.schema import MAX_COEFFICIENTS, MAX_PHASES, Number, number_error

FloatArray = NDArray[np.float64]

#: Joins and tiling must hold to this, relative to the plan's scale (m, s, rad).
JOIN_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Drive:
    """A piece of flat outputs.

    Attributes
    ----------
    start_time : float
        When the piece begins, s from the plan's start.
    curve : BezierCurve or MonomialCurve
        The piece in its own time, ``[0, curve.final_time]`` s.
    """

    start_time: float
    curve: BezierCurve | MonomialCurve

    kind = "drive"

    @property
    def duration(self) -> float:
        return float(self.curve.final_time)

    @property
    def end_time(self) -> float:
        return self.start_time + self.duration

    def sample(self, t: FloatArray) -> flat.UnicycleTrajectory:
        """State and input at plan times t (s) within the piece."""
        return sample(self.curve, t - self.start_time)

    def sample_normalised(self, tau: FloatArray) -> flat.UnicycleTrajectory:
        """State and input at t = start_time + tau duration (tau in [0, 1]): the same
        tau grid for every phase, whose Bernstein bases are cached."""
        return sample_normalised(self.curve, tau)

    def to_dict(self) -> dict[str, Any]:
        flat_outputs = self.curve.to_dict()
        return {
            "kind": "drive",
            "start_time": self.start_time,
            "end_time": self.end_time,
            "basis": flat_outputs["basis"],
            "x": flat_outputs["x"],
            "y": flat_outputs["y"],
        }


@dataclass(frozen=True)
class Turn:
    """A turn in place at rest.

    Attributes
    ----------
    start_time, duration : float
        When it begins (s from the plan's start) and how long it takes (s, > 0).
    x, y : float
        Where the robot stands, m.
    theta : ndarray, shape (n + 1,)
        Bernstein coefficients of the heading in :math:`\\tau`, rad (unwrapped).
    """

    start_time: float
    duration: float
    x: float
    y: float
    theta: FloatArray

    kind = "turn"

    @property
    def end_time(self) -> float:
        return self.start_time + self.duration

    def heading(self, tau: ArrayLike, derivatives: int = 1) -> FloatArray:
        """theta and its tau-derivatives at tau, shape (derivatives + 1, N)."""
        points = np.asarray(self.theta, dtype=float)[:, None]
        return bezier.evaluate(points, np.atleast_1d(tau), derivatives)[:, :, 0]

    def sample(self, t: FloatArray) -> flat.UnicycleTrajectory:
        """State and input at plan times t (s) within the turn."""
        return self.sample_normalised(np.clip((t - self.start_time) / self.duration, 0.0, 1.0))

    def sample_normalised(self, tau: FloatArray) -> flat.UnicycleTrajectory:
        """State and input at t = start_time + tau duration (tau in [0, 1])."""
        theta, rate = self.heading(tau)
        zero = np.zeros(tau.size)
        return flat.UnicycleTrajectory(
            x=np.full(tau.size, self.x),
            y=np.full(tau.size, self.y),
            theta=flat.wrap_angle(theta),
            v=zero,
            omega=rate / self.duration,
            accel=zero.copy(),
        )

    def turn_integral(self) -> float:
        """:math:`\\int \\omega^2 dt = \\int_0^1 \\theta'(\\tau)^2 d\\tau / d`, exact."""
        n = self.theta.size - 1
        if n == 0:
            return 0.0
        rate = n * np.diff(np.asarray(self.theta, dtype=float))  # theta' in Bernstein form
        return float(rate @ bezier.gram_matrix(n - 1) @ rate) / self.duration

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "turn",
            "start_time": self.start_time,
            "end_time": self.end_time,
            "x": self.x,
            "y": self.y,
            "basis": "bezier",
            "theta": [float(v) for v in self.theta],
        }


Phase = Drive | Turn


@dataclass(frozen=True)
class Phases:
    """Phases that tile ``[0, final_time]`` in time order (see the module docstring)."""

    items: tuple[Phase, ...]

    @classmethod
    def of(cls, curve: BezierCurve | MonomialCurve) -> Phases:
        """A plan of one piece."""
        return cls((Drive(0.0, curve),))

    @property
    def final_time(self) -> float:
        return float(self.items[-1].end_time)

    @property
    def single_curve(self) -> BezierCurve | MonomialCurve | None:
        """The curve of a plan of one drive piece; None for any other plan."""
        only = self.items[0]
        return only.curve if len(self.items) == 1 and isinstance(only, Drive) else None

    @property
    def drives(self) -> list[Drive]:
        return [p for p in self.items if isinstance(p, Drive)]

    @property
    def turns(self) -> list[Turn]:
        return [p for p in self.items if isinstance(p, Turn)]

    def sample(self, t: ArrayLike) -> flat.UnicycleTrajectory:
        """State and input at plan times t (s), each from the phase that holds it (the later
        one at a join; times past either end read the end)."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.final_time)
        if len(self.items) == 1:
            return self.items[0].sample(t)
        starts = np.array([p.start_time for p in self.items[1:]])
        which = np.searchsorted(starts, t, side="right")
        parts = [np.flatnonzero(which == k) for k in range(len(self.items))]
        fields = {f.name: np.empty(t.size) for f in dataclasses.fields(flat.UnicycleTrajectory)}
        for phase, index in zip(self.items, parts, strict=True):
            if index.size:
                piece = phase.sample(t[index])
                for name in fields:
                    fields[name][index] = getattr(piece, name)
        return flat.UnicycleTrajectory(**fields)

    def to_dicts(self) -> list[dict[str, Any]]:
        return [p.to_dict() for p in self.items]

    @classmethod
    def from_dicts(cls, data: Any, final_time: float, path: str = "plan.phases") -> Phases:
        """Read the contract's ``phases`` from untrusted JSON and check tiling and joins.

        Raises
        ------
        InvalidProblem
            Naming the field (``plan.phases.2.x``, ``plan.phases.1.start_time``, ...).
        """
        if not isinstance(data, list) or not data:
            raise InvalidProblem([FieldError(path, "must be a non-empty list of phases")])
        if len(data) > MAX_PHASES:
            raise InvalidProblem([FieldError(path, f"at most {MAX_PHASES} phases")])
        items = tuple(_phase_from_dict(item, f"{path}.{i}") for i, item in enumerate(data))
        errors = _tiling_errors(items, final_time, path) or _join_errors(items, path)
        if errors:
            raise InvalidProblem(errors)
        return cls(items)


#: A phase's numbers: any finite number, read by the wire schema's own rule.
_NUMBER = Number()


def _number(obj: dict[str, Any], key: str, path: str) -> float:
    message = number_error(_NUMBER, obj.get(key))
    if message:
        raise InvalidProblem([FieldError(f"{path}.{key}", message)])
    return float(obj[key])


def _phase_from_dict(item: Any, path: str) -> Phase:
    if not isinstance(item, dict):
        raise InvalidProblem([FieldError(path, "must be an object")])
    kind = item.get("kind")
    start, end = _number(item, "start_time", path), _number(item, "end_time", path)
    if not end > start:
        raise InvalidProblem([FieldError(f"{path}.end_time", "must be > start_time")])
    if kind == "drive":
        try:
            curve = curve_from_dict({**item, "final_time": end - start})
        except ValueError as exc:
            message = str(exc).removeprefix("flat_outputs").lstrip(".: ")
            raise InvalidProblem([FieldError(path, message)]) from None
        return Drive(start, curve)
    if kind == "turn":
        if item.get("basis", "bezier") != "bezier":
            raise InvalidProblem([FieldError(f"{path}.basis", 'a turn\'s basis is "bezier"')])
        theta = item.get("theta")
        if not isinstance(theta, list) or not 0 < len(theta) <= MAX_COEFFICIENTS:
            message = f"must be a list of 1 to {MAX_COEFFICIENTS} numbers"
            raise InvalidProblem([FieldError(f"{path}.theta", message)])
        values = {str(k): v for k, v in enumerate(theta)}
        coefficients = np.array([_number(values, str(k), f"{path}.theta") for k in values])
        x, y = _number(item, "x", path), _number(item, "y", path)
        return Turn(start, end - start, x, y, coefficients)
    raise InvalidProblem([FieldError(f"{path}.kind", 'must be "drive" or "turn"')])


def _tiling_errors(items: Sequence[Phase], final_time: float, path: str) -> list[FieldError]:
    tolerance = JOIN_TOLERANCE * max(1.0, final_time)
    if abs(items[0].start_time) > tolerance:
        return [FieldError(f"{path}.0.start_time", "the first phase must start at 0")]
    for i in range(1, len(items)):
        if abs(items[i].start_time - items[i - 1].end_time) > tolerance:
            message = f"must equal phase {i - 1}'s end_time: the phases tile [0, final_time]"
            return [FieldError(f"{path}.{i}.start_time", message)]
    if abs(items[-1].end_time - final_time) > tolerance:
        message = f"the last phase must end at the plan's final_time ({final_time:g} s)"
        return [FieldError(f"{path}.{len(items) - 1}.end_time", message)]
    return []


def _ends(phase: Phase, at_end: bool) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Position, velocity, acceleration (physical time) and heading at one end of a phase."""
    t = np.array([phase.end_time if at_end else phase.start_time])
    state = phase.sample(t)
    if isinstance(phase, Turn):
        zero = np.zeros(2)
        return np.array([phase.x, phase.y]), zero, zero, float(state.theta[0])
    local = np.array([phase.duration if at_end else 0.0])
    flag = phase.curve.flag(local, 2)[:, :, 0]  # (2, 3): x, y and their derivatives
    return flag[:, 0], flag[:, 1], flag[:, 2], float(state.theta[0])


def _join_errors(items: Sequence[Phase], path: str) -> list[FieldError]:
    """C2 between drives; a turn meets a drive at rest, at its position and heading."""
    errors: list[FieldError] = []
    starts = [p.sample(np.array([p.start_time])) for p in items]
    scale = max(1.0, *(max(abs(s.x[0]), abs(s.y[0])) for s in starts))
    for i in range(1, len(items)):
        before, after = items[i - 1], items[i]
        p0, v0, a0, h0 = _ends(before, True)
        p1, v1, a1, h1 = _ends(after, False)
        where = f"{path}.{i}"
        tol = JOIN_TOLERANCE * scale
        if np.abs(p0 - p1).max() > tol:
            errors.append(FieldError(where, f"must start where phase {i - 1} ends"))
        elif isinstance(before, Drive) and isinstance(after, Drive):
            speed = max(1.0, float(np.abs(v0).max()), float(np.abs(a0).max()))
            if np.abs(v0 - v1).max() > tol * speed or np.abs(a0 - a1).max() > tol * speed:
                message = f"must join phase {i - 1} with continuous velocity and acceleration"
                errors.append(FieldError(where, message))
        else:
            drive_speed = float(np.abs(v0 if isinstance(before, Drive) else v1).max())
            if drive_speed > tol:
                message = "a turn in place must meet a drive piece where it is at rest"
                errors.append(FieldError(where, message))
            elif abs(math.remainder(h0 - h1, 2 * math.pi)) > JOIN_TOLERANCE:
                message = f"must start at the heading phase {i - 1} ends with"
                errors.append(FieldError(where, message))
    return errors
