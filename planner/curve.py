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
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner import bezier, flat

FloatArray = NDArray[np.float64]

#: Most coefficients (degree + 1) a curve from outside may have.
MAX_COEFFICIENTS = 64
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

    def flag_normalised(self, tau: ArrayLike, derivatives: int = 3) -> FloatArray:
        """The same flag (time derivatives) at t = tau T, for tau in [0, 1]."""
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
        return self.flag_normalised(tau, derivatives)

    def flag_normalised(self, tau: ArrayLike, derivatives: int = 3) -> FloatArray:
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

    def flag_normalised(self, tau: ArrayLike, derivatives: int = 3) -> FloatArray:
        return self.flag(np.asarray(tau, dtype=float) * self.final_time, derivatives)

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
    if final_time > 3600:
        raise ValueError("flat_outputs.final_time: must be <= 3600 s")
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


def sample(curve: FlatCurve, t: ArrayLike) -> flat.UnicycleTrajectory:
    """State and input along a curve at times t (s), with rest limits at the two ends.

    At t = 0 the limit is taken leaving rest, at t = T arriving, as :func:`planner.flat.reverse`
    explains.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    before = t >= 0.5 * curve.final_time
    return flat.reverse(curve.flag(t, 3), side=before)


def sample_normalised(curve: FlatCurve, tau: ArrayLike) -> flat.UnicycleTrajectory:
    """As :func:`sample`, at t = tau T for tau in [0, 1]."""
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    return flat.reverse(curve.flag_normalised(tau, 3), side=tau >= 0.5)
