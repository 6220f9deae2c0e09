"""Limits certified for all t: proven peaks of v, |omega|, |dv/dt| and the wheel speeds.

On a Bezier piece of duration T write the hodograph as :math:`Z' = s W`
(:func:`planner.curve.reduced_hodograph`, :math:`s = \\tau^{r_0} (1 - \\tau)^{r_1}`), so that
W is regular where the piece is at rest. With :math:`N = |W|^2`,
:math:`C = W \\times W'` and :math:`D = s' N + s\\, W \\cdot W'`, all polynomials in
:math:`\\tau` (the planning notes, section 7),

.. math:: v = \\frac{\\sqrt{s^2 N}}{T}, \\quad |\\omega| = \\frac{|C|}{N T}, \\quad
          |\\dot v| = \\frac{|D|}{\\sqrt{N}\\, T^2}, \\quad
          |v \\pm \\omega b / 2| \\le v + \\frac{b}{2} |\\omega|.

Their Bernstein coefficients bound each polynomial on an interval (convex hull), so each
quantity has an upper bound there; halving the intervals (de Casteljau) tightens the bounds
quadratically. A branch and bound refines the intervals whose bound exceeds the largest
value seen (at interval ends, where the polynomials' values are exact) until the two agree
to a tolerance: the result is a peak proven for every t, not only at samples.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from planner import bezier
from planner.curve import reduced_hodograph
from planner.phases import Phases, Turn
from planner.problem import Limits

FloatArray = NDArray[np.float64]

#: Peaks are refined until the proven bound is within this of the largest value seen
#: (relative, with an absolute floor of the same size in the quantity's units).
TOLERANCE = 1e-7
#: Halvings of [0, 1] at most, and intervals at most at one depth.
MAX_DEPTH, MAX_PIECES = 40, 4096


def _elevate(c: FloatArray, degree: int) -> FloatArray:
    """The same polynomial in the Bernstein basis of a higher degree."""
    while c.size - 1 < degree:
        n = c.size - 1
        k = np.arange(1, n + 1)
        inner = (k / (n + 1)) * c[:-1] + (1 - k / (n + 1)) * c[1:]
        c = np.concatenate([[c[0]], inner, [c[-1]]])
    return c


def _add(a: FloatArray, b: FloatArray) -> FloatArray:
    degree = max(a.size, b.size) - 1
    return _elevate(a, degree) + _elevate(b, degree)


@dataclass(frozen=True)
class PiecePolynomials:
    """The polynomials of the module docstring for one Bezier piece, in tau on [0, 1].

    Attributes
    ----------
    speed2 : ndarray
        :math:`s^2 N = |Z'|^2`, m^2 (times 1/T^2 for v^2).
    norm2 : ndarray
        :math:`N = |W|^2`.
    cross : ndarray
        :math:`C = W \\times W'`.
    accel : ndarray
        :math:`D = s' N + s\\, W \\cdot W'`.
    """

    speed2: FloatArray
    norm2: FloatArray
    cross: FloatArray
    accel: FloatArray

    @classmethod
    def of(cls, points: FloatArray) -> PiecePolynomials:
        w, r0, r1 = reduced_hodograph(np.asarray(points, dtype=float))
        k = w.shape[0] - 1
        dw = k * np.diff(w, axis=0) if k > 0 else np.zeros((1, 2))
        s, ds = _end_factor(r0, r1)
        norm2 = bezier.product(w[:, 0], w[:, 0]) + bezier.product(w[:, 1], w[:, 1])
        cross = bezier.product(w[:, 0], dw[:, 1]) - bezier.product(w[:, 1], dw[:, 0])
        dot = bezier.product(w[:, 0], dw[:, 0]) + bezier.product(w[:, 1], dw[:, 1])
        accel = _add(bezier.product(ds, norm2), bezier.product(s, dot))
        return cls(bezier.product(bezier.product(s, s), norm2), norm2, cross, accel)


@lru_cache(maxsize=8)
def _end_factor(r0: int, r1: int) -> tuple[FloatArray, FloatArray]:
    """Bernstein coefficients of :math:`s = \\tau^{r_0}(1 - \\tau)^{r_1}` and of s'."""
    s = {(0, 0): [1.0], (1, 0): [0.0, 1.0], (0, 1): [1.0, 0.0], (1, 1): [0.0, 0.5, 0.0]}
    ds = {(0, 0): [0.0], (1, 0): [1.0], (0, 1): [-1.0], (1, 1): [1.0, -1.0]}
    return np.array(s[r0, r1]), np.array(ds[r0, r1])


#: An upper bound of a quantity on each interval from its polynomials' coefficients there
#: (one row an interval), and its exact value from their values at one end.
Bound = Callable[[list[FloatArray]], FloatArray]


def certified_peak(polynomials: list[FloatArray], upper: Bound, value: Bound) -> float:
    """Proven maximum over tau in [0, 1] of a quantity of some polynomials.

    Parameters
    ----------
    polynomials : list of ndarray
        Bernstein coefficients of each polynomial the quantity depends on.
    upper : callable
        Upper bounds of the quantity on intervals, from the polynomials' coefficients on
        them (each an array of shape (intervals, degree + 1)).
    value : callable
        The quantity's exact value from the polynomials' values, each an array (points,).

    Returns
    -------
    float
        An upper bound of the quantity for every tau, within :data:`TOLERANCE` of its
        true maximum unless :data:`MAX_DEPTH` or :data:`MAX_PIECES` stopped the refinement
        (inf where a bound is not finite).
    """
    pieces = [np.asarray(p, dtype=float)[None] for p in polynomials]
    seen = float(np.max(value([p[:, 0] for p in pieces])))
    seen = max(seen, float(np.max(value([p[:, -1] for p in pieces]))))
    settled = -np.inf  # the largest bound of intervals that need no refinement
    for _ in range(MAX_DEPTH):
        bounds = upper(pieces)
        open_ = bounds > seen + TOLERANCE * max(1.0, abs(seen))
        settled = max(settled, float(np.max(bounds[~open_], initial=-np.inf)))
        if not np.any(open_) or int(open_.sum()) > MAX_PIECES:
            break
        halves = [_halves(p[open_]) for p in pieces]
        pieces = [np.concatenate(h) for h in halves]
        # The middle of each split interval is an end of its halves: its exact value.
        seen = max(seen, float(np.max(value([h[0][:, -1] for h in halves]))))
    else:
        bounds = upper(pieces)
        open_ = np.ones(bounds.size, dtype=bool)
    remaining = float(np.max(bounds[open_], initial=-np.inf))
    return max(seen, settled, remaining)


def _halves(coefficients: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Each row's polynomial on [0, 1/2] and on [1/2, 1], re-parametrised to [0, 1]."""
    left, right = bezier.split_matrices(coefficients.shape[1] - 1, 0.5)
    return coefficients @ left.T, coefficients @ right.T


def _positive_floor(norm2: FloatArray) -> FloatArray:
    """The lower bound of N on each interval, 0 where it is not positive."""
    return np.maximum(norm2.min(axis=1), 0.0)


def _ratio(numerator: FloatArray, denominator: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore", invalid="ignore"):
        out = numerator / denominator
    return np.where(denominator > 0.0, out, np.inf)


def speed_peak(poly: PiecePolynomials) -> float:
    """Proven max of :math:`|Z'| = s|W|` (v times T), m."""
    return certified_peak(
        [poly.speed2],
        lambda p: np.sqrt(np.maximum(p[0].max(axis=1), 0.0)),
        lambda v: np.sqrt(np.maximum(v[0], 0.0)),
    )


def turn_rate_peak(poly: PiecePolynomials) -> float:
    """Proven max of :math:`|C| / N` (|omega| times T), rad."""
    return certified_peak(
        [poly.cross, poly.norm2],
        lambda p: _ratio(np.abs(p[0]).max(axis=1), _positive_floor(p[1])),
        lambda v: _ratio(np.abs(v[0]), v[1]),
    )


def accel_peak(poly: PiecePolynomials) -> float:
    """Proven max of :math:`|D| / \\sqrt{N}` (|dv/dt| times T^2), m."""
    return certified_peak(
        [poly.accel, poly.norm2],
        lambda p: _ratio(np.abs(p[0]).max(axis=1), np.sqrt(_positive_floor(p[1]))),
        lambda v: _ratio(np.abs(v[0]), np.sqrt(np.maximum(v[1], 0.0))),
    )


def wheel_peak(poly: PiecePolynomials, half_track: float) -> float:
    """Proven max of :math:`s|W| + (b/2)|C|/N` (v + (b/2)|omega|, times T), m."""
    return certified_peak(
        [poly.speed2, poly.cross, poly.norm2],
        lambda p: (
            np.sqrt(np.maximum(p[0].max(axis=1), 0.0))
            + half_track * _ratio(np.abs(p[1]).max(axis=1), _positive_floor(p[2]))
        ),
        lambda v: np.sqrt(np.maximum(v[0], 0.0)) + half_track * _ratio(np.abs(v[1]), v[2]),
    )


#: Each limit's name, and how its peak scales with a drive piece's duration T: v, omega and
#: the wheel speeds as 1/T, dv/dt as 1/T^2.
_POWERS = {"v_max": 1, "omega_max": 1, "a_max": 2, "wheel_speed_max": 1}


def certified_peaks(limits: Limits, phases: Phases) -> dict[str, float]:
    """The proven peak (SI units) over the whole plan of each limit that is set.

    A drive piece's peaks come from :func:`speed_peak` and the others; a turn in place has
    v = dv/dt = 0, and its turn rate is bounded by its heading polynomial's hodograph.
    """
    half_track = 0.5 * limits.track_width if limits.track_width is not None else 0.0
    names = [n for n in _POWERS if getattr(limits, n) is not None]
    if limits.track_width is None and "wheel_speed_max" in names:
        names.remove("wheel_speed_max")
    peaks = dict.fromkeys(names, 0.0)
    for phase in phases.items:
        if isinstance(phase, Turn):
            rate = _turn_rate_bound(phase)
            turn_peaks = {"omega_max": rate, "wheel_speed_max": half_track * rate}
            for name in names:
                peaks[name] = max(peaks[name], turn_peaks.get(name, 0.0))
            continue
        poly = PiecePolynomials.of(phase.curve.bezier_points())
        for name in names:
            peak = _piece_peak(name, poly, half_track) / phase.duration ** _POWERS[name]
            peaks[name] = max(peaks[name], peak)
    return peaks


def _piece_peak(name: str, poly: PiecePolynomials, half_track: float) -> float:
    """The proven peak of limit ``name`` on a piece, times T (or T^2 for dv/dt)."""
    if name == "v_max":
        return speed_peak(poly)
    if name == "omega_max":
        return turn_rate_peak(poly)
    if name == "a_max":
        return accel_peak(poly)
    return wheel_peak(poly, half_track)


def _turn_rate_bound(turn: Turn) -> float:
    """max |theta'(tau)| / d over the turn, by the convex hull of theta' (exact for a turn
    at a constant rate), rad/s."""
    theta = np.asarray(turn.theta, dtype=float)
    if theta.size < 2:
        return 0.0
    return float(np.abs((theta.size - 1) * np.diff(theta)).max()) / turn.duration
