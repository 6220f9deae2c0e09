"""Flat-output curves: the exact polynomials a plan is made of.

Each curve maps physical time t in [0, T] (s) to the flat outputs (x, y) in m and gives their
time derivatives as a flag (see :mod:`planner.flat`). Two families:

- :class:`BezierCurve`, ``basis = "bezier"``: :math:`z(t) = \\sum_k P_k B_{k,n}(t / T)`;
- :class:`MonomialCurve`, ``basis = "monomial"``: :math:`z(t) = \\sum_k c_k t^k`, one
  coefficient list per output, so x and y may have different degrees (the seed's quartic and
  cubic).

Both convert to Bezier form, which is what clearance certification works on.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import comb
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner import bezier, flat
from planner.schema import MAX_COEFFICIENTS, MAX_TIME

FloatArray = NDArray[np.float64]

#: A curve from outside must stay within +-this (m) of the origin.
MAX_EXTENT = 1e6


class FlatCurve(Protocol):
    """What every flat-output curve offers."""

    final_time: float

    @property
    def basis(self) -> str: ...

    def flag(self, t: ArrayLike, derivatives: int = 3) -> FloatArray:
        """Flag of shape (2, derivatives + 1, N) at times t (s)."""
        ...

    def bezier_points(self) -> FloatArray:
        """Control points, shape (n + 1, 2), of the same curve in normalised time."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The contract's ``flat_outputs`` object."""
        ...


@dataclass(frozen=True)
class BezierCurve:
    """A planar Bezier curve in normalised time tau = t / T.

    Attributes
    ----------
    points : ndarray, shape (n + 1, 2)
        Control points, m.
    final_time : float
        T, s.
    """

    points: FloatArray
    final_time: float

    @property
    def basis(self) -> str:
        return "bezier"

    @property
    def degree(self) -> int:
        return self.points.shape[0] - 1

    def flag(self, t: ArrayLike, derivatives: int = 3) -> FloatArray:
        tau = np.clip(np.atleast_1d(np.asarray(t, dtype=float)) / self.final_time, 0.0, 1.0)
        values = bezier.evaluate(self.points, tau, derivatives)  # (k+1, N, 2)
        values /= (self.final_time ** np.arange(derivatives + 1))[:, None, None]
        return np.transpose(values, (2, 0, 1))

    def bezier_points(self) -> FloatArray:
        return np.asarray(self.points, dtype=float)

    def to_dict(self) -> dict[str, Any]:
        return {
            "basis": "bezier",
            "final_time": float(self.final_time),
            "x": self.points[:, 0].tolist(),
            "y": self.points[:, 1].tolist(),
        }


@dataclass(frozen=True)
class MonomialCurve:
    """Polynomials in physical time, :math:`x(t) = \\sum_k a_k t^k`, :math:`y(t) = \\sum_k b_k t^k`.

    Attributes
    ----------
    x, y : ndarray
        Coefficients a_k (m/s^k) and b_k, lowest order first; lengths may differ.
    final_time : float
        T, s.
    """

    x: FloatArray
    y: FloatArray
    final_time: float

    @property
    def basis(self) -> str:
        return "monomial"

    def flag(self, t: ArrayLike, derivatives: int = 3) -> FloatArray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((2, derivatives + 1, t.size))
        for i, coeffs in enumerate((self.x, self.y)):
            poly = np.polynomial.Polynomial(coeffs)
            for j in range(derivatives + 1):
                out[i, j] = poly(t)
                poly = poly.deriv()
        return out

    def bezier_points(self) -> FloatArray:
        n = max(len(self.x), len(self.y)) - 1
        coeffs = np.zeros((n + 1, 2))
        coeffs[: len(self.x), 0] = self.x
        coeffs[: len(self.y), 1] = self.y
        return bezier.from_monomial(coeffs, self.final_time)

    def to_dict(self) -> dict[str, Any]:
        return {
            "basis": "monomial",
            "final_time": float(self.final_time),
            "x": [float(c) for c in self.x],
            "y": [float(c) for c in self.y],
        }


def curve_from_dict(data: dict[str, Any]) -> BezierCurve | MonomialCurve:
    """Rebuild a curve from the contract's ``flat_outputs`` object.

    Raises
    ------
    ValueError
        On an unknown basis or malformed coefficients.
    """
    basis = data.get("basis")
    final_time = float(data["final_time"])
    x = np.asarray(data["x"], dtype=float)
    y = np.asarray(data["y"], dtype=float)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.isfinite(final_time)):
        raise ValueError("flat_outputs: all numbers must be finite")
    if final_time <= 0:
        raise ValueError("flat_outputs.final_time: must be > 0")
    if x.ndim != 1 or y.ndim != 1 or x.size == 0 or y.size == 0:
        raise ValueError("flat_outputs.x/y: need non-empty coefficient lists")
    if max(x.size, y.size) > MAX_COEFFICIENTS:
        raise ValueError(f"flat_outputs.x/y: at most {MAX_COEFFICIENTS} coefficients")
    if final_time > MAX_TIME:
        raise ValueError(f"flat_outputs.final_time: must be <= {MAX_TIME:g} s")
    curve: BezierCurve | MonomialCurve
    if basis == "bezier":
        if x.size != y.size:
            raise ValueError("flat_outputs: bezier x and y need the same number of points")
        curve = BezierCurve(np.column_stack([x, y]), final_time)
    elif basis == "monomial":
        curve = MonomialCurve(x, y, final_time)
    else:
        raise ValueError(f"flat_outputs.basis: unknown basis {basis!r}")
    # The curve must stay in a sane region of the plane over [0, T]: its Bezier control
    # points bound it (convex hull), and bound it within MAX_EXTENT.
    with np.errstate(over="ignore", invalid="ignore"):
        hull = curve.bezier_points()
    if not np.all(np.isfinite(hull)) or np.abs(hull).max() > MAX_EXTENT:
        raise ValueError(f"flat_outputs: the curve leaves +-{MAX_EXTENT:g} m over [0, T]")
    return curve


@dataclass(frozen=True, eq=False)
class PiecewiseHodograph:
    """A curve's reduced hodograph W (:func:`reduced_hodograph`) and its tau-derivative W'
    restricted to each interval between ``breaks`` (:func:`planner.bezier.restricted_points`),
    for rules that repeat one unit rule on every interval
    (:func:`planner.quadrature.piecewise_rule`): each interval is evaluated on the one unit
    grid, whose basis is cached, where the nodes between a curve's own breaks would be new
    to every curve.

    On :math:`[lo_k, hi_k]`, :math:`S_k(u) = W(lo_k + h_k u)` and
    :math:`R_k(u) = W'(lo_k + h_k u)` (:math:`h_k = hi_k - lo_k`): W' is restricted as it is,
    not differenced from :math:`S_k` and divided by :math:`h_k`, which would lose digits on
    a short interval and divide by zero on an empty one.

    Attributes
    ----------
    breaks : ndarray, shape (K + 1,)
        Ascending, from 0 to 1 (an empty interval, two equal breaks, is allowed).
    values, slopes : ndarray, shape (K, k + 1, 2) and (K, max(k, 1), 2)
        :math:`S_k`'s and :math:`R_k`'s control points, m (both empty, k + 1 = 0, for a
        curve that is a point).
    rest_orders : tuple of int
        r0 and r1 of :math:`Z' = \\tau^{r_0} (1 - \\tau)^{r_1} W`.
    final_time : float
        s.
    """

    breaks: FloatArray
    values: FloatArray
    slopes: FloatArray
    rest_orders: tuple[int, int]
    final_time: float

    @classmethod
    def of(cls, curve: FlatCurve, breaks: FloatArray) -> PiecewiseHodograph:
        """W and W' of ``curve`` restricted to the intervals between ``breaks`` (K + 1,)."""
        breaks = np.asarray(breaks, dtype=float)
        points = curve.bezier_points()
        if points.shape[0] == 1:  # a point: no hodograph
            empty = np.zeros((breaks.size - 1, 0, 2))
            return cls(breaks, empty, empty, (0, 0), curve.final_time)
        w_points, r0, r1 = reduced_hodograph(points)
        lo, hi = breaks[:-1], breaks[1:]
        values = bezier.restricted_points(w_points, lo, hi)
        slopes = bezier.restricted_points(bezier.derivative_points(w_points), lo, hi)
        return cls(breaks, values, slopes, (r0, r1), curve.final_time)

    def speed_and_turn_rate(self, unit_tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        """v and omega at :math:`\\tau = lo_k + h_k u` for each interval and each u of
        ``unit_tau`` (N,), as :func:`sample_normalised` gives them.

        Returns
        -------
        v, omega : ndarray, shape (K N,)
            m/s and rad/s, interval by interval.
        """
        lo, hi = self.breaks[:-1], self.breaks[1:]
        count = lo.size * unit_tau.size
        if self.values.shape[1] == 0:
            return np.zeros(count), np.zeros(count)
        w = self._at(self.values, unit_tau).reshape(count, 2)
        dw = self._at(self.slopes, unit_tau).reshape(count, 2)
        r0, r1 = self.rest_orders
        tau = (lo[:, None] + (hi - lo)[:, None] * unit_tau).ravel()
        s = tau**r0 * (1 - tau) ** r1
        wx, wy, dwx, dwy = w[:, 0], w[:, 1], dw[:, 0], dw[:, 1]
        norm2 = wx * wx + wy * wy
        with np.errstate(divide="ignore", invalid="ignore"):
            omega = (wx * dwy - wy * dwx) / norm2
        omega[norm2 == 0.0] = 0.0
        return s * np.sqrt(norm2) / self.final_time, omega / self.final_time

    @staticmethod
    def _at(points: FloatArray, unit_tau: FloatArray) -> FloatArray:
        """Each interval's curve of ``points`` (K, m + 1, 2) at ``unit_tau``: (K, N, 2)."""
        return np.matmul(bezier.basis_matrix(points.shape[1] - 1, unit_tau), points)


def reduced_hodograph(points: FloatArray) -> tuple[FloatArray, int, int]:
    """Control points of W, and r0, r1, where :math:`Z'(\tau) = \tau^{r_0}
    (1 - \tau)^{r_1} W(\tau)`: r = 1 at an end where the curve is at rest (its hodograph's
    end point is zero), so that W is regular there. Degree n >= 1."""
    n = points.shape[0] - 1
    q = n * np.diff(points, axis=0)  # hodograph control points, degree m = n - 1
    scale = max(float(np.abs(q).max(initial=0.0)), 1e-300)
    r0 = int(n >= 2 and float(np.abs(q[0]).max()) <= 1e-12 * scale)
    r1 = int(n >= 2 + r0 and float(np.abs(q[-1]).max()) <= 1e-12 * scale)
    m = n - 1
    k = m - r0 - r1
    # W_j = Q_{j + r0} C(m, j + r0) / C(k, j): Bernstein division by tau^r0 (1 - tau)^r1.
    return q[r0 : r0 + k + 1] * _division_factors(m, r0, k)[:, None], r0, r1


def _factored_hodograph(
    points: FloatArray, tau: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """W and W' (N, 2), and s and s' (N,), of :math:`Z' = s W` at tau (degree n >= 1)."""
    w_points, r0, r1 = reduced_hodograph(points)
    k = w_points.shape[0] - 1
    values = bezier.evaluate(w_points, tau, 1)
    w, dw = values[0], values[1] if k > 0 else np.zeros_like(values[0])
    s = tau**r0 * (1 - tau) ** r1
    ds = r0 * tau ** max(r0 - 1, 0) * (1 - tau) ** r1 - r1 * tau**r0 * (1 - tau) ** max(r1 - 1, 0)
    return w, dw, s, ds


@lru_cache(maxsize=64)
def _division_factors(m: int, r0: int, k: int) -> FloatArray:
    """C(m, j + r0) / C(k, j) for j = 0..k."""
    out = np.array([comb(m, j + r0) / comb(k, j) for j in range(k + 1)])
    out.setflags(write=False)
    return out


def sample(curve: FlatCurve, t: ArrayLike) -> flat.UnicycleTrajectory:
    """State and input along a curve at times t (s); see :func:`sample_normalised`."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    return sample_normalised(curve, np.clip(t / curve.final_time, 0.0, 1.0))


def sample_normalised(curve: FlatCurve, tau: ArrayLike) -> flat.UnicycleTrajectory:
    """State and input at t = tau T (tau in [0, 1]), without cancellation near rest ends.

    The flat map of :mod:`planner.flat` divides by |z'|^2, which near a rest end is a small
    difference of large numbers: evaluated naively, omega there is noise. Instead the Bezier
    hodograph is factored as :math:`Z' = s(\\tau) W(\\tau)` with
    :math:`s = \\tau^{r_0} (1 - \\tau)^{r_1}` (:math:`r = 1` at a rest end), and

    .. math:: \\theta = \\operatorname{atan2}(W), \\quad v = s |W| / T, \\quad
              \\omega = \\frac{W \\times W'}{|W|^2 T}, \\quad
              \\dot v = \\frac{s' |W| + s\\, W \\cdot W' / |W|}{T^2},

    which hold at the ends too (there they are the one-sided limits of the flat map).
    """
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    points = curve.bezier_points()
    final_time = curve.final_time
    if points.shape[0] == 1:  # a point: the robot stands still
        zero = np.zeros(tau.size)
        return flat.UnicycleTrajectory(
            np.full(tau.size, points[0, 0]), np.full(tau.size, points[0, 1]), zero, zero, zero, zero
        )
    w, dw, s, ds = _factored_hodograph(points, tau)
    z = bezier.evaluate(points, tau)[0]
    wx, wy, dwx, dwy = w[:, 0], w[:, 1], dw[:, 0], dw[:, 1]
    norm2 = wx * wx + wy * wy  # not np.sum(axis=1): a reduction over 2 is slow in numpy
    norm = np.sqrt(norm2)
    with np.errstate(divide="ignore", invalid="ignore"):
        omega = (wx * dwy - wy * dwx) / norm2
        accel = (ds * norm + s * (wx * dwx + wy * dwy) / norm) / final_time**2
    stopped = norm2 == 0.0  # a curve that stands still: no heading to speak of
    omega[stopped] = 0.0
    accel[stopped] = 0.0
    return flat.UnicycleTrajectory(
        x=z[:, 0],
        y=z[:, 1],
        theta=flat.wrap_angle(np.arctan2(w[:, 1], w[:, 0])),
        v=s * norm / final_time,
        omega=omega / final_time,
        accel=accel,
    )
