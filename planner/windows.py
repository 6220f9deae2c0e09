"""Where each disc's clearance is imposed: sample windows along the curve, with margins.

The NLP imposes a disc's clearance at K normalised instants (parameters of the solver, see
:class:`planner.nlp.ParameterLayout`). They go where the curve passes near the disc, and
the disc's radius grows by a margin that keeps the curve out of it between two samples.
Certification of the final curve decides; where it fails, :func:`widen` moves the window
or grows the margin for the next solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner import bezier
from planner.problem import Problem

FloatArray = NDArray[np.float64]

#: Grid on which windows are placed (normalised time).
_WINDOW_GRID = np.linspace(0.0, 1.0, 401)


@dataclass(frozen=True)
class DiscWindows:
    """Where each disc's clearance is imposed, and the margins that absorb the dip between.

    Attributes
    ----------
    times : ndarray, shape (M, K)
        Normalised sample times per disc.
    margins : ndarray, shape (M,)
        Extra radius per disc, m.
    """

    times: FloatArray
    margins: FloatArray


def place_windows(
    problem: Problem,
    points: FloatArray,
    count: int,
    only: FloatArray | None = None,
    previous: DiscWindows | None = None,
) -> DiscWindows:
    """Put each disc's K samples where a curve passes near it, with a margin for the gaps.

    A disc's window spans the normalised times where the curve's clearance from it is below
    ``max(R / 2, 0.1 m)`` (or the closest approach if it never is), padded by 10% and 0.03.
    A straight chord ``l`` between two samples at distance R + m from the centre keeps out of
    the disc when :math:`m = \\sqrt{R^2 + l^2/4} - R` (about :math:`l^2 / (8 R)` for a large
    disc), with :math:`l \\approx 1.2 |Z'| \\Delta\\tau`; that is the initial margin.
    Certification afterwards decides.

    Parameters
    ----------
    problem : Problem
    points : ndarray, shape (n + 1, 2)
        Control points of the curve (a guess or the last solution).
    count : int
        Samples per disc.
    only : bool ndarray, shape (M,), optional
        Re-place only these discs and keep the others from ``previous``.
    """
    centres = problem.disc_centres
    radii = np.asarray(problem.inflated_radii, dtype=float)
    placed = disc_windows(centres, radii, points, count)
    times, margins = placed.times, placed.margins
    if previous is not None:
        margins = np.maximum(margins, previous.margins)
        if only is not None:
            keep = ~np.asarray(only, dtype=bool)
            times[keep], margins[keep] = previous.times[keep], previous.margins[keep]
    return DiscWindows(times, margins)


def disc_windows(
    centres: FloatArray,
    radii: FloatArray,
    points: FloatArray,
    count: int,
    near: FloatArray | None = None,
    fixed_ends: tuple[bool, bool] = (True, True),
) -> DiscWindows:
    """The windows and initial margins of :func:`place_windows` for discs given as arrays:
    ``centres`` (M, 2) and inflated ``radii`` (M,), in m. A window spans where the curve
    comes within ``near`` (M,) m of its disc; ``max(R / 2, 0.1 m)`` by default.
    ``fixed_ends`` says which of the curve's ends are the plan's own start and goal (a
    piece's join is not), where a window's margin stays under the end's clearance."""
    if radii.size == 0:  # nothing to place: skip the curve's evaluation
        return DiscWindows(np.zeros((0, count)), np.zeros(0))
    values = bezier.evaluate(points, _WINDOW_GRID, 1)
    z, speed = values[0], np.hypot(values[1][:, 0], values[1][:, 1])
    # Clearance of every grid point from every disc, (M, G).
    gap = np.hypot(z[:, 0] - centres[:, 0:1], z[:, 1] - centres[:, 1:2]) - radii[:, None]
    reach = np.maximum(0.5 * radii, 0.1) if near is None else np.asarray(near, dtype=float)
    near = gap < reach[:, None]
    closest = _WINDOW_GRID[np.argmin(gap, axis=1)]
    any_near = near.any(axis=1)
    lo = np.where(any_near, np.where(near, _WINDOW_GRID, np.inf).min(axis=1), closest)
    hi = np.where(any_near, np.where(near, _WINDOW_GRID, -np.inf).max(axis=1), closest)
    pad = 0.1 * (hi - lo) + 0.03
    lo, hi = np.maximum(0.0, lo - pad), np.minimum(1.0, hi + pad)
    times = np.linspace(lo, hi, count, axis=1)
    inside = (lo[:, None] <= _WINDOW_GRID) & (hi[:, None] >= _WINDOW_GRID)
    chord = 1.2 * np.where(inside, speed, 0.0).max(axis=1) * (hi - lo) / (count - 1)
    # A straight chord between two samples at distance R + m from the centre keeps out of
    # the disc when (R + m)^2 >= R^2 + (l / 2)^2: m = sqrt(R^2 + l^2 / 4) - R, which is
    # l^2 / (8 R) for a large disc and l / 2 for a tiny one.
    margins = np.sqrt(radii**2 + chord**2 / 4) - radii
    # A window that reaches an end has a sample at it, whose row is the end's own clearance
    # (the end is given): a margin above it leaves the NLP no feasible point. Half of it is
    # kept there; certification decides whether the chords next to the end keep out.
    for end, at, fixed in ((0, lo <= 0.0, fixed_ends[0]), (-1, hi >= 1.0, fixed_ends[1])):
        if fixed:
            end_gap = np.hypot(*(z[end] - centres).T) - radii
            margins = np.where(at, np.minimum(margins, 0.5 * np.maximum(end_gap, 0.0)), margins)
    return DiscWindows(times, margins)


def widen(
    problem: Problem, windows: DiscWindows, certified: FloatArray, points: FloatArray
) -> DiscWindows:
    """Windows and margins for the next solve of a curve that crossed some discs.

    A disc whose certified clearance (``certified``, shape (M,), m) is negative gets its
    samples moved to where the curve with control ``points`` now passes it, if the
    violation lies outside its window; inside, its margin grows by 1.5 times the deficit.
    """
    violated = certified < 0.0
    margins = windows.margins.copy()
    move = np.zeros_like(violated)
    grid = np.linspace(0.0, 1.0, 2001)
    z = bezier.evaluate(points, grid)[0]
    for i in np.flatnonzero(violated):
        d = problem.obstacles[i]
        worst = grid[int(np.argmin(np.hypot(z[:, 0] - d.x, z[:, 1] - d.y)))]
        if windows.times[i, 0] <= worst <= windows.times[i, -1]:
            margins[i] += 1.5 * (-certified[i]) + 1e-6
        else:
            move[i] = True
    widened = DiscWindows(windows.times, margins)
    if np.any(move):
        widened = place_windows(
            problem, points, windows.times.shape[1], only=move, previous=widened
        )
    return widened
