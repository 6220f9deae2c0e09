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
quantity has an upper bound there. The ratios are bounded as one polynomial against a level
(:func:`_level_bound`), so that splitting the intervals (de Casteljau) tightens the bounds
quadratically, as it does a single polynomial's. A branch and bound refines the intervals
whose bound exceeds the largest value seen (at interval ends, where the polynomials' values
are exact) until the two agree to a tolerance: the result is a peak proven for every t, not
only at samples.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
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
#: Each refinement splits an interval that may hold the peak into this many equal parts:
#: three halvings in one step, whose cost is mostly numpy's per-call overhead.
SPLIT = 8
#: Refinements at most (8^14 = 2^42 parts of [0, 1]), and intervals at most at one depth.
MAX_DEPTH, MAX_PIECES = 14, 4096


def _elevate(c: FloatArray, degree: int) -> FloatArray:
    """The same polynomial in the Bernstein basis of a higher degree."""
    if c.size - 1 >= degree:
        return c
    return _elevation_matrix(c.size - 1, degree) @ c


@lru_cache(maxsize=128)
def _elevation_matrix(low: int, degree: int) -> FloatArray:
    """The map of Bernstein coefficients of degree ``low`` to ``degree``: one step from n
    to n + 1 keeps the ends and takes :math:`c'_k = \\frac{k}{n+1} c_{k-1} +
    (1 - \\frac{k}{n+1}) c_k` between them."""
    matrix = np.eye(low + 1)
    for n in range(low, degree):
        k = np.arange(1, n + 1)
        step = np.zeros((n + 2, n + 1))
        step[0, 0] = step[n + 1, n] = 1.0
        step[k, k - 1] = k / (n + 1)
        step[k, k] = 1 - k / (n + 1)
        matrix = step @ matrix
    matrix.setflags(write=False)
    return matrix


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


def certified_peak(
    polynomials: list[FloatArray], upper: Bound, value: Bound, floors: FloatArray | None = None
) -> float:
    """Proven maximum over tau in [0, 1] of a quantity of some polynomials, over several
    pieces at once.

    Parameters
    ----------
    polynomials : list of ndarray, each shape (degree + 1,) or (pieces, degree + 1)
        Bernstein coefficients of each polynomial the quantity depends on; a row per piece,
        where the peak over several pieces is wanted (one branch and bound for all of them,
        whose largest value seen prunes every piece's intervals).
    upper : callable
        Upper bounds of the quantity on intervals, from the polynomials' coefficients on
        them (each an array of shape (intervals, degree + 1)).
    value : callable
        The quantity's exact value from the polynomials' values, each an array (points,).
    floors : ndarray, shape (pieces,), optional
        Each piece's absolute tolerance, in the quantity's units: :data:`TOLERANCE` by
        default (the tolerance is :data:`TOLERANCE` relative, or this where larger).

    Returns
    -------
    float
        An upper bound of the quantity for every tau (and piece), within the tolerance of
        its true maximum unless :data:`MAX_DEPTH` or :data:`MAX_PIECES` intervals a piece
        stopped the refinement (inf where a bound is not finite).
    """
    pieces = [np.atleast_2d(np.asarray(p, dtype=float)) for p in polynomials]
    count = pieces[0].shape[0]
    most = MAX_PIECES * count
    floor = np.full(count, TOLERANCE) if floors is None else np.asarray(floors, dtype=float)
    seen = float(np.max(value([p[:, 0] for p in pieces])))
    seen = max(seen, float(np.max(value([p[:, -1] for p in pieces]))))
    settled = -np.inf  # the largest bound of intervals that need no refinement
    for _ in range(MAX_DEPTH):
        bounds = upper(pieces)
        open_ = bounds > seen + np.maximum(TOLERANCE * abs(seen), floor)
        settled = max(settled, float(np.max(bounds[~open_], initial=-np.inf)))
        if not np.any(open_) or int(open_.sum()) * SPLIT > most:
            break
        pieces = [_parts(p[open_]) for p in pieces]
        floor = np.repeat(floor[open_], SPLIT)  # each part keeps its piece's floor
        # The ends of the parts are points of the curve: their exact values.
        seen = max(seen, float(np.max(value([p[:, -1] for p in pieces]))))
    else:
        bounds = upper(pieces)
        open_ = np.ones(bounds.size, dtype=bool)
    remaining = float(np.max(bounds[open_], initial=-np.inf))
    return max(seen, settled, remaining)


def _parts(coefficients: FloatArray) -> FloatArray:
    """Each row's polynomial on the :data:`SPLIT` equal parts of [0, 1], each re-parametrised
    to [0, 1]: shape (rows * SPLIT, degree + 1), the parts of a row in order."""
    degree = coefficients.shape[1] - 1
    return (coefficients @ _part_matrix(degree, SPLIT).T).reshape(-1, degree + 1)


@lru_cache(maxsize=64)
def _part_matrix(degree: int, parts: int) -> FloatArray:
    """Rows ``k (n + 1)`` to ``(k + 1)(n + 1)`` map Bernstein coefficients on [0, 1] to those
    on [k / parts, (k + 1) / parts] (de Casteljau: split at the part's end, then the left
    piece at the part's start)."""
    blocks = []
    for k in range(parts):
        start, end = k / parts, (k + 1) / parts
        left = bezier.split_matrices(degree, end)[0]
        blocks.append(bezier.split_matrices(degree, start / end)[1] @ left if k else left)
    matrix = np.vstack(blocks)
    matrix.setflags(write=False)
    return matrix


def _positive_floor(norm2: FloatArray) -> FloatArray:
    """The lower bound of N on each interval, 0 where it is not positive."""
    return np.maximum(norm2.min(axis=1), 0.0)


def _ratio(numerator: FloatArray, denominator: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore", invalid="ignore"):
        out = numerator / denominator
    return np.where(denominator > 0.0, out, np.inf)


def speed_peak(poly: PiecePolynomials) -> float:
    """Proven max of :math:`|Z'| = s|W|` (v times T), m."""
    return _peak("v_max", [poly], [1.0], 0.0)


def turn_rate_peak(poly: PiecePolynomials) -> float:
    """Proven max of :math:`|C| / N` (|omega| times T), rad."""
    return _peak("omega_max", [poly], [1.0], 0.0)


def accel_peak(poly: PiecePolynomials) -> float:
    """Proven max of :math:`|D| / \\sqrt{N}` (|dv/dt| times T^2), m, as the square root of
    the peak of the polynomial ratio :math:`D^2 / N`."""
    return _peak("a_max", [poly], [1.0], 0.0)


def wheel_peak(poly: PiecePolynomials, half_track: float) -> float:
    """Proven max of :math:`s|W| + (b/2)|C|/N` (v + (b/2)|omega|, times T), m
    (:func:`_wheel_bounds`)."""
    return _peak("wheel_speed_max", [poly], [1.0], half_track)


def _peak(
    name: str, polys: list[PiecePolynomials], durations: list[float], half_track: float
) -> float:
    """The proven peak of limit ``name`` (SI units) over drive pieces ``polys`` of
    ``durations`` s: each piece's polynomials scaled by its duration (:func:`_terms`), all
    of one degree, in one branch and bound (:func:`certified_peak`). Each piece's absolute
    tolerance is :data:`TOLERANCE` in its own time's units (v T, or dv/dt T^2), as for one
    piece alone; inf where a piece has no duration."""
    if not all(duration > 0.0 for duration in durations):
        return math.inf
    terms = [_terms(name, poly, duration) for poly, duration in zip(polys, durations, strict=True)]
    degree = max(t.size for piece in terms for t in piece) - 1
    stacked = [
        np.vstack([_elevate(piece[i], degree) for piece in terms]) for i in range(len(terms[0]))
    ]
    upper, value = _BOUNDS[name](half_track)
    floors = TOLERANCE / np.asarray(durations, dtype=float) ** _POWERS[name]
    return certified_peak(stacked, upper, value, floors)


def _terms(name: str, poly: PiecePolynomials, duration: float) -> list[FloatArray]:
    """The polynomials whose quantity is limit ``name`` on a piece of ``duration`` T s:
    :math:`v^2 = s^2 N / T^2`, :math:`|\\omega| = |C / T| / N`,
    :math:`\\dot v^2 = (D^2 / T^4) / N`, and for the wheels the speed's, the turn rate's
    and :math:`s^2 N^2 / T^2` (:func:`_wheel_bounds`)."""
    if name == "v_max":
        return [poly.speed2 / duration**2]
    if name == "omega_max":
        return [poly.cross / duration, poly.norm2]
    if name == "a_max":
        return [bezier.product(poly.accel, poly.accel) / duration**4, poly.norm2]
    speed2 = poly.speed2 / duration**2
    return [speed2, poly.cross / duration, poly.norm2, bezier.product(speed2, poly.norm2)]


def _speed_bounds(_: float) -> tuple[Bound, Bound]:
    """Upper bounds and values of :math:`\\sqrt{S}` from the coefficients of S."""
    return (
        lambda p: np.sqrt(np.maximum(p[0].max(axis=1), 0.0)),
        lambda v: np.sqrt(np.maximum(v[0], 0.0)),
    )


def _level_bound(numerator: FloatArray, norm2: FloatArray, level: FloatArray) -> FloatArray:
    """An upper bound of numerator / N on each interval, exact to second order in its width.

    For any level :math:`\\lambda`, :math:`p / N = \\lambda + (p - \\lambda N) / N`, and
    :math:`p - \\lambda N \\le M`, its largest Bernstein coefficient; so the ratio is at most
    :math:`\\lambda + M / N_{lo}` where :math:`M \\ge 0` and :math:`\\lambda + M / N_{hi}`
    where M < 0 (:math:`N_{lo}, N_{hi}` N's extreme coefficients; infinite unless
    :math:`N_{lo} > 0`). With
    :math:`\\lambda` the ratio's value at the interval's start, M and the change of N are
    both of the order of the width h, so the bound is within :math:`O(h^2)` of the peak: the
    bound of separate extremes, :math:`\\max p / \\min N`, is only within O(h) where p and N
    peak apart.

    Parameters
    ----------
    numerator, norm2 : ndarray, shape (intervals, degree + 1)
        Bernstein coefficients of p and N on each interval, in the same degree.
    level : ndarray, shape (intervals,)
        :math:`\\lambda` on each interval.
    """
    excess = (numerator - level[:, None] * norm2).max(axis=1)
    low = norm2.min(axis=1)
    divisor = np.where(excess >= 0.0, low, norm2.max(axis=1))
    return level + _ratio(excess, np.where(low > 0.0, divisor, 0.0))


def _finite(values: FloatArray) -> FloatArray:
    return np.where(np.isfinite(values), values, 0.0)


def _turn_rate_bounds(_: float) -> tuple[Bound, Bound]:
    """Upper bounds and values of :math:`|C| / N` from the coefficients of C and N."""

    def upper(p: list[FloatArray]) -> FloatArray:
        cross_, norm2 = p
        level = _finite(_ratio(np.abs(cross_[:, 0]), norm2[:, 0]))
        by_level = np.maximum(
            _level_bound(cross_, norm2, level), _level_bound(-cross_, norm2, level)
        )
        apart = _ratio(np.abs(cross_).max(axis=1), _positive_floor(norm2))
        return np.minimum(by_level, apart)

    return upper, lambda v: _ratio(np.abs(v[0]), v[1])


def _accel_bounds(_: float) -> tuple[Bound, Bound]:
    """Upper bounds and values of :math:`\\sqrt{D^2 / N}` from the coefficients of
    :math:`D^2` and N."""

    def upper(p: list[FloatArray]) -> FloatArray:
        accel2_, norm2_ = p
        level = _finite(_ratio(np.maximum(accel2_[:, 0], 0.0), norm2_[:, 0]))
        by_level = _level_bound(accel2_, norm2_, level)
        apart = _ratio(accel2_.max(axis=1), _positive_floor(norm2_))
        return np.sqrt(np.maximum(np.minimum(by_level, apart), 0.0))

    return upper, lambda v: np.sqrt(np.maximum(_ratio(v[0], v[1]), 0.0))


def _wheel_bounds(half_track: float) -> tuple[Bound, Bound]:
    """Upper bounds and values of :math:`\\sqrt{S} + (b/2)|C|/N` from the coefficients of
    S, C, N and SN.

    Besides the sum of the two terms' separate bounds, each interval takes the tangent bound
    of the square root, :math:`\\sqrt{S} \\le S / (2\\alpha) + \\alpha / 2` for any
    :math:`\\alpha > 0`, with :math:`\\alpha = \\sqrt{S}` at the interval's start, which
    makes the whole quantity one ratio over N (:func:`_level_bound`):

    .. math:: v + \\frac{b}{2}|\\omega| \\le \\lambda + \\max_\\pm
              \\frac{S N / (2\\alpha) + (\\alpha / 2 - \\lambda) N \\pm (b/2) C}{N}.
    """

    def value(v: list[FloatArray]) -> FloatArray:
        return np.sqrt(np.maximum(v[0], 0.0)) + half_track * _ratio(np.abs(v[1]), v[2])

    def upper(p: list[FloatArray]) -> FloatArray:
        speed2_, cross_, norm2_, speed_norm_ = p
        apart = np.sqrt(np.maximum(speed2_.max(axis=1), 0.0)) + half_track * _ratio(
            np.abs(cross_).max(axis=1), _positive_floor(norm2_)
        )
        alpha = np.sqrt(np.maximum(speed2_[:, 0], 0.0))
        level = _finite(value([c[:, 0] for c in p]))
        safe_alpha = np.where(alpha > 0.0, alpha, 1.0)
        tangent = speed_norm_ / (2.0 * safe_alpha[:, None]) + (0.5 * safe_alpha)[:, None] * norm2_
        by_level = np.maximum(
            _level_bound(tangent + half_track * cross_, norm2_, level),
            _level_bound(tangent - half_track * cross_, norm2_, level),
        )
        return np.minimum(np.where(alpha > 0.0, by_level, np.inf), apart)

    return upper, value


#: Each limit's upper bounds and values on intervals, given half the track width.
_BOUNDS: dict[str, Callable[[float], tuple[Bound, Bound]]] = {
    "v_max": _speed_bounds,
    "omega_max": _turn_rate_bounds,
    "a_max": _accel_bounds,
    "wheel_speed_max": _wheel_bounds,
}


#: Each limit's name, and how its peak scales with a drive piece's duration T: v, omega and
#: the wheel speeds as 1/T, dv/dt as 1/T^2.
_POWERS = {"v_max": 1, "omega_max": 1, "a_max": 2, "wheel_speed_max": 1}


def stretch_factor(ratios: Mapping[str, float]) -> float:
    """The least uniform stretch of time that brings each limit's peak to its bound.

    Stretching a drive's time by :math:`\\alpha` divides v, omega and the wheel speeds by
    :math:`\\alpha` and dv/dt by :math:`\\alpha^2`, so :math:`\\alpha` is the largest of
    the peak-over-bound ratios (their square root for ``a_max``); below 1 where every limit
    holds with room.

    Parameters
    ----------
    ratios : mapping of str to float
        Peak over bound of each limit, by its name (:data:`_POWERS`' keys).
    """
    return max((ratio ** (1.0 / _POWERS[name]) for name, ratio in ratios.items()), default=0.0)


def certified_peaks(limits: Limits, phases: Phases) -> dict[str, float]:
    """The proven peak (SI units) over the whole plan of each limit that is set.

    The drive pieces' peaks come from one branch and bound a limit over all of them
    (:func:`_peak`); a turn in place has v = dv/dt = 0, and its turn rate is bounded by its
    heading polynomial's hodograph.
    """
    half_track = 0.5 * limits.track_width if limits.track_width is not None else 0.0
    names = [n for n in _POWERS if getattr(limits, n) is not None]
    if limits.track_width is None and "wheel_speed_max" in names:
        names.remove("wheel_speed_max")
    peaks = dict.fromkeys(names, 0.0)
    drives: list[PiecePolynomials] = []
    durations: list[float] = []
    for phase in phases.items:
        if isinstance(phase, Turn):
            rate = _turn_rate_bound(phase)
            turn_peaks = {"omega_max": rate, "wheel_speed_max": half_track * rate}
            for name in names:
                peaks[name] = max(peaks[name], turn_peaks.get(name, 0.0))
        else:
            drives.append(PiecePolynomials.of(phase.curve.bezier_points()))
            durations.append(phase.duration)
    if drives:
        for name in names:
            peaks[name] = max(peaks[name], _peak(name, drives, durations, half_track))
    return peaks


def _turn_rate_bound(turn: Turn) -> float:
    """max |theta'(tau)| / d over the turn, by the convex hull of theta' (exact for a turn
    at a constant rate), rad/s."""
    theta = np.asarray(turn.theta, dtype=float)
    if theta.size < 2:
        return 0.0
    return float(np.abs((theta.size - 1) * np.diff(theta)).max()) / turn.duration
