"""OMPL 2.0.1 as a peer on the long fields: RRTConnect and BIT*, judged by our cost.

Neither planner is part of the library; they answer "what would a sampling planner give
here?". Each path is checked again, independently of OMPL, on a dense sample of its own
points, and priced under our ``J = integral (v^2 + w_omega omega^2) dt + w_T T_f`` at the best
speed profile along it: for a fixed path driven forward with rest ends that is

    J* = 2 integral sqrt(w_T (1 + w_omega kappa^2)) ds,

an infimum (``docs/benchmarks.md`` derives it). A turn in place by ``a`` rad, the limit of a
vanishing arc, adds ``2 sqrt(w_omega w_T) |a|``.

- RRTConnect plans in the plane (the robot is a disc, so position is its whole collision
  state) and OMPL's simplifier shortens the polyline. It is priced as a differential drive
  drives it: straight pieces with turns in place at the start, at every corner and at the
  goal, which is exactly the path it returned (smoothing it would be our planner's work).
- BIT* plans in OMPL's Dubins space (forward arcs of radius :data:`TURNING_RADIUS` and
  straight pieces, so it meets the end headings) for a fixed budget of time, minimising
  path length; it uses its whole budget.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from planner import Plan, Pose, Problem, Weights

try:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou
except ImportError:  # the benchmark says so and skips its OMPL section
    ob = og = ou = None

#: The Dubins turning radius, m (the issue's figures used 0.3 m).
TURNING_RADIUS = 0.3
#: OMPL's collision checks along a motion are this far apart at most, m; each checked state
#: must clear every inflated disc by half of it, so no point between two of them can be in a
#: disc: a motion OMPL accepts is collision-free, not only at its samples.
CHECK_STEP = 0.02
#: The independent check samples each returned path at least this densely, m; between two
#: samples outside a disc of radius r the path can enter it by at most VERIFY_STEP^2 / (8 r),
#: under 1 um here.
VERIFY_STEP = 1e-3
#: BIT*'s budgets, s.
BIT_STAR_BUDGETS = (0.05, 0.2, 1.0)
#: RRTConnect stops at its first path; this only bounds a search that finds none, s.
RRT_CONNECT_LIMIT = 1.0
#: The cell of the grid that sorts the discs for OMPL's point test, m.
BUCKET = 0.25
#: The planning box extends the scene's bounding box by this much, m (as ``route_exists``).
BOX_MARGIN = 2.0


@dataclass(frozen=True)
class PeerRun:
    """One OMPL planner on one problem.

    Attributes
    ----------
    planner : str
        ``"RRTConnect"`` or ``"BIT* <budget> s"``.
    solved : bool
        OMPL reported an exact solution.
    safe : bool
        Solved, and the independent dense check found every sample outside every inflated
        disc.
    time_ms : float
        Wall time of the query (OMPL's setup, search and simplification, with its calls of
        our point test; not the point test's construction), ms.
    clearance : float
        Smallest sampled distance to an inflated disc, m (``nan`` when not solved).
    cost : float
        :func:`cost_lower_bound` of the path under the problem's weights (``nan`` when not
        safe).
    poses : ndarray, shape (n, 3), or None
        The path as priced, ``(x, y, theta)`` in m and rad: RRTConnect's corners, each twice
        with its headings in and out; BIT*'s Dubins curve sampled at most
        :data:`VERIFY_STEP` apart. ``None`` when not solved.
    """

    planner: str
    solved: bool
    safe: bool
    time_ms: float
    clearance: float
    cost: float
    poses: np.ndarray | None = None


def available() -> bool:
    """Whether OMPL's Python bindings are importable."""
    return ob is not None


def cost_lower_bound(poses: np.ndarray, weights: Weights) -> float:
    """The least ``J`` over forward speed profiles along a path with rest ends.

    Parameters
    ----------
    poses : ndarray, shape (n, 3)
        ``(x, y, theta)`` along the path, m and rad. Each step between two rows is taken as a
        piece of constant curvature: an arc through both points whose heading turns by the
        wrapped heading change (a straight piece when it is 0, a turn in place when the
        points coincide), so dense samples of a smooth path, and a polyline with its turns
        in place, are both exact.
    weights : Weights
        ``w_omega`` ((m/rad)^2) and ``w_T`` (m^2/s^2).

    Returns
    -------
    float
        ``2 sum_k sqrt(w_T (ds_k^2 + w_omega dtheta_k^2))``, the integral
        ``2 integral sqrt(w_T (1 + w_omega kappa^2)) ds`` of the path.
    """
    chords = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    turns = _wrap(np.diff(poses[:, 2]))
    half = np.abs(turns) / 2
    # The arc through two points whose heading turns by 2h is h / sin(h) times its chord.
    arcs = chords * np.where(half > 1e-9, half / np.sin(np.maximum(half, 1e-9)), 1.0)
    return float(2 * np.sum(np.sqrt(weights.time * (arcs**2 + weights.omega * turns**2))))


def polyline_poses(points: np.ndarray, start_heading: float, goal_heading: float) -> np.ndarray:
    """A polyline driven straight with turns in place, as poses for :func:`cost_lower_bound`.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        The corners, m, from start to goal.
    start_heading, goal_heading : float
        The headings at rest at both ends, rad.

    Returns
    -------
    ndarray, shape (2 n, 3)
        Each corner twice, with the heading it arrives with and the one it leaves with.
    """
    directions = np.arctan2(*np.diff(points, axis=0).T[::-1])
    arriving = np.concatenate([[start_heading], directions])
    leaving = np.concatenate([directions, [goal_heading]])
    headings = np.stack([arriving, leaving], axis=1).reshape(-1)
    return np.column_stack([np.repeat(points, 2, axis=0), headings])


def dense_clearance(points: np.ndarray, problem: Problem) -> float:
    """The smallest distance from ``points`` to an inflated disc, m (negative inside one).

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        Positions, m.
    problem : Problem
        Its discs and robot radius.
    """
    if not problem.obstacles:
        return math.inf
    centres = np.array([[d.x, d.y] for d in problem.obstacles])
    radii = np.array(problem.inflated_radii)
    nearest = math.inf
    for chunk in np.array_split(points, max(1, len(points) // 4096)):
        gaps = np.hypot(*(chunk[:, None, :] - centres[None, :, :]).transpose(2, 0, 1)) - radii
        nearest = min(nearest, float(gaps.min()))
    return nearest


def densify_polyline(points: np.ndarray, step: float = VERIFY_STEP) -> np.ndarray:
    """Points along a polyline at most ``step`` m apart, its corners included.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        The corners, m.
    step : float
        The largest spacing, m.

    Returns
    -------
    ndarray, shape (m, 2)
    """
    pieces = [points[:1]]
    for a, b in itertools.pairwise(points):
        count = max(1, math.ceil(math.hypot(*(b - a)) / step))
        pieces.append(a + np.linspace(0.0, 1.0, count + 1)[1:, None] * (b - a))
    return np.concatenate(pieces)


def run_peers(
    problem: Problem, budgets: tuple[float, ...] = BIT_STAR_BUDGETS, seed: int = 1
) -> list[PeerRun]:
    """RRTConnect, then BIT* for each of ``budgets``, on ``problem``.

    Parameters
    ----------
    problem : Problem
        A rest-to-rest problem with discs.
    budgets : tuple of float
        BIT*'s times, s.
    seed : int
        OMPL's global random seed, set before the first query of the process (later
        calls cannot change it).
    """
    _quiet(seed)
    # Built once per scene and not timed, as our solvers' builds are not.
    clear = _is_clear(problem, CHECK_STEP / 2)
    return [_rrt_connect(problem, clear)] + [_bit_star(problem, clear, t) for t in budgets]


def _quiet(seed: int) -> None:
    ou.setLogLevel(ou.LOG_ERROR)  # each solve logs its progress at INFO
    if not getattr(_quiet, "seeded", False):
        ou.RNG.setSeed(seed)
        _quiet.seeded = True  # type: ignore[attr-defined]


def _wrap(angles: np.ndarray) -> np.ndarray:
    return (angles + math.pi) % (2 * math.pi) - math.pi


def _is_clear(problem: Problem, margin: float) -> Callable[[float, float], bool]:
    """A point test: does ``(x, y)`` clear every inflated disc by more than ``margin``?

    OMPL calls it from C++ for every checked state, so it looks only at the discs that
    reach the point's cell of a :data:`BUCKET` m grid.
    """
    buckets: dict[tuple[int, int], list[tuple[float, float, float]]] = {}
    for d, radius in zip(problem.obstacles, problem.inflated_radii, strict=True):
        reach = radius + margin
        for i in range(math.floor((d.x - reach) / BUCKET), math.floor((d.x + reach) / BUCKET) + 1):
            for j in range(
                math.floor((d.y - reach) / BUCKET), math.floor((d.y + reach) / BUCKET) + 1
            ):
                nearest_x = min(max(d.x, i * BUCKET), (i + 1) * BUCKET)
                nearest_y = min(max(d.y, j * BUCKET), (j + 1) * BUCKET)
                if math.hypot(nearest_x - d.x, nearest_y - d.y) <= reach:
                    buckets.setdefault((i, j), []).append((d.x, d.y, reach**2))

    def clear(x: float, y: float) -> bool:
        for cx, cy, limit in buckets.get((math.floor(x / BUCKET), math.floor(y / BUCKET)), ()):
            if (x - cx) ** 2 + (y - cy) ** 2 <= limit:
                return False
        return True

    return clear


def _box(problem: Problem) -> ob.RealVectorBounds:
    xs = [problem.start.x, problem.goal.x] + [d.x for d in problem.obstacles]
    ys = [problem.start.y, problem.goal.y] + [d.y for d in problem.obstacles]
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, min(xs) - BOX_MARGIN)
    bounds.setHigh(0, max(xs) + BOX_MARGIN)
    bounds.setLow(1, min(ys) - BOX_MARGIN)
    bounds.setHigh(1, max(ys) + BOX_MARGIN)
    return bounds


def _checked(space: ob.StateSpace, validity: Callable[[ob.State], bool]) -> ob.SpaceInformation:
    """Space information whose motions are checked every :data:`CHECK_STEP` m at most."""
    info = ob.SpaceInformation(space)
    info.setStateValidityChecker(validity)
    info.setStateValidityCheckingResolution(CHECK_STEP / space.getMaximumExtent())
    info.setup()
    return info


def _search(
    space: ob.StateSpace,
    validity: Callable[[ob.State], bool],
    place: Callable[[ob.State, Pose], None],
    problem: Problem,
    planner: Callable[[ob.SpaceInformation], ob.Planner],
    seconds: float,
) -> og.SimpleSetup:
    """One OMPL query from ``problem``'s start to its goal; ``place`` writes a pose into a
    state of ``space``. For BIT* (an optimising planner) it sets path length as the
    objective with a cost threshold of 0, never met, so that it refines for all ``seconds``.
    """
    space.setBounds(_box(problem))
    info = _checked(space, validity)
    setup = og.SimpleSetup(info)
    ends = []
    for pose in (problem.start, problem.goal):
        state = space.allocState()
        place(state, pose)
        ends.append(state)
    setup.setStartAndGoalStates(*ends)
    chosen = planner(info)
    if isinstance(chosen, og.BITstar):
        objective = ob.PathLengthOptimizationObjective(info)
        objective.setCostThreshold(ob.Cost(0.0))
        setup.setOptimizationObjective(objective)
    setup.setPlanner(chosen)
    setup.solve(seconds)
    return setup


def _place_point(state: ob.State, pose: Pose) -> None:
    state[0], state[1] = pose.x, pose.y


def _place_pose(state: ob.State, pose: Pose) -> None:
    state.setX(pose.x)
    state.setY(pose.y)
    state.setYaw(pose.theta)


def _rrt_connect(problem: Problem, clear: Callable[[float, float], bool]) -> PeerRun:
    """RRTConnect in the plane, its path simplified as OMPL's ``simplifySolution`` does."""
    began = time.perf_counter()
    space = ob.RealVectorStateSpace(2)
    setup = _search(
        space, lambda s: clear(s[0], s[1]), _place_point, problem, og.RRTConnect, RRT_CONNECT_LIMIT
    )
    solved = setup.haveExactSolutionPath()
    if solved:
        setup.simplifySolution()
    elapsed = 1e3 * (time.perf_counter() - began)
    if not solved:
        return PeerRun("RRTConnect", False, False, elapsed, math.nan, math.nan)
    points = np.array([[s[0], s[1]] for s in setup.getSolutionPath().getStates()])
    clearance = dense_clearance(densify_polyline(points), problem)
    poses = polyline_poses(points, problem.start.theta, problem.goal.theta)
    cost = cost_lower_bound(poses, problem.weights) if clearance >= 0 else math.nan
    return PeerRun("RRTConnect", True, clearance >= 0, elapsed, clearance, cost, poses)


def _bit_star(problem: Problem, clear: Callable[[float, float], bool], budget: float) -> PeerRun:
    """BIT* in the Dubins space for ``budget`` s, minimising path length."""
    began = time.perf_counter()
    space = ob.DubinsStateSpace(TURNING_RADIUS)
    setup = _search(
        space, lambda s: clear(s.getX(), s.getY()), _place_pose, problem, og.BITstar, budget
    )
    solved = setup.haveExactSolutionPath()
    elapsed = 1e3 * (time.perf_counter() - began)
    name = f"BIT* {budget:g} s"
    if not solved:
        return PeerRun(name, False, False, elapsed, math.nan, math.nan)
    path = og.PathGeometric(setup.getSolutionPath())
    path.interpolate(math.ceil(2 * path.length() / VERIFY_STEP) + 1)  # 0.5 mm nominal
    poses = np.array([[s.getX(), s.getY(), s.getYaw()] for s in path.getStates()])
    spacing = float(np.hypot(*np.diff(poses[:, :2], axis=0).T).max())
    clearance = dense_clearance(poses[:, :2], problem)
    safe = clearance >= 0 and spacing <= VERIFY_STEP
    cost = cost_lower_bound(poses, problem.weights) if safe else math.nan
    return PeerRun(name, True, safe, elapsed, clearance, cost, poses)


@dataclass(frozen=True)
class OurRun:
    """Our planner on one problem: a safe plan or not, its warm time (ms), its cost ``J``,
    and :func:`cost_lower_bound` of its own path (what the best speed profile would give)."""

    safe: bool
    time_ms: float
    cost: float
    path_bound: float = math.nan


def plan_poses(result: Plan, samples: int = 20001) -> np.ndarray:
    """Our plan's poses at ``samples`` equally spaced times, shape (samples, 3), m and rad;
    on a 20 m field ten times as many change its :func:`cost_lower_bound` by about 1e-8 of it."""
    trajectory = result.phases.sample(np.linspace(0.0, result.final_time, samples))
    return np.column_stack([trajectory.x, trajectory.y, trajectory.theta])


#: One group of fields for :func:`comparison_lines`: its label, problems and our runs.
Group = tuple[str, list[Problem], list[OurRun]]

COMPARISON_HEADER = (
    "| fields | planner | success | solved but crossing a disc | median ms | p90 ms "
    "| median cost | cost / our J: median (range) | cost / our path's least J |"
)


def comparison_lines(
    groups: list[Group], budgets: tuple[float, ...] = BIT_STAR_BUDGETS
) -> list[str]:
    """The OMPL table: each group's rows (ours, then each OMPL planner), then all fields.

    Parameters
    ----------
    groups : list of Group
        The fields, grouped as the long-fields table groups them, with our runs on them.
    budgets : tuple of float
        BIT*'s times, s.

    Returns
    -------
    list of str
        Markdown lines, or one line saying OMPL is not installed.
    """
    if not available():
        return [
            "\nOMPL: not installed (`pip install -e '.[bench]'`), so its comparison is skipped."
        ]
    lines = [
        f"\nOMPL 2.0.1 on the same fields (RRTConnect in the plane, simplified; BIT* in the "
        f"Dubins space, radius {TURNING_RADIUS:g} m; their cost is the least J of their path, "
        f"turns in place at RRTConnect's corners):\n",
        COMPARISON_HEADER,
        "|" + "---|" * (COMPARISON_HEADER.count("|") - 1),
    ]
    every_ours: list[OurRun] = []
    every_theirs: list[list[PeerRun]] = []
    for label, problems, ours in groups:
        # Their paths are dropped once priced: BIT*'s dense samples add up to 100 MB.
        theirs = [
            [replace(run, poses=None) for run in run_peers(problem, budgets)]
            for problem in problems
        ]
        lines += _group_rows(label, ours, theirs)
        every_ours += ours
        every_theirs += theirs
    lines += _group_rows(f"all {len(every_ours)}", every_ours, every_theirs)
    return lines


def _group_rows(label: str, ours: list[OurRun], theirs: list[list[PeerRun]]) -> list[str]:
    """Our row and one per OMPL planner; ``theirs[i][k]`` is planner k on field i."""
    rows = [_row(label, "uniplan", ours, ours)]
    for k, name in enumerate(run.planner for run in theirs[0]):
        rows.append(_row(label, name, [runs[k] for runs in theirs], ours))
    return rows


def _row(label: str, name: str, runs: list[OurRun] | list[PeerRun], ours: list[OurRun]) -> str:
    """One planner's row; the two ratios are taken over the fields where both succeed."""
    times = [run.time_ms for run in runs]
    costs = [run.cost for run in runs if run.safe]
    crossing = "-" if name == "uniplan" else str(sum(r.solved and not r.safe for r in runs))
    both = [(t, o) for t, o in zip(runs, ours, strict=True) if t.safe and o.safe]
    return (
        f"| {label} | {name} | {sum(r.safe for r in runs)}/{len(runs)} | {crossing} "
        f"| {np.median(times):.1f} | {np.percentile(times, 90):.1f} "
        f"| {np.median(costs) if costs else math.nan:.2f} "
        f"| {_spread([t.cost / o.cost for t, o in both])} "
        f"| {_spread([t.cost / o.path_bound for t, o in both])} |"
    )


def _spread(ratios: list[float]) -> str:
    """``median (min-max)`` to 2 decimals, or ``-`` for none."""
    if not ratios:
        return "-"
    return f"{np.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})"
