"""Shortest routes among discs on their exact tangent graph, and the polyline that drives one.

Among discs the shortest path from start to goal is made of straight segments tangent to the
discs and of arcs along their boundaries. The tangent graph holds every such piece:

- nodes: the start, the goal, and the tangent points of the segments below;
- segments: the bitangents of every pair of discs (two outer, and two inner where the discs
  are apart) and the tangents from the start and the goal to every disc, kept where they
  enter no other disc;
- arcs: along each disc's circle between angularly adjacent nodes, kept where they enter no
  other disc (so overlapping discs are handled: their circles cut each other's arcs).

A shortest path on this graph is a shortest path in the free plane, so the search finds a
route whenever start and goal lie in one connected part of the free plane, and otherwise
says which end the discs wall in (:class:`Wall`).

Clearance. The graph is built on discs grown by a small margin :math:`m_i`, at most
:data:`MARGIN` and never more than :data:`MARGIN_SHARE` of disc i's narrowest positive gap to
another disc or of an end's clearance from it. Growing each disc by less than half of every
gap closes no gap and covers neither end, so the free plane keeps its connected parts and the
search stays complete. Its tangent segments keep at least :math:`m_i` from disc i. Each arc
is replaced by a polyline that circumscribes it (its corners stand off the circle by
:math:`\\rho (1 / \\cos(h / 2) - 1)` for a step h), halved where a corner comes within
:math:`m_j / 2` of another disc j, until every piece keeps that; the arc itself keeps
:math:`m_j` from disc j, so the halving ends. Corners of the polyline are then merged while
the merged segment keeps :data:`KEEP_SHARE` of the margins: few stops where there is room.

The margins are first set as if every gap below :data:`COMFORT_GAP` were closed, so that they
are :data:`MARGIN` everywhere (only gaps below twice that then close), and, only if that
finds no route, again with every gap from :data:`GAP_FLOOR` up open. Gaps narrower than
:data:`GAP_FLOOR` always count as closed: a plan through them would keep less than 1e-7 m
from the discs, which no robot's position means.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Largest margin (m) the discs are grown by for the graph.
MARGIN = 1e-3
#: Share of a disc's narrowest positive gap, or of an end's clearance, that its margin takes.
MARGIN_SHARE = 0.45
#: Share of the margins that the driven polyline keeps from every disc.
KEEP_SHARE = 0.5
#: Gaps (m) below this do not bound the first search's margins, which are then MARGIN.
COMFORT_GAP = 2.0 * MARGIN / MARGIN_SHARE
#: Gaps (m) below this are closed in every search.
GAP_FLOOR = 1e-6
#: Widest step (rad) of the polyline around an arc before it is halved where tight, and the
#: farthest (m) its corners stand off the arc: a disc of 1e4 m gets steps of 6 mrad, 63 m.
ARC_STEP = math.pi / 6
ARC_STANDOFF = 0.05
#: Halvings of an arc's steps at most.
REFINEMENTS = 40
#: A segment may graze a grown disc by this share of its radius (rounding, not geometry).
GRAZE = 1e-9


@dataclass(frozen=True)
class Route:
    """A collision-free route from start to goal.

    Attributes
    ----------
    polyline : ndarray, shape (K, 2)
        Corners from start to goal, m; every segment keeps :data:`KEEP_SHARE` of the margins
        from every inflated disc.
    length : float
        Length of the shortest tangent route on the grown discs, m (the polyline's is at
        least this, and close to it).
    margins : ndarray, shape (M,)
        The margin each disc was grown by, m.
    """

    polyline: FloatArray
    length: float
    margins: FloatArray


@dataclass(frozen=True)
class Wall:
    """No route: the discs wall in the start, the goal, or each in its own pocket.

    Attributes
    ----------
    start_enclosed, goal_enclosed : bool
        Whether the end lies in a bounded part of the free plane.
    discs : tuple of int
        Indices of the discs whose boundaries the enclosed ends can reach: the wall.
    """

    start_enclosed: bool
    goal_enclosed: bool
    discs: tuple[int, ...]


@dataclass(frozen=True)
class TangentGraph:
    """Nodes and undirected edges of the tangent graph, both directions stored.

    Attributes
    ----------
    nodes : ndarray, shape (N, 2)
        The terminals first, then tangent points, m.
    circle : ndarray, shape (N,)
        The disc a node lies on, -1 for a terminal.
    angle : ndarray, shape (N,)
        A tangent point's angle on its circle, rad (0 for a terminal).
    tail, head : ndarray, shape (E,)
        Each directed edge's nodes.
    length : ndarray, shape (E,)
        Its length, m.
    span : ndarray, shape (E,)
        Its signed angle along its circle (counter-clockwise positive), rad; 0 for a segment.
    """

    nodes: FloatArray
    circle: IntArray
    angle: FloatArray
    tail: IntArray
    head: IntArray
    length: FloatArray
    span: FloatArray


def find_route(
    start: FloatArray, goal: FloatArray, centres: FloatArray, radii: FloatArray
) -> Route | Wall:
    """The shortest route from ``start`` to ``goal`` past the discs, or the wall that stops it.

    Parameters
    ----------
    start, goal : ndarray, shape (2,)
        m; both outside every disc.
    centres : ndarray, shape (M, 2)
        m.
    radii : ndarray, shape (M,)
        Inflated radii, m.

    Returns
    -------
    Route or Wall
    """
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    centres = np.asarray(centres, dtype=float).reshape(-1, 2)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    ends = np.array([start, goal])
    if radii.size == 0:
        return Route(ends, float(np.hypot(*(goal - start))), np.zeros(0))
    graph = margins = None
    for closed_below in (COMFORT_GAP, GAP_FLOOR):
        margins = planning_margins(ends, centres, radii, closed_below)
        terminals = np.array([start, goal, _far_point(ends, centres, radii)])
        graph = tangent_graph(terminals, centres, radii + margins)
        found = _search(graph, 0, 1)
        if found is not None:
            return _route_of(graph, found, centres, radii, margins)
    assert graph is not None and margins is not None
    return _wall(graph, centres, radii + margins)


def planning_margins(
    ends: FloatArray, centres: FloatArray, radii: FloatArray, closed_below: float = GAP_FLOOR
) -> FloatArray:
    """The margin (m) each disc is grown by for the graph, shape (M,) (module docstring).

    Gaps narrower than ``closed_below`` (m) do not bound the margins: they may close.
    """
    if radii.size == 0:
        return np.zeros(0)
    gaps = np.hypot(*(centres[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
    gaps -= radii[:, None] + radii[None, :]
    np.fill_diagonal(gaps, np.inf)
    gaps = np.where(gaps >= closed_below, gaps, np.inf)
    clear = np.hypot(*(ends[:, None, :] - centres[None, :, :]).transpose(2, 0, 1)) - radii
    tightest = np.minimum(gaps.min(axis=1), clear.min(axis=0))
    return np.minimum(MARGIN, MARGIN_SHARE * tightest)


def _far_point(ends: FloatArray, centres: FloatArray, radii: FloatArray) -> FloatArray:
    """A point outside every disc and beyond the scene: reachable from an end iff the discs
    do not wall it in."""
    corner = np.max(np.vstack([ends, centres + radii[:, None]]), axis=0)
    return corner + 1.0 + float(np.max(radii, initial=0.0))


def tangent_graph(terminals: FloatArray, centres: FloatArray, radii: FloatArray) -> TangentGraph:
    """The tangent graph (module docstring) of discs ``radii`` (M,) around ``centres`` (M, 2)
    with ``terminals`` (P, 2) outside them all; m."""
    count = terminals.shape[0]
    pieces = [_terminal_pairs(terminals), _terminal_tangents(terminals, centres, radii)]
    pieces.append(_bitangents(centres, radii))
    a, b, owner_a, owner_b = (np.concatenate(parts) for parts in zip(*pieces, strict=True))
    keep = _segments_clear(a, b, owner_a, owner_b, centres, radii)
    a, b, owner_a, owner_b = a[keep], b[keep], owner_a[keep], owner_b[keep]
    # Terminals are nodes 0..P-1 (owner -1 - index); each tangent point is a node of its own.
    on_a, on_b = owner_a >= 0, owner_b >= 0
    tail, head = -owner_a - 1, -owner_b - 1
    tail[on_a] = count + np.arange(int(on_a.sum()))
    head[on_b] = count + int(on_a.sum()) + np.arange(int(on_b.sum()))
    nodes = np.concatenate([terminals, a[on_a], b[on_b]])
    circle = np.concatenate([np.full(count, -1, dtype=np.int64), owner_a[on_a], owner_b[on_b]])
    rel = nodes - centres[np.maximum(circle, 0)] if radii.size else nodes
    angle = np.where(circle >= 0, np.arctan2(rel[:, 1], rel[:, 0]) % (2 * np.pi), 0.0)
    arc_tail, arc_head, arc_span = _arcs(circle, angle, centres, radii)
    lengths = np.hypot(*(b - a).T)
    arc_lengths = radii[circle[arc_tail]] * arc_span
    return TangentGraph(
        nodes=nodes,
        circle=circle,
        angle=angle,
        tail=np.concatenate([tail, head, arc_tail, arc_head]),
        head=np.concatenate([head, tail, arc_head, arc_tail]),
        length=np.concatenate([lengths, lengths, arc_lengths, arc_lengths]),
        span=np.concatenate([np.zeros(2 * lengths.size), arc_span, -arc_span]),
    )


Segments = tuple[FloatArray, FloatArray, IntArray, IntArray]


def _terminal_pairs(terminals: FloatArray) -> Segments:
    """Segments between every two terminals; a terminal's owner is -1 - its index."""
    i, j = np.triu_indices(terminals.shape[0], k=1)
    return terminals[i], terminals[j], -1 - i, -1 - j


def _terminal_tangents(terminals: FloatArray, centres: FloatArray, radii: FloatArray) -> Segments:
    """The two tangents from each terminal to each disc: its tangent point T satisfies
    (T - c) . (p - T) = 0, so T lies at acos(r / |p - c|) either side of the ray to p."""
    t, d = (g.ravel() for g in np.meshgrid(np.arange(terminals.shape[0]), np.arange(radii.size)))
    rel = terminals[t] - centres[d]
    towards = np.arctan2(rel[:, 1], rel[:, 0])
    half = np.arccos(np.clip(radii[d] / np.hypot(rel[:, 0], rel[:, 1]), -1.0, 1.0))
    angles = np.concatenate([towards + half, towards - half])
    disc = np.concatenate([d, d])
    touch = centres[disc] + radii[disc, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    terminal = np.concatenate([t, t])
    return terminals[terminal], touch, -1 - terminal, disc


def _bitangents(centres: FloatArray, radii: FloatArray) -> Segments:
    """The outer and inner bitangents of every pair of discs that has them.

    A line with unit normal n touches disc i at c_i + r_i n; it touches disc j on the same
    side where n . (c_j - c_i) = r_i - r_j (outer) and on the other side, at c_j - r_j n,
    where n . (c_j - c_i) = r_i + r_j (inner). n is at acos((r_i -+ r_j) / d) from the line
    of centres, either side.
    """
    i, j = np.triu_indices(radii.size, k=1)
    rel = centres[j] - centres[i]
    distance = np.hypot(rel[:, 0], rel[:, 1])
    towards = np.arctan2(rel[:, 1], rel[:, 0])
    parts: list[Segments] = []
    for sign in (1.0, -1.0):  # outer, inner
        ratio = (radii[i] - sign * radii[j]) / np.maximum(distance, 1e-300)
        exists = np.abs(ratio) < 1.0
        ii, jj = i[exists], j[exists]
        half = np.arccos(ratio[exists])
        for side in (1.0, -1.0):
            angle = towards[exists] + side * half
            normal = np.column_stack([np.cos(angle), np.sin(angle)])
            a = centres[ii] + radii[ii, None] * normal
            b = centres[jj] + sign * radii[jj, None] * normal
            parts.append((a, b, ii, jj))
    return tuple(np.concatenate(p) for p in zip(*parts, strict=True))  # type: ignore[return-value]


def _segments_clear(
    a: FloatArray,
    b: FloatArray,
    owner_a: IntArray,
    owner_b: IntArray,
    centres: FloatArray,
    radii: FloatArray,
) -> NDArray[np.bool_]:
    """Whether each segment a -> b (S, 2) enters no disc but those it is tangent to at its
    ends (``owner_a``, ``owner_b``; negative: none); shape (S,).

    Most segments of a cluttered field are blocked by a disc next to one of their own, so
    each is first tested against the :data:`NEIGHBOURS` discs nearest each end's disc, and
    only the survivors against all.
    """
    reach2 = (radii * (1.0 - GRAZE)) ** 2
    rows = np.arange(a.shape[0])
    survivors = rows
    if radii.size > 2 * NEIGHBOURS:
        near = _nearest_discs(centres, radii, NEIGHBOURS)
        owners = np.column_stack([owner_a, owner_b])
        # Terminals have no neighbours of their own: they borrow disc 0's (any disc will do).
        suspects = near[np.maximum(owners, 0)].reshape(a.shape[0], -1)
        own = (suspects == owner_a[:, None]) | (suspects == owner_b[:, None])
        close = _squared_distances(a, b, centres, suspects) < reach2[suspects]
        survivors = rows[~(close & ~own).any(axis=1)]
    every = np.broadcast_to(np.arange(radii.size), (survivors.size, radii.size))
    blocked = _squared_distances(a[survivors], b[survivors], centres, every) < reach2
    own = (every == owner_a[survivors, None]) | (every == owner_b[survivors, None])
    clear = np.zeros(a.shape[0], dtype=bool)
    clear[survivors] = ~(blocked & ~own).any(axis=1)
    return clear


#: Discs nearest each disc that a segment is first tested against (see _segments_clear).
NEIGHBOURS = 6


def _nearest_discs(centres: FloatArray, radii: FloatArray, count: int) -> IntArray:
    """For each disc, the ``count`` other discs with the smallest gap to it, shape (M, count)."""
    gaps = np.hypot(*(centres[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
    gaps -= radii[None, :]
    np.fill_diagonal(gaps, np.inf)
    return np.argpartition(gaps, count, axis=1)[:, :count]


def _squared_distances(
    a: FloatArray, b: FloatArray, centres: FloatArray, which: IntArray
) -> FloatArray:
    """Squared distance (m^2) from each segment a -> b (S, 2) to centres ``which`` (S, K)."""
    dx, dy = (b[:, 0] - a[:, 0])[:, None], (b[:, 1] - a[:, 1])[:, None]
    rx = centres[which, 0] - a[:, 0, None]
    ry = centres[which, 1] - a[:, 1, None]
    u = (rx * dx + ry * dy) / np.maximum(dx * dx + dy * dy, 1e-300)
    np.clip(u, 0.0, 1.0, out=u)
    px, py = u * dx - rx, u * dy - ry
    return px * px + py * py


def _arcs(
    circle: IntArray, angle: FloatArray, centres: FloatArray, radii: FloatArray
) -> tuple[IntArray, IntArray, FloatArray]:
    """Counter-clockwise arcs between angularly adjacent nodes of each circle that enter no
    other disc: (tail, head, span), span in [0, 2 pi) rad.

    Another disc j cuts circle i in one angular interval centred on the direction of c_j.
    The arc's ends lie outside every disc, so an interval that meets the arc lies inside it:
    the arc is blocked exactly when it holds the centre angle of some interval.
    """
    on = np.flatnonzero(circle >= 0)
    if on.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0)
    order = on[np.lexsort((angle[on], circle[on]))]
    group = circle[order]
    starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
    sizes = np.diff(np.r_[starts, order.size])
    # Each node's successor round its circle; a circle with one node has no arc.
    successor = np.arange(order.size) + 1
    successor[starts + sizes - 1] = starts
    many = np.repeat(sizes, sizes) > 1
    tail, head = order[many], order[successor[many]]
    span = (angle[head] - angle[tail]) % (2 * np.pi)
    keep = ~_arcs_blocked(circle[tail], angle[tail], span, centres, radii)
    return tail[keep], head[keep], span[keep]


def _arcs_blocked(
    circle: IntArray, start: FloatArray, span: FloatArray, centres: FloatArray, radii: FloatArray
) -> NDArray[np.bool_]:
    """Whether each arc (circle, start angle, span) holds the centre angle of another disc's
    interval on its circle (see :func:`_arcs`)."""
    i, j = np.triu_indices(radii.size, k=1)
    rel = centres[j] - centres[i]
    distance = np.hypot(rel[:, 0], rel[:, 1])
    cuts = (distance < radii[i] + radii[j]) & (distance > np.abs(radii[i] - radii[j]))
    towards = np.arctan2(rel[cuts, 1], rel[cuts, 0])
    owner = np.concatenate([i[cuts], j[cuts]])
    middle = np.concatenate([towards, towards + np.pi]) % (2 * np.pi)
    lane = 8.0  # > 2 pi: each circle's angles in a lane of their own
    keys = np.sort(owner * lane + middle)
    low = circle * lane + start
    high = low + np.minimum(span, 2 * np.pi - start)
    inside = np.searchsorted(keys, high, "left") - np.searchsorted(keys, low, "right")
    wrapped = start + span - 2 * np.pi
    base = circle * lane
    inside += np.where(
        wrapped > 0,
        np.searchsorted(keys, base + wrapped, "left") - np.searchsorted(keys, base, "left"),
        0,
    )
    return inside > 0


def _search(graph: TangentGraph, source: int, target: int) -> list[int] | None:
    """The edges of a shortest path from ``source`` to ``target`` (A*, with the straight-line
    distance as the heuristic), or None if the target is not reachable."""
    dist, via = _dijkstra(graph, source, target)
    if not math.isfinite(dist[target]):
        return None
    edges = []
    node = target
    while node != source:
        edges.append(int(via[node]))
        node = int(graph.tail[edges[-1]])
    return edges[::-1]


def _dijkstra(graph: TangentGraph, source: int, target: int) -> tuple[FloatArray, IntArray]:
    """Distances from ``source`` (inf where unreachable) and the edge each node is reached by;
    stops at ``target``, or explores the whole reachable part if it is never reached."""
    n = graph.nodes.shape[0]
    order = np.argsort(graph.tail, kind="stable")
    bounds = np.searchsorted(graph.tail[order], np.arange(n + 1)).tolist()
    heads, lengths, edge_ids = (
        graph.head[order].tolist(),
        graph.length[order].tolist(),
        order.tolist(),
    )
    remaining = np.hypot(*(graph.nodes - graph.nodes[target]).T).tolist()
    dist = [math.inf] * n
    via = [-1] * n
    done = [False] * n
    dist[source] = 0.0
    heap = [(remaining[source], source)]
    while heap:
        _, node = heapq.heappop(heap)
        if done[node]:
            continue
        done[node] = True
        if node == target:
            break
        base = dist[node]
        for k in range(bounds[node], bounds[node + 1]):
            other, candidate = heads[k], base + lengths[k]
            if candidate < dist[other]:
                dist[other], via[other] = candidate, edge_ids[k]
                heapq.heappush(heap, (candidate + remaining[other], other))
    return np.array(dist), np.array(via, dtype=np.int64)


def _wall(graph: TangentGraph, centres: FloatArray, radii: FloatArray) -> Wall:
    """Which ends are walled in (they cannot reach the far terminal, node 2), and the discs
    around them: those whose boundaries they reach on the graph, and those they see first
    along :data:`WALL_RAYS` rays (a pocket no tangent reaches has no nodes)."""
    discs: set[int] = set()
    enclosed = []
    for end in (0, 1):
        dist, _ = _dijkstra(graph, end, 2)
        walled = not math.isfinite(dist[2])
        enclosed.append(walled)
        if walled:
            reached = np.isfinite(dist) & (graph.circle >= 0)
            discs.update(np.unique(graph.circle[reached]).tolist())
            discs.update(_first_hits(graph.nodes[end], centres, radii).tolist())
    return Wall(enclosed[0], enclosed[1], tuple(sorted(discs)))


#: Rays cast from a walled-in end to name the discs around it.
WALL_RAYS = 720


def _first_hits(origin: FloatArray, centres: FloatArray, radii: FloatArray) -> IntArray:
    """The distinct discs that rays from ``origin`` at :data:`WALL_RAYS` headings hit first.

    A ray o + s e meets disc c, r where s = e . (c - o) - sqrt(r^2 - |(c - o) x e|^2) >= 0.
    """
    headings = _unit(np.linspace(0.0, 2 * np.pi, WALL_RAYS, endpoint=False))
    rel = centres - origin
    along = headings @ rel.T  # (R, M)
    across2 = np.sum(rel * rel, axis=1) - along**2
    hit = np.sqrt(np.maximum(radii**2 - across2, 0.0))
    distance = np.where((across2 < radii**2) & (along > 0), along - hit, np.inf)
    first = np.argmin(distance, axis=1)
    return np.unique(first[np.isfinite(distance.min(axis=1))])


def _route_of(
    graph: TangentGraph,
    edges: list[int],
    centres: FloatArray,
    radii: FloatArray,
    margins: FloatArray,
) -> Route:
    """The driven polyline of a shortest path's edges (module docstring)."""
    keep = radii + KEEP_SHARE * margins
    grown = radii + margins
    points = [graph.nodes[graph.tail[edges[0]]]]
    for edge in edges:
        span = float(graph.span[edge])
        if span != 0.0:
            tail = int(graph.tail[edge])
            disc = int(graph.circle[tail])
            corners = arc_corners(
                centres[disc], float(grown[disc]), float(graph.angle[tail]), span, centres, keep
            )
            points.extend(corners)
        points.append(graph.nodes[graph.head[edge]])
    polyline = merge_corners(np.array(points), centres, keep)
    return Route(polyline, float(graph.length[edges].sum()), margins)


def arc_corners(
    centre: FloatArray,
    radius: float,
    start: float,
    span: float,
    centres: FloatArray,
    keep: FloatArray,
) -> FloatArray:
    """Corners of a polyline that circumscribes the arc of ``radius`` round ``centre`` from
    angle ``start`` by ``span`` (rad, signed), each step halved until its two half-edges keep
    ``keep`` (M,) from ``centres`` (M, 2); shape (K, 2), m.

    The polyline runs from the arc's first end along its tangent to the first corner, and so
    on: tangent at each cut angle, its corner at the middle angle and radius / cos(step / 2).
    """
    widest = min(ARC_STEP, 2.0 * math.acos(radius / (radius + ARC_STANDOFF)))
    steps = max(1, math.ceil(abs(span) / widest))
    cuts = start + span * np.linspace(0.0, 1.0, steps + 1)
    for _ in range(REFINEMENTS):
        middle, half = 0.5 * (cuts[:-1] + cuts[1:]), 0.5 * np.diff(cuts)
        corners = centre + (radius / np.cos(half))[:, None] * _unit(middle)
        touches = centre + radius * _unit(cuts)
        clear = _keeps(touches[:-1], corners, centres, keep)
        clear &= _keeps(corners, touches[1:], centres, keep)
        if clear.all():
            return corners
        cuts = np.sort(np.concatenate([cuts, middle[~clear]]))
        if span < 0:
            cuts = cuts[::-1]
    return corners  # not clear yet: only rounding at margins near GRAZE; the plan's check judges


def merge_corners(polyline: FloatArray, centres: FloatArray, keep: FloatArray) -> FloatArray:
    """The polyline with corners dropped while the segment that replaces them keeps ``keep``
    (M,) from ``centres`` (M, 2): from each kept corner, on to the farthest one it can reach
    straight; shape (K', 2)."""
    kept = [0]
    last = polyline.shape[0] - 1
    while kept[-1] < last:
        here = kept[-1]
        ahead = polyline[here + 1 :]
        clear = _keeps(np.broadcast_to(polyline[here], ahead.shape), ahead, centres, keep)
        reach = np.flatnonzero(clear)
        # The next corner is always in reach (its segment is the polyline's own).
        kept.append(here + 1 + (int(reach[-1]) if reach.size else 0))
    return polyline[kept]


def _keeps(a: FloatArray, b: FloatArray, centres: FloatArray, keep: FloatArray) -> NDArray:
    """Whether each segment a -> b (S, 2) stays ``keep`` (M,) from every centre; (S,)."""
    if centres.shape[0] == 0:
        return np.ones(a.shape[0], dtype=bool)
    every = np.broadcast_to(np.arange(keep.size), (a.shape[0], keep.size))
    return np.all(_squared_distances(a, b, centres, every) >= keep * keep, axis=1)


def _unit(angles: FloatArray) -> FloatArray:
    """Unit vectors at ``angles`` (rad), shape (N, 2)."""
    return np.column_stack([np.cos(angles), np.sin(angles)])
