"""Collision-free initial guesses: shortest paths on a tangent graph of the inflated discs.

A local NLP converges to the optimum of the homotopy class its initial guess lies in, and an
initial guess through a disc may not converge at all. The guess here is a polyline through the
free plane: the start, vertices of polygons that circumscribe each inflated disc (their edges
lie outside the disc, so they approximate the
tangent graph), and the goal; the headings enter when the polyline is smoothed
(:func:`smooth_path`). A* on the visibility
graph gives the shortest such path; penalising the edges of a found path gives alternatives in
other homotopy classes.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Iterator

import numpy as np
from numpy.typing import NDArray

from planner.problem import Problem

FloatArray = NDArray[np.float64]


def _segments_clear(
    start: FloatArray, ends: FloatArray, centres: FloatArray, radii: FloatArray
) -> NDArray[np.bool_]:
    """Whether each segment from ``start`` to ``ends[i]`` keeps out of every disc; (S,).

    With d = b - a and r = c - a, the closest point of the segment to a centre c is at
    u = clip(r.d / |d|^2, 0, 1), and its squared distance is
    |r|^2 - u (2 r.d - u |d|^2); the r.d of every pair is one (S, 2) x (2, M) product, and
    the rest is computed in place on that (S, M) array.
    """
    if centres.shape[0] == 0:
        return np.ones(ends.shape[0], dtype=bool)
    d, r = ends - start, centres - start
    length2 = np.maximum(np.einsum("sd,sd->s", d, d), 1e-300)[:, None]
    dot = d @ r.T  # r.d, (S, M)
    u = np.clip(dot / length2, 0.0, 1.0)
    gap = u * length2  # then u (u |d|^2 - 2 r.d) + |r|^2 - R^2, in place
    gap -= 2.0 * dot
    gap *= u
    gap += np.einsum("md,md->m", r, r) - radii * radii
    return np.all(gap > 0.0, axis=1)


def _shortest_path(
    row: Callable[[int], FloatArray], nodes: FloatArray, source: int, target: int
) -> list[int] | None:
    """A* from ``source`` to ``target``; ``row(i)`` gives node i's edge weights (inf: none).

    The straight-line distance to the target is the heuristic: every edge weighs at least its
    length (penalised edges more), so it never overestimates and the path is a shortest one,
    as Dijkstra's would be, while far fewer nodes are expanded (and asked for their edges).
    """
    n = nodes.shape[0]
    remaining = np.linalg.norm(nodes - nodes[target], axis=1)
    dist = np.full(n, np.inf)
    prev = np.full(n, -1)
    dist[source] = 0.0
    heap = [(float(remaining[source]), source)]
    done = np.zeros(n, dtype=bool)
    while heap:
        _, i = heapq.heappop(heap)
        if done[i]:
            continue
        done[i] = True
        if i == target:
            break
        candidate = dist[i] + row(i)
        better = np.flatnonzero((candidate < dist) & ~done)
        dist[better] = candidate[better]
        prev[better] = i
        for j, estimate in zip(
            better.tolist(), (candidate + remaining)[better].tolist(), strict=True
        ):
            heapq.heappush(heap, (estimate, j))
    if not np.isfinite(dist[target]):
        return None
    path = [target]
    while path[-1] != source:
        path.append(int(prev[path[-1]]))
    return path[::-1]


def polyline_guesses(problem: Problem, count: int = 3) -> list[FloatArray]:
    """Up to ``count`` collision-free polylines from start to goal, shortest first.

    See :func:`iter_routes`, of which this takes the first ``count``.
    """
    return list(itertools.islice(iter_routes(problem), count))


def iter_routes(
    problem: Problem,
    limit: int = 9,
    *,
    turn_at_rest: bool = True,
    graph: Iterator[FloatArray] | None = None,
) -> Iterator[FloatArray]:
    """Routes of :func:`graph_routes`, with U-turn waypoints where an end heading points back.

    A route that leaves against the start heading (or arrives against the goal heading)
    would make its smoothed path stop and reverse where the end moves. A waypoint a turning
    radius ahead and to the side turns it into a loop; both sides are offered, the goal's
    side first. The waypoints are not on the visibility graph, so a loop that crosses a disc
    is dropped, unless no other guess is left for that route.

    At an end at rest the robot can instead turn almost in place (the speed, and with it the
    cost of turning, is near zero there), which is what its optimal plans do. With
    ``turn_at_rest`` the route is then offered as it is first, and the loops after it: the
    smoothed route leaves along the heading and curls back onto the route, close to that
    optimum. Without it the loops come first and the route after them: the fast paths reach
    the same plans from the route in fewer iterations, but Ipopt alone is more robust from
    the loops (docs/tuning.md), so the planner puts the route first only where the fast
    paths solve first. A route that
    leaves nearly straight back (:data:`STRAIGHT_BACK`) would stop on a cusp, and only the
    loops are offered there. ``graph`` replaces :func:`graph_routes` as the source of routes
    (a caller that keeps them).
    """
    start = np.array([problem.start.x, problem.start.y])
    goal = np.array([problem.goal.x, problem.goal.y])
    e_start = np.array([math.cos(problem.start.theta), math.sin(problem.start.theta)])
    e_goal = np.array([math.cos(problem.goal.theta), math.sin(problem.goal.theta)])
    radius = 0.5 * float(np.linalg.norm(goal - start))
    centres = problem.disc_centres
    radii = np.array(problem.inflated_radii, dtype=float)
    for route in graph_routes(problem, limit) if graph is None else graph:
        first, last = route[1] - route[0], route[-1] - route[-2]
        back_start = float(first @ e_start) < 0
        back_goal = float(last @ e_goal) < 0
        if not (back_start or back_goal):
            yield route
            continue
        loop_needed = _needs_loop(first, e_start, problem.start.v) or _needs_loop(
            last, e_goal, problem.goal.v
        )
        loops = _u_turn_loops(
            route, (start, e_start, back_start), (goal, e_goal, back_goal), radius
        )
        # The waypoints are not on the graph: a loop may cross a disc. Clear loops only, or
        # all of them where the route itself cannot be used and none is clear.
        clear = [loop for loop in loops if _polyline_clear(loop, centres, radii)]
        if loop_needed:
            yield from clear or loops
        elif turn_at_rest:  # the ends that point back are at rest: turn there, loop after
            yield route
            yield from clear
        else:  # Ipopt is more robust from the loops; the turn at rest comes after them
            yield from clear
            yield route


def _u_turn_loops(
    route: FloatArray,
    start: tuple[FloatArray, FloatArray, bool],
    goal: tuple[FloatArray, FloatArray, bool],
    radius: float,
) -> list[FloatArray]:
    """The route with a U-turn waypoint at each end that points back, on either side.

    ``start`` and ``goal`` are (position, heading unit vector, points back); ``radius`` is the
    turning radius. Returns one route a side, the goal's side first.
    """
    (p_start, e_start, back_start), (p_goal, e_goal, back_goal) = start, goal
    loops = []
    for side in (1.0, -1.0):
        points = list(route)
        if back_start:
            normal = _towards(e_start, p_goal - p_start) * side
            points.insert(1, p_start + radius * (e_start + normal))
        if back_goal:
            normal = _towards(-e_goal, p_start - p_goal) * side
            points.insert(len(points) - 1, p_goal - radius * (e_goal - normal))
        loops.append(np.array(points))
    return loops


#: At an end at rest, a route that leaves against the heading within this angle of straight
#: back (rad) still gets the U-turn waypoints: straight back, the smoothed path has no side
#: to turn to and stops on a cusp, or takes hundreds of iterations (docs/tuning.md).
STRAIGHT_BACK = 0.15


def turns_at_rest(problem: Problem) -> bool:
    """Whether the robot must turn at an end at rest: the start heading points away from
    the goal, or the goal heading points back at the start.

    Its optimal plans usually turn almost in place at that end, with the slowest speed ramp
    the planner allows: the end's ramp parameter lies on its bound at the optimum, where
    Newton's method (which needs an interior optimum) rarely ends, so the planner skips it
    there (docs/tuning.md).
    """
    route = np.array([problem.goal.x - problem.start.x, problem.goal.y - problem.start.y])
    return any(
        end.v == 0.0 and float(route @ [math.cos(end.theta), math.sin(end.theta)]) < 0.0
        for end in (problem.start, problem.goal)
    )


def _needs_loop(segment: FloatArray, heading: FloatArray, speed: float) -> bool:
    """Whether a route's end segment runs against the end's heading in a way that needs a
    U-turn waypoint: always when the end moves, and at rest only nearly straight back.

    ``segment`` is the first segment at the start and the last (arriving) one at the goal,
    both in the direction of travel, so either runs against its heading when
    ``segment . heading < 0``."""
    along = float(segment @ heading)
    if along >= 0.0:
        return False
    if speed > 0.0:
        return True
    side = abs(float(segment[0] * heading[1] - segment[1] * heading[0]))
    return side < math.sin(STRAIGHT_BACK) * float(np.hypot(*segment))


def _polyline_clear(polyline: FloatArray, centres: FloatArray, radii: FloatArray) -> bool:
    """Whether every segment of a polyline keeps out of every disc."""
    return all(
        bool(_segments_clear(a, b[None], centres, radii)[0])
        for a, b in itertools.pairwise(polyline)
    )


def _towards(direction: FloatArray, target: FloatArray) -> FloatArray:
    """The unit normal of ``direction`` on the side of ``target`` (left if straight ahead)."""
    normal = np.array([-direction[1], direction[0]])
    return normal if float(normal @ target) >= 0 else -normal


def graph_routes(
    problem: Problem, limit: int = 9, *, margin: float | None = None, sides: int | None = None
) -> Iterator[FloatArray]:
    """Collision-free polylines from start to goal, shortest first, computed on demand.

    Parameters
    ----------
    problem : Problem
    limit : int
        Most shortest-path searches to run.
    margin : float, optional
        How far (m) the circumscribing polygons stand off each inflated disc. By default
        ``max(min(0.1 R, 0.05 D), 0.02 D)`` with D = |goal - start|: room for a smooth
        curve to follow the route.
        A polyline driven as it is needs far less, and a smaller margin opens gaps.
    sides : int, optional
        Vertices of each polygon: by default 12, or 8 with more than 16 discs. More sides
        waste less of a gap.

    Yields
    ------
    ndarray, shape (K, 2)
        Each begins at the start and ends at the goal (m). Nothing is yielded only when the
        discs wall the goal off from the start.
    """
    start = np.array([problem.start.x, problem.start.y])
    goal = np.array([problem.goal.x, problem.goal.y])
    centres = problem.disc_centres
    radii = np.array(problem.inflated_radii, dtype=float)
    distance = float(np.linalg.norm(goal - start))
    if radii.size == 0:  # nothing in the way: the straight line is the only route
        yield np.array([start, goal])
        return
    if sides is None:
        sides = 12 if len(radii) <= 16 else 8
    scale = max(distance, 1e-3)
    # The stand-off scales with the disc, but never beyond 5% of the trip: 10% of a disc
    # far larger than the scene (1e4 m under a 400 m trip) put the route 1 km up.
    offset = (
        np.maximum(np.minimum(0.1 * radii, 0.05 * scale), 0.02 * scale)
        if margin is None
        else margin
    )
    nodes = _graph_nodes(start, goal, centres, radii, offset, sides)
    yield from _distinct_routes(_VisibilityGraph(nodes, centres, radii), limit)


def _distinct_routes(graph: _VisibilityGraph, limit: int) -> Iterator[FloatArray]:
    """Shortest paths from node 0 (the start) to node 1 (the goal), each new one yielded,
    with the edges of every path found penalised for the next search."""
    seen: set[tuple[int, ...]] = set()
    previous: tuple[int, ...] | None = None
    for _ in range(limit):
        path = _shortest_path(graph.row, graph.nodes, 0, 1)
        if path is None:
            return
        key = tuple(path)
        if key == previous:
            return  # penalties no longer change the route
        previous = key
        if key not in seen:
            seen.add(key)
            yield graph.nodes[list(path)]
        for a, b in itertools.pairwise(path):
            graph.penalty[a, b] *= 4.0
            graph.penalty[b, a] *= 4.0


def _graph_nodes(
    start: FloatArray,
    goal: FloatArray,
    centres: FloatArray,
    radii: FloatArray,
    offset: float | FloatArray,
    sides: int,
) -> FloatArray:
    """Start, goal, and the vertices of a polygon of ``sides`` around each disc, ``offset``
    (m) off it, that lie outside every disc; shape (N, 2)."""
    reach = radii + np.broadcast_to(offset, radii.shape)
    scale = max(float(np.linalg.norm(goal - start)), 1e-3)
    corners = [
        _ring(centre, r, start, goal, scale, sides)
        for centre, r in zip(centres, reach, strict=True)
    ]
    nodes = np.concatenate([[start, goal], *corners])
    inside = np.any(np.linalg.norm(nodes[:, None, :] - centres[None], axis=2) <= radii, axis=1)
    inside[:2] = False
    return nodes[~inside]


def _ring(
    centre: FloatArray, reach: float, start: FloatArray, goal: FloatArray, scale: float, sides: int
) -> FloatArray:
    """``sides`` polygon vertices around a disc grown to radius ``reach``, shape (sides, 2).

    A disc no larger than the scene (the trip's length ``scale``) gets a whole polygon. A
    larger one gets its vertices on the arc within about 2 ``scale`` of the point nearest
    the start-goal segment: a whole 12-gon around a disc of 1e4 m has vertices 373 m off it
    and 5 km apart, none of them near a 400 m trip.
    """
    if reach <= scale:
        angles = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
        step = 2.0 * np.pi / sides
    else:
        chord = goal - start
        u = float(np.clip(np.dot(centre - start, chord) / max(np.dot(chord, chord), 1e-300), 0, 1))
        facing = start + u * chord - centre
        middle = math.atan2(facing[1], facing[0])
        half = min(math.pi * (1 - 1 / sides), 2.0 * scale / reach)
        angles = middle + np.linspace(-half, half, sides)
        step = 2.0 * half / (sides - 1)
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    # A polygon circumscribing a circle of radius r' has its vertices at r' / cos(step / 2).
    return centre + reach / math.cos(0.5 * step) * ring


class _VisibilityGraph:
    """Edges between nodes that see each other past every disc, tested only when needed.

    A* expands few of the nodes, so a node's edges are tested against the discs when it is
    first expanded (one vectorised test of its untested segments) and remembered for the
    later searches. An edge weighs its length times its penalty (1, times 4 for each found
    route it lies on).
    """

    def __init__(self, nodes: FloatArray, centres: FloatArray, radii: FloatArray) -> None:
        self.nodes, self.centres, self.radii = nodes, centres, radii
        n = nodes.shape[0]
        self.lengths: dict[int, FloatArray] = {}  # node i's distances to all, when expanded
        self.visible = np.zeros((n, n), dtype=bool)
        self.tested = np.eye(n, dtype=bool)  # a node has no edge to itself
        self.penalty = np.ones((n, n))

    def row(self, i: int) -> FloatArray:
        """Weights of node i's edges, inf where a disc blocks the segment."""
        todo = np.flatnonzero(~self.tested[i])
        if todo.size:
            clear = _segments_clear(self.nodes[i], self.nodes[todo], self.centres, self.radii)
            self.visible[i, todo] = self.visible[todo, i] = clear
            self.tested[i, todo] = self.tested[todo, i] = True
        lengths = self.lengths.get(i)
        if lengths is None:  # norm, as the full matrix had it: hypot breaks ties otherwise
            lengths = self.lengths[i] = np.linalg.norm(self.nodes - self.nodes[i], axis=1)
        return np.where(self.visible[i], lengths * self.penalty[i], np.inf)


#: The power p of the guesses' speed profile from rest to rest, u' ~ 1 - |2 tau - 1|^p
#: (:func:`time_law`): flat in the middle with ramps at the ends, as optimal plans are
#: (they cruise, and speed up and slow down near the ends), where p = 2, the cubic
#: 3 tau^2 - 2 tau^3, is slow for most of the trip (docs/tuning.md).
TIME_LAW_POWER = 6
#: The power where the robot must turn at a rest end (:func:`turns_at_rest`), and under a
#: turn-rate limit: the cubic's slow ends let the curve swing round almost in place, and
#: turn onto the route within the limit, where a quick ramp heads off (docs/tuning.md).
TURNING_LAW_POWER = 2


def law_power(problem: Problem) -> int:
    """The power of :func:`time_law` for a problem's guesses."""
    turning = turns_at_rest(problem) or problem.limits.omega_max is not None
    return TURNING_LAW_POWER if turning else TIME_LAW_POWER


def time_law(
    tau: FloatArray, rest_start: bool, rest_end: bool, power: int, *, cruise: bool = False
) -> FloatArray:
    """Arc-length fraction u(tau) of a guess along its path: from rest to rest the
    flat-topped profile of an even ``power`` p,

    .. math:: u'(\\tau) = \\frac{p + 1}{p} \\left(1 - |2 \\tau - 1|^p\\right), \\quad
              u(\\tau) = \\frac{(p + 1) \\tau - ((2 \\tau - 1)^{p + 1} + 1) / 2}{p}

    (p = 2: 3 tau^2 - 2 tau^3); u = tau with no end at rest. With one end at rest, u = tau^2
    or 1 - (1 - tau)^2, whose speed runs linearly between rest and the moving end; or with
    ``cruise`` (a line of pieces, over a long route) that end's ramp and a cruise on to the
    moving end,

    .. math:: u'(\\tau) = \\frac{p + 1}{p} \\left(1 - (1 - \\tau)^p\\right), \\quad
              u(\\tau) = \\frac{(p + 1) \\tau - 1 + (1 - \\tau)^{p + 1}}{p}

    from rest (mirrored, :math:`u = ((p + 1) \\tau - \\tau^{p + 1}) / p`, to rest), whose
    :math:`\\int u'^2` is the rest-to-rest profile's (:func:`guess_time`)."""
    if rest_start and rest_end:
        if power == 2:  # the cubic as it always was: its plans move with its last bits
            return 3 * tau**2 - 2 * tau**3
        return ((power + 1) * tau - 0.5 * ((2.0 * tau - 1.0) ** (power + 1) + 1.0)) / power
    if rest_start:
        if cruise:
            return ((power + 1) * tau - 1.0 + (1.0 - tau) ** (power + 1)) / power
        return tau**2
    if rest_end:
        if cruise:
            return ((power + 1) * tau - tau ** (power + 1)) / power
        return 1 - (1 - tau) ** 2
    return tau


def law_peak_speed(rest_start: bool, rest_end: bool, power: int, *, cruise: bool = False) -> float:
    """The largest u'(tau) of :func:`time_law`: a guess's peak speed is that times L / T."""
    if rest_start and rest_end:
        return (power + 1) / power
    if rest_start or rest_end:
        return (power + 1) / power if cruise else 2.0
    return 1.0


def guess_time(problem: Problem, length: float) -> float:
    """T_f minimising E / T + w_T T for a straight rest-to-rest profile over ``length`` m
    along :func:`time_law` of :func:`law_power`, :math:`E = L^2 \\int_0^1 u'^2 d\\tau`
    (1.077 L^2 for p = 6, 1.2 L^2 for the cubic), within the problem's time window; its
    longest time without a time weight. A moving end takes the same time (its cruising law
    has the same energy, :func:`time_law`; the others' speed is set by the end's more than
    by the trip's cost)."""
    lo, hi = problem.time_window
    if problem.weights.time <= 0:
        return hi
    p = law_power(problem)
    energy = ((p + 1) / p) ** 2 * (1.0 - 2.0 / (p + 1) + 1.0 / (2 * p + 1)) * length**2
    return float(min(max(math.sqrt(energy / problem.weights.time), lo), hi))


def path_length(polyline: FloatArray) -> float:
    """Arc length of a polyline, m."""
    return float(np.sum(np.linalg.norm(np.diff(polyline, axis=0), axis=1)))


def smooth_path(
    polyline: FloatArray, e_start: FloatArray, e_goal: FloatArray, fractions: FloatArray
) -> FloatArray:
    """Points of a C1 path through a polyline's vertices, at arc-length-like fractions.

    A piecewise cubic Hermite curve: chord-length parameter, Catmull-Rom tangents inside, and
    tangents along the start and goal headings at the ends (magnitude: the adjacent chord), so
    the path leaves and arrives along the required headings.

    Parameters
    ----------
    polyline : ndarray, shape (K, 2)
    e_start, e_goal : ndarray, shape (2,)
        Unit heading vectors.
    fractions : ndarray, shape (N,)
        Path parameter in [0, 1].

    Returns
    -------
    ndarray, shape (N, 2)
    """
    chords = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    chords = np.maximum(chords, 1e-12)
    knots = np.concatenate([[0.0], np.cumsum(chords)]) / chords.sum()
    k = polyline.shape[0]
    tangents = np.zeros_like(polyline)
    for i in range(1, k - 1):
        # Catmull-Rom on a non-uniform parameter: secant over the two neighbouring knots.
        tangents[i] = (polyline[i + 1] - polyline[i - 1]) / (knots[i + 1] - knots[i - 1])
    span0 = knots[1] - knots[0]
    span1 = knots[-1] - knots[-2]
    tangents[0] = e_start * chords[0] / span0
    tangents[-1] = e_goal * chords[-1] / span1
    u = np.clip(fractions, 0.0, 1.0)
    seg = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, k - 2)
    h = knots[seg + 1] - knots[seg]
    s = ((u - knots[seg]) / h)[:, None]
    h = h[:, None]
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    return (
        h00 * polyline[seg]
        + h10 * h * tangents[seg]
        + h01 * polyline[seg + 1]
        + h11 * h * tangents[seg + 1]
    )
