"""Writing a plan's sampled trajectory in formats other tools read.

Each function takes the contract's Plan JSON (``Plan.to_dict()``, or a plan read back from a
file or the service) and returns text. Numbers are written with 17 significant digits, so
they read back exactly.

- ``csv``: header ``t,x,y,theta,v,omega``; s, m, m, rad, m/s, rad/s.
- ``tum``: the TUM RGB-D trajectory format, ``timestamp tx ty tz qx qy qz qw`` a line,
  separated by spaces, ``#`` for comments; z = 0 and the yaw as a unit quaternion.
- ``ros``: JSON in ROS 2 message shapes, a header and timed points (see :func:`to_ros`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

FORMATS = ("json", "csv", "tum", "ros")
COLUMNS = ("t", "x", "y", "theta", "v", "omega")


def _number(value: float) -> str:
    return f"{value:.17g}"


def _columns(trajectory: Mapping[str, Sequence[float]], names: Sequence[str]) -> list[list[float]]:
    return [[float(value) for value in trajectory[name]] for name in names]


def yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    """The unit quaternion ``(qx, qy, qz, qw)`` of a rotation by ``theta`` (rad) about z.

    .. math:: q = (0, 0, \\sin(\\theta/2), \\cos(\\theta/2))
    """
    return 0.0, 0.0, math.sin(0.5 * theta), math.cos(0.5 * theta)


def to_csv(trajectory: Mapping[str, Sequence[float]]) -> str:
    """Rows ``t,x,y,theta,v,omega`` under that header (s, m, m, rad, m/s, rad/s)."""
    rows = zip(*_columns(trajectory, COLUMNS), strict=True)
    lines = [",".join(COLUMNS), *(",".join(_number(v) for v in row) for row in rows)]
    return "\n".join(lines) + "\n"


def to_tum(trajectory: Mapping[str, Sequence[float]]) -> str:
    """Lines ``timestamp tx ty tz qx qy qz qw``: s, m, and the heading as a quaternion."""
    t, x, y, theta = _columns(trajectory, ("t", "x", "y", "theta"))
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    for ti, xi, yi, th in zip(t, x, y, theta, strict=True):
        fields = (ti, xi, yi, 0.0, *yaw_quaternion(th))
        lines.append(" ".join(_number(v) for v in fields))
    return "\n".join(lines) + "\n"


def _duration(seconds: float) -> dict[str, int]:
    """A ``builtin_interfaces/Duration``: whole seconds and nanoseconds in [0, 1e9)."""
    nanoseconds = round(seconds * 1e9)
    return {"sec": nanoseconds // 1_000_000_000, "nanosec": nanoseconds % 1_000_000_000}


def to_ros(trajectory: Mapping[str, Sequence[float]], frame_id: str = "map") -> dict[str, Any]:
    """A trajectory as JSON in ROS 2 message shapes.

    ``{"header": {"stamp", "frame_id"}, "points": [...]}`` (a ``std_msgs/Header`` and a list of
    points shaped like ``trajectory_msgs/MultiDOFJointTrajectoryPoint`` for one body, with
    the names of ``nav_msgs``: ``pose`` and ``twist``); each point has
    ``time_from_start`` (``{"sec", "nanosec"}``), ``pose`` (``position`` in m, ``orientation``
    the yaw quaternion) and ``twist`` in the body frame (``linear.x = v`` in m/s,
    ``angular.z = omega`` in rad/s, the rest 0).
    """
    t, x, y, theta, v, omega = _columns(trajectory, COLUMNS)
    points = []
    for ti, xi, yi, th, vi, wi in zip(t, x, y, theta, v, omega, strict=True):
        qx, qy, qz, qw = yaw_quaternion(th)
        points.append(
            {
                "time_from_start": _duration(ti),
                "pose": {
                    "position": {"x": xi, "y": yi, "z": 0.0},
                    "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
                },
                "twist": {
                    "linear": {"x": vi, "y": 0.0, "z": 0.0},
                    "angular": {"x": 0.0, "y": 0.0, "z": wi},
                },
            }
        )
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame_id}, "points": points}


def render(document: Mapping[str, Any], fmt: str, frame_id: str = "map") -> str:
    """A Plan (or Rollout) JSON document as text in format ``fmt`` (one of :data:`FORMATS`).

    The trajectory written is ``document["trajectory"]``.
    """
    if fmt == "json":
        return json.dumps(document, indent=2) + "\n"
    trajectory = document["trajectory"]
    if fmt == "csv":
        return to_csv(trajectory)
    if fmt == "tum":
        return to_tum(trajectory)
    if fmt == "ros":
        return json.dumps(to_ros(trajectory, frame_id), indent=2) + "\n"
    raise ValueError(f"unknown format {fmt!r}; expected one of {', '.join(FORMATS)}")
