"""Shared helpers: independent evaluation of curves, so tests do not grade the code with itself."""

from __future__ import annotations

import itertools
import warnings
from math import comb
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from planner import BezierCurve, MonomialCurve


class TimePolynomial:
    """p(t) = q(t / T) for a power-basis polynomial q in normalised time (better conditioned
    than expanding in t itself)."""

    def __init__(self, q: Polynomial, final_time: float, order: int = 0) -> None:
        self.q, self.final_time, self.order = q, final_time, order

    def __call__(self, t):
        return self.q(np.asarray(t) / self.final_time) / self.final_time**self.order

    def deriv(self, m: int = 1) -> TimePolynomial:
        return TimePolynomial(self.q.deriv(m), self.final_time, self.order + m)


def power_polynomials(curve: BezierCurve | MonomialCurve) -> tuple[TimePolynomial, TimePolynomial]:
    """x(t), y(t) from scratch: the Bernstein sum expanded in the power basis of tau = t / T."""
    final_time = curve.final_time
    if isinstance(curve, MonomialCurve):
        scale = lambda c: Polynomial(np.asarray(c) * final_time ** np.arange(len(c)))  # noqa: E731
        return TimePolynomial(scale(curve.x), final_time), TimePolynomial(
            scale(curve.y), final_time
        )
    n = curve.points.shape[0] - 1
    tau = Polynomial([0.0, 1.0])
    one_minus = 1 - tau
    polys = []
    for axis in (0, 1):
        total = Polynomial([0.0])
        for k in range(n + 1):
            total = total + curve.points[k, axis] * comb(n, k) * tau**k * one_minus ** (n - k)
        polys.append(TimePolynomial(total, final_time))
    return polys[0], polys[1]


def de_casteljau(points: np.ndarray, tau: float) -> np.ndarray:
    """Point of a Bezier curve by repeated linear interpolation (stable, no basis matrices)."""
    q = np.array(points, dtype=float)
    while q.shape[0] > 1:
        q = (1 - tau) * q[:-1] + tau * q[1:]
    return q[0]


def _time_derivatives(curve: BezierCurve | MonomialCurve):
    """Callables for z'(t) and z''(t), built independently of the planner's evaluation code."""
    if isinstance(curve, MonomialCurve):
        x, y = Polynomial(curve.x), Polynomial(curve.y)
        return (
            lambda t: np.array([x.deriv()(t), y.deriv()(t)]),
            lambda t: np.array([x.deriv(2)(t), y.deriv(2)(t)]),
        )
    n, final_time = curve.points.shape[0] - 1, curve.final_time
    first = n * np.diff(curve.points, axis=0)
    second = (n - 1) * np.diff(first, axis=0)
    return (
        lambda t: de_casteljau(first, t / final_time) / final_time,
        lambda t: de_casteljau(second, t / final_time) / final_time**2,
    )


def independent_effort(curve: BezierCurve | MonomialCurve, omega_weight: float) -> float:
    """Integral of v^2 + w omega^2 by adaptive quadrature (scipy) on de Casteljau evaluations."""
    from scipy.integrate import IntegrationWarning, quad

    d1, d2 = _time_derivatives(curve)

    def integrand(t: float) -> float:
        a, b = d1(t), d2(t)
        sp2 = a @ a
        omega = (a[0] * b[1] - b[0] * a[1]) / sp2
        return sp2 + omega_weight * omega**2

    final_time = curve.final_time
    # Split off thin end layers, where a rest end can make the heading swing fast.
    edges = [0.0, 1e-4, 1e-3, 1e-2, 0.1, 0.5, 0.9, 0.99, 0.999, 0.9999, 1.0]
    total = 0.0
    with warnings.catch_warnings():
        # quad flags round-off at this tight tolerance; values agree with a 30-digit mpmath
        # quadrature to about 1e-13 on the curves these tests use.
        warnings.simplefilter("ignore", IntegrationWarning)
        for a, b in itertools.pairwise(edges):
            value, _ = quad(
                integrand, a * final_time, b * final_time, limit=200, epsabs=1e-12, epsrel=1e-11
            )
            total += value
    return total


@pytest.fixture
def seed_problem_dict() -> dict:
    """The exam's problem: (0, 0, 0) at rest to (5, 5, 0) at rest."""
    return {"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": {"x": 5.0, "y": 5.0, "theta": 0.0}}


def check_png(
    path: Path, figsize: tuple[float, float], dpi: int, min_coloured: float = 0.002
) -> None:
    """The PNG has figsize * dpi pixels, a good share of them drawn on, some in colour."""
    import matplotlib.image as mpimg

    image = mpimg.imread(path)
    height, width = image.shape[:2]
    # matplotlib truncates a fractional pixel count
    assert abs(width - figsize[0] * dpi) < 1 and abs(height - figsize[1] * dpi) < 1
    rgb = np.round(image[..., :3] * 255).astype(np.uint8)
    background = rgb[0, 0]
    drawn = np.any(rgb != background, axis=-1).mean()
    # Empty axes alone cover 2.5% of such a figure; the figures here cover 6-14%.
    assert drawn > 0.04, f"only {drawn:.1%} of the pixels differ from the background"
    colours = np.unique(rgb.reshape(-1, 3), axis=0)
    assert len(colours) >= 8, f"only {len(colours)} distinct colours"
    # Data is drawn in colour, axes and text in greys: some pixels must be coloured.
    coloured = (rgb.max(axis=-1).astype(int) - rgb.min(axis=-1) > 60).mean()
    assert coloured > min_coloured, f"only {coloured:.2%} of the pixels are in colour"
