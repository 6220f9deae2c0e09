"""The flat model of the unicycle (Exercise 3.1), forward motion only.

The unicycle

.. math:: \\dot x = v \\cos\\theta, \\quad \\dot y = v \\sin\\theta, \\quad \\dot\\theta = \\omega

is flat with outputs :math:`z_1 = x`, :math:`z_2 = y`. A *flag* holds each flat output with
its time derivatives: ``zflag[i, j]`` is the j-th derivative of :math:`z_{i+1}` (units
m/s^j), shape ``(2, k, N)`` for k derivatives (0..k-1) at N instants, as in python-control's
``flatsys``. :func:`forward` maps a state and input to the flag, :func:`reverse` maps a flag
back. For v >= 0:

.. math::
    \\theta = \\operatorname{atan2}(\\dot z_2, \\dot z_1), \\quad
    v = \\sqrt{\\dot z_1^2 + \\dot z_2^2}, \\quad
    \\omega = \\frac{\\dot z_1 \\ddot z_2 - \\ddot z_1 \\dot z_2}{\\dot z_1^2 + \\dot z_2^2}.

The seed writes ``v = sqrt(z1' + z2')`` and divides omega by ``z1' + z2'``: the squares are
missing there. Its piecewise arctan for theta is atan2 written out by hand.

At rest (v = 0) theta and omega are 0/0. :func:`reverse` returns their one-sided limits, from
the first non-zero derivative: leaving rest (``side="after"``),
:math:`\\theta(0^+) = \\operatorname{atan2}(\\ddot z_2, \\ddot z_1)` and
:math:`\\omega(0^+) = (\\ddot z_1 \\dddot z_2 - \\ddot z_2 \\dddot z_1) / (2 |\\ddot z|^2)`;
arriving at rest (``side="before"``) the heading is that of :math:`-\\ddot z`, because the
robot decelerates, and omega has the same formula.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Speeds below this (m/s, relative to the flag's scale) count as rest.
REST_TOLERANCE = 1e-9


@dataclass(frozen=True)
class UnicycleTrajectory:
    """States and inputs of the unicycle at N instants; every field has shape (N,).

    Attributes
    ----------
    x, y : ndarray
        Position of the wheel contact point, m.
    theta : ndarray
        Heading, rad, in (-pi, pi].
    v : ndarray
        Forward speed, m/s, >= 0.
    omega : ndarray
        Turn rate, rad/s.
    accel : ndarray
        dv/dt, m/s^2.
    """

    x: FloatArray
    y: FloatArray
    theta: FloatArray
    v: FloatArray
    omega: FloatArray
    accel: FloatArray


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Map angles (rad) to (-pi, pi]."""
    a = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return wrapped


def forward(
    x: ArrayLike,
    y: ArrayLike,
    theta: ArrayLike,
    v: ArrayLike,
    omega: ArrayLike,
    accel: ArrayLike = 0.0,
) -> FloatArray:
    """Flag of the flat outputs, up to the second derivative, from state and input.

    Parameters
    ----------
    x, y : array_like, shape (N,)
        Position, m.
    theta : array_like
        Heading, rad.
    v : array_like
        Forward speed, m/s (>= 0).
    omega : array_like
        Turn rate, rad/s.
    accel : array_like
        dv/dt, m/s^2.

    Returns
    -------
    ndarray, shape (2, 3, N)
        :math:`\\dot z = v e`, :math:`\\ddot z = \\dot v e + v \\omega e^\\perp` with
        :math:`e = (\\cos\\theta, \\sin\\theta)`.
    """
    x, y, theta, v, omega, accel = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(a, dtype=float)) for a in (x, y, theta, v, omega, accel))
    )
    if np.any(v < 0):
        raise ValueError("v must be >= 0: the flat model is for forward motion only")
    c, s = np.cos(theta), np.sin(theta)
    z1 = np.stack([x, v * c, accel * c - v * omega * s])
    z2 = np.stack([y, v * s, accel * s + v * omega * c])
    return np.stack([z1, z2])


def reverse(
    zflag: ArrayLike, side: Literal["after", "before"] | FloatArray = "after"
) -> UnicycleTrajectory:
    """State and input from a flag, with the limits at rest.

    Parameters
    ----------
    zflag : array_like, shape (2, k, N)
        Flat outputs and time derivatives; k >= 3 for headings at rest, k >= 4 for omega at
        rest. Missing orders are taken as zero.
    side : {"after", "before"} or bool ndarray of shape (N,)
        Which one-sided limit to take where the robot is at rest: leaving rest (``"after"``,
        t -> t0+) or arriving (``"before"``). An array gives, per instant, True for "before".

    Returns
    -------
    UnicycleTrajectory
    """
    flag = _padded_flag(zflag)
    d1, d2, d3 = flag[:, 1], flag[:, 2], flag[:, 3]

    speed2 = np.sum(d1 * d1, axis=0)
    v = np.sqrt(speed2)
    scale = np.maximum(1.0, np.max(np.abs(flag[:, 1:3]), initial=0.0))
    rest = v <= REST_TOLERANCE * scale
    moving = ~rest
    if isinstance(side, str):
        before = np.full(v.shape, side == "before")
    else:
        before = np.broadcast_to(np.asarray(side, dtype=bool), v.shape)

    theta = np.zeros_like(v)
    omega = np.zeros_like(v)
    accel = np.zeros_like(v)
    cross12 = d1[0] * d2[1] - d1[1] * d2[0]
    theta[moving] = np.arctan2(d1[1, moving], d1[0, moving])
    omega[moving] = cross12[moving] / speed2[moving]
    accel[moving] = np.sum(d1[:, moving] * d2[:, moving], axis=0) / v[moving]

    if np.any(rest):
        _fill_rest_limits(theta, omega, accel, d2[:, rest], d3[:, rest], rest, before, scale)
    return UnicycleTrajectory(
        x=flag[0, 0].copy(),
        y=flag[1, 0].copy(),
        theta=wrap_angle(theta),
        v=v,
        omega=omega,
        accel=accel,
    )


def _padded_flag(zflag: ArrayLike) -> FloatArray:
    """The flag as shape (2, k, N) with k >= 4, the missing orders zero."""
    flag = np.asarray(zflag, dtype=float)
    if flag.ndim == 2:
        flag = flag[:, :, None]
    k = flag.shape[1]
    if k < 4:
        pad = np.zeros((2, 4 - k, flag.shape[2]))
        flag = np.concatenate([flag, pad], axis=1)
    return flag


def _fill_rest_limits(
    theta: FloatArray,
    omega: FloatArray,
    accel: FloatArray,
    a2: FloatArray,
    a3: FloatArray,
    rest: NDArray[np.bool_],
    before: NDArray[np.bool_],
    scale: float,
) -> None:
    """Write the one-sided limits of heading, omega and dv/dt where the robot is at rest.

    ``a2`` and ``a3`` are z'' and z''' at the instants ``rest`` picks; ``before`` tells, per
    instant, whether the limit is the one arriving at rest rather than leaving it.
    """
    # Leaving rest z' ~ z'' t, arriving z' ~ -z'' (T - t): the heading follows +-z''.
    sign = np.where(before, -1.0, 1.0)[rest]
    norm2 = np.sum(a2 * a2, axis=0)
    theta[rest] = np.arctan2(sign * a2[1], sign * a2[0])
    accel[rest] = sign * np.sqrt(norm2)  # +|z''| leaving rest, -|z''| arriving
    with np.errstate(divide="ignore", invalid="ignore"):
        # omega(0+) = (z1'' z2''' - z2'' z1''') / (2 |z''|^2)
        lim = (a2[0] * a3[1] - a2[1] * a3[0]) / (2.0 * norm2)
    # If z'' vanishes too, the heading follows z''' (same sign on both sides); omega is
    # then left at 0, a case the planners exclude by keeping z'' away from zero at rest.
    flat2 = norm2 <= (REST_TOLERANCE * scale) ** 2
    theta_rest = theta[rest]
    theta_rest[flat2] = np.arctan2(a3[1, flat2], a3[0, flat2])
    theta[rest] = theta_rest
    omega[rest] = np.where(flat2, 0.0, lim)
