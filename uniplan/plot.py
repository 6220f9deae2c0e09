"""Figures of plans, rollouts and batch runs, drawn with matplotlib (an optional extra).

``pip install 'uniplan[plot]'``. ``import planner`` never imports matplotlib; this module
does, and raises :class:`ImportError` naming the extra when it is missing.

Every function takes either the library's objects (:class:`planner.Plan`,
:class:`planner.Problem`, :class:`planner.Rollout`) or the contract's JSON dicts, draws on
the axes it is given or on a new pyplot figure, and returns what it drew on. Paths are drawn
from the exact flat outputs, densely, not from the returned samples. Quantities are SI
(m, s, rad) and every axis says its unit.

Figures are made with pyplot, so ``plt.show()`` displays them; pyplot picks a headless
backend (Agg) by itself when there is no display, and this module never chooses a backend.
:func:`save` writes a figure at ``figsize * dpi`` pixels (no tight cropping), then the caller
may ``plt.close(fig)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

try:
    from matplotlib import pyplot as plt
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure, SubFigure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch
    from matplotlib.transforms import offset_copy
except ImportError as exc:  # pragma: no cover - exercised in a subprocess by the tests
    raise ImportError(
        "uniplan.plot needs matplotlib, an optional extra: pip install 'uniplan[plot]'"
    ) from exc

from planner import schema
from planner.curve import curve_from_dict, sample_normalised
from planner.flat import UnicycleTrajectory
from planner.phases import Phases
from planner.problem import Problem
from planner.result import Plan, violation_unit
from planner.tracking import Rollout

FloatArray = NDArray[np.float64]
PlanLike = Plan | Mapping[str, Any]
ProblemLike = Problem | Mapping[str, Any]
RolloutLike = Rollout | Mapping[str, Any]

__all__ = [
    "plan_figure",
    "plot_distributions",
    "plot_plan",
    "plot_plan_grid",
    "plot_profiles",
    "plot_rollout",
    "save",
]

#: Points of the dense grid the path and the profiles are drawn on.
DENSE_POINTS = 1001
#: Heading arrows drawn along a path, evenly spaced in arc length.
HEADING_ARROWS = 9

# Colour-blind safe (Okabe-Ito) colours.
PATH = "#0072B2"
START = "#009E73"
GOAL = "#D55E00"
TRACKED = "#0072B2"
#: The tracked path, drawn wide under its reference: the tracked colour, lightened.
TRACKED_WIDE = "#7FB8D8"
REFERENCE = "0.2"
DISC_FACE = "0.82"
DISC_EDGE = "0.45"
LIMIT = "#CC79A7"
TURN = "#E69F00"
STATUS_COLOURS = {
    "optimal": "#009E73",
    "feasible": "#56B4E9",
    "infeasible": "#D55E00",
    "timeout": "#E69F00",
    "failed": "#000000",
}
OTHER_STATUS = "0.5"


# --- inputs: objects or contract dicts -----------------------------------------------------


@dataclass(frozen=True)
class _PlanView:
    """What a figure needs of a plan, from a Plan or its JSON."""

    phases: Phases
    method: str | None
    status: str | None
    cost: float | None
    certified: float | None
    min_sampled: float | None
    violations: tuple[tuple[str, float | None], ...] = ()


@dataclass(frozen=True)
class _Scene:
    """What a figure needs of a problem: discs (x, y, r in m), robot radius, poses, limits."""

    discs: tuple[tuple[float, float, float], ...] = ()
    robot_radius: float = 0.0
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float, float] | None = None
    limits: Mapping[str, float | None] | None = None


#: The plan view is at least this wide and high, m: a turn in place alone is a point.
MIN_VIEW = 0.5


def _number(value: Any) -> float | None:
    """A finite float, or None for anything else (None, missing, NaN, a string)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def _as_mapping(data: Any) -> Any:
    """Pydantic models (``api.models``, the client's answers) as their JSON dict."""
    dump = getattr(data, "model_dump", None)
    return dump(mode="json") if callable(dump) else data


def _sampled(phases: Phases, tau: FloatArray) -> UnicycleTrajectory:
    """A plan at normalised times tau in [0, 1], phase by phase."""
    curve = phases.single_curve
    if curve is not None:
        return sample_normalised(curve, tau)
    return phases.sample(tau * phases.final_time)


def _plan_view(plan: PlanLike) -> _PlanView:
    if isinstance(plan, Plan):
        a = plan.assessment
        return _PlanView(
            plan.phases,
            plan.method,
            plan.status,
            plan.cost,
            a.certified_lower_bound,
            a.min_sampled,
            tuple((v.constraint, v.amount) for v in a.violations),
        )
    plan = _as_mapping(plan)
    if not isinstance(plan, Mapping):
        raise TypeError("plan: a planner.Plan or a Plan JSON dict")
    if isinstance(plan.get("flat_outputs"), Mapping):
        flat_outputs = {"final_time": plan.get("final_time"), **plan["flat_outputs"]}
        phases = Phases.of(curve_from_dict(flat_outputs))
    elif isinstance(plan.get("phases"), list):
        phases = Phases.from_dicts(plan["phases"], float(plan["final_time"]))
    else:
        raise TypeError("plan: a planner.Plan or a Plan JSON dict with 'flat_outputs' or 'phases'")
    cost = plan.get("cost")
    clearance = plan.get("clearance")
    clearance = clearance if isinstance(clearance, Mapping) else {}
    violations = tuple(
        (str(v.get("constraint")), _number(v.get("amount")))
        for v in plan.get("violations") or []
        if isinstance(v, Mapping)
    )
    return _PlanView(
        phases,
        plan.get("method"),
        plan.get("status"),
        _number(cost.get("total") if isinstance(cost, Mapping) else cost),
        _number(clearance.get("certified_lower_bound")),
        _number(clearance.get("min_sampled")),
        violations,
    )


def _pose(values: Mapping[str, float]) -> tuple[float, float, float] | None:
    """(x, y, theta) of a pose read by :func:`planner.schema.read`; None without a position."""
    x, y, theta = values["x"], values["y"], values["theta"]
    if not (math.isfinite(x) and math.isfinite(y)):
        return None
    return x, y, theta if math.isfinite(theta) else 0.0


def _scene(problem: ProblemLike | None) -> _Scene:
    """Read a problem leniently: a Problem, a Problem JSON dict, or any dict with discs.

    A dict is read against the wire schema (:data:`planner.schema.PROBLEM`) with its errors
    ignored: a bad number reads as NaN and is left out of the figure. A Rollout request dict
    (``obstacles``, ``robot_radius``) works too: a figure needs no start or goal.
    """
    if problem is None:
        return _Scene()
    if isinstance(problem, Problem):
        lim = problem.limits
        return _Scene(
            tuple((d.x, d.y, d.radius) for d in problem.obstacles),
            problem.robot_radius,
            (problem.start.x, problem.start.y, problem.start.theta),
            (problem.goal.x, problem.goal.y, problem.goal.theta),
            {"v_max": lim.v_max, "omega_max": lim.omega_max, "a_max": lim.a_max},
        )
    problem = _as_mapping(problem)
    if not isinstance(problem, Mapping):
        raise TypeError("problem: a planner.Problem, a Problem JSON dict or None")
    values, _ = schema.read(schema.PROBLEM, problem)
    discs = tuple(
        (d["x"], d["y"], d["radius"])
        for d in values["obstacles"]
        if all(math.isfinite(d[k]) for k in ("x", "y", "radius"))
    )
    limits = values["limits"]
    return _Scene(
        discs,
        _number(values["robot_radius"]) or 0.0,
        _pose(values["start"]),
        _pose(values["goal"]),
        {k: _number(limits[k]) for k in ("v_max", "omega_max", "a_max")},
    )


# --- the plan in the plane -----------------------------------------------------------------


def _new_axes(figsize: tuple[float, float]) -> Axes:
    fig = plt.figure(figsize=figsize, layout="constrained")
    return fig.add_subplot()


def _style(ax: Axes, *, grid: bool = True) -> None:
    ax.tick_params(labelsize=9)
    if grid:
        ax.grid(True, color="0.9", linewidth=0.6)
        ax.set_axisbelow(True)


def _draw_discs(ax: Axes, scene: _Scene, *, labels: bool = True) -> None:
    """True discs filled, inflated discs (r + robot radius) as dashed outlines."""
    for i, (x, y, r) in enumerate(scene.discs):
        first = labels and i == 0
        ax.add_patch(
            Circle(
                (x, y),
                r,
                facecolor=DISC_FACE,
                edgecolor=DISC_EDGE,
                linewidth=0.8,
                zorder=1,
                gid=f"disc-{i}",
                label="obstacle" if first else None,
            )
        )
        if scene.robot_radius > 0:
            ax.add_patch(
                Circle(
                    (x, y),
                    r + scene.robot_radius,
                    fill=False,
                    edgecolor=DISC_EDGE,
                    linestyle=(0, (4, 2.5)),
                    linewidth=0.9,
                    zorder=1,
                    gid=f"inflated-disc-{i}",
                    label=f"inflated by robot radius {scene.robot_radius:g} m" if first else None,
                )
            )


def _pose_arrow(
    ax: Axes,
    pose: tuple[float, float, float],
    length: float,
    colour: str,
    marker: str,
    label: str,
    markersize: float = 7.0,
) -> None:
    """A pose: its marker under an arrow ``length`` (m) long along its heading."""
    x, y, theta = pose
    ax.plot(
        [x],
        [y],
        marker=marker,
        color=colour,
        markersize=markersize,
        linestyle="none",
        zorder=4.5,  # under the arrow, which must stay visible
        label=label,
        gid=label,
    )
    ax.annotate(
        "",
        xy=(x + length * math.cos(theta), y + length * math.sin(theta)),
        xytext=(x, y),
        arrowprops={
            "arrowstyle": "-|>",
            "color": colour,
            "linewidth": 1.6,
            "mutation_scale": 12,
            "shrinkA": 0,
            "shrinkB": 0,
        },
        zorder=5.5,
    )


def _heading_arrows(ax: Axes, x: FloatArray, y: FloatArray, theta: FloatArray, size: float) -> None:
    """Small arrows along the path, evenly spaced in arc length, ends left to the poses."""
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    if arc[-1] <= 0:
        return
    where = np.linspace(0.0, arc[-1], HEADING_ARROWS + 2)[1:-1]
    k = np.minimum(np.searchsorted(arc, where), x.size - 1)
    ax.quiver(
        x[k],
        y[k],
        np.cos(theta[k]) * size,
        np.sin(theta[k]) * size,
        angles="xy",
        scale_units="xy",
        scale=1.0,
        color=PATH,
        width=0.006,
        headwidth=4.5,
        headlength=5,
        headaxislength=4.5,
        pivot="middle",
        zorder=4,
        gid="heading-arrows",
    )


def _bounds(xs: Iterable[float], ys: Iterable[float], scene: _Scene) -> tuple[float, ...]:
    xs, ys = list(xs), list(ys)
    for x, y, r in scene.discs:
        reach = r + scene.robot_radius
        xs += [x - reach, x + reach]
        ys += [y - reach, y + reach]
    return min(xs), max(xs), min(ys), max(ys)


def _set_limits(ax: Axes, bounds: tuple[float, ...], pad: float = 0.08) -> None:
    x0, x1, y0, y1 = bounds
    span = max(x1 - x0, y1 - y0, MIN_VIEW)
    # Centred on what is drawn, at least MIN_VIEW across (a turn in place draws a point).
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    half_x, half_y = max(0.5 * (x1 - x0), 0.5 * MIN_VIEW), max(0.5 * (y1 - y0), 0.5 * MIN_VIEW)
    ax.set_xlim(cx - half_x - pad * span, cx + half_x + pad * span)
    ax.set_ylim(cy - half_y - pad * span, cy + half_y + pad * span)
    ax.set_aspect("equal", adjustable="box")


#: Corners of the axes a summary box may take, as (u, v, ha, va) in axes fractions.
_CORNERS = {
    "upper left": (0.03, 0.97, "left", "top"),
    "upper right": (0.97, 0.97, "right", "top"),
    "lower right": (0.97, 0.03, "right", "bottom"),
    "lower left": (0.03, 0.03, "left", "bottom"),
}
#: Space kept between a summary box and anything drawn, points (its frame's pad included).
_BOX_CLEARANCE_PT = 7.0


def _drawn_points(
    xs: FloatArray,
    ys: FloatArray,
    scene: _Scene,
    poses: Sequence[tuple[float, float, float, float]],
) -> FloatArray:
    """Points covering what a plan figure draws, shape (N, 2), m: the path, the inflated
    discs' whole area (rings), and each pose with its heading arrow (``poses`` as (x, y,
    theta, arrow length) in m, m, rad, m)."""
    parts = [np.column_stack([xs, ys])]
    angles = np.linspace(0.0, 2.0 * np.pi, 60)
    for x, y, r in scene.discs:
        for rr in np.linspace(0.0, r + scene.robot_radius, 6):
            parts.append(np.column_stack([x + rr * np.cos(angles), y + rr * np.sin(angles)]))
    for x, y, theta, length in poses:
        along = np.linspace(0.0, length, 12)
        parts.append(np.column_stack([x + along * math.cos(theta), y + along * math.sin(theta)]))
    return np.concatenate(parts)


def _place_summary(ax: Axes, text: str, points: FloatArray) -> None:
    """The summary box in a corner of the axes that nothing drawn reaches, else above them.

    The figure is laid out first (``draw_without_rendering``) so that the box's size in
    data units is the one the saved figure will have; each corner's box, grown by
    :data:`_BOX_CLEARANCE_PT`, must hold none of ``points`` (m, shape (N, 2)); the first
    such corner of :data:`_CORNERS` is taken. In a thin scene none is free, and the box goes
    above the axes (above the title, if any), outside everything drawn.
    """
    style = {
        "fontsize": 8.5,
        "linespacing": 1.35,
        "multialignment": "left",
        "bbox": {"boxstyle": "round,pad=0.35", "facecolor": "white", "edgecolor": "0.8"},
        "zorder": 6,
        "gid": "summary",
    }
    root = ax.get_figure(root=True)
    root.draw_without_rendering()
    to_pixels = ax.transData.transform(points)
    grow = _BOX_CLEARANCE_PT * root.dpi / 72.0
    for u, v, ha, va in _CORNERS.values():
        box = ax.text(u, v, text, transform=ax.transAxes, ha=ha, va=va, **style)
        extent = box.get_window_extent().padded(grow)
        covers = (
            (to_pixels[:, 0] >= extent.x0)
            & (to_pixels[:, 0] <= extent.x1)
            & (to_pixels[:, 1] >= extent.y0)
            & (to_pixels[:, 1] <= extent.y1)
        )
        if not covers.any():
            return  # the box stays where it covers nothing
        box.remove()
    rise = 6.0 + (1.9 * ax.title.get_fontsize() if ax.get_title() else 0.0)
    above = offset_copy(ax.transAxes, fig=root, y=rise, units="points")
    ax.text(0.0, 1.0, text, transform=above, ha="left", va="bottom", **style)


def _summary(view: _PlanView) -> str:
    """Status, T_f, cost and clearance of a plan, in a few short lines."""
    facts = [f"{k}: {v}" for k, v in (("method", view.method), ("status", view.status)) if v]
    lines = [", ".join(facts) or "plan", f"$T_f$ = {view.phases.final_time:.2f} s"]
    if view.cost is not None:
        lines[-1] += f",  $J$ = {view.cost:.3f}"
    if view.certified is not None:
        lines.append(f"clearance $\\geq$ {view.certified:.3f} m (certified)")
    if view.min_sampled is not None:
        lines.append(f"min sampled clearance {view.min_sampled:.3f} m")
    if view.violations:
        shown = [
            name if amount is None else f"{name} by {amount:.3g} {violation_unit(name)}".rstrip()
            for name, amount in view.violations[:3]
        ]
        more = len(view.violations) - len(shown)
        lines.append("violates " + shown[0])
        lines += [f"         {v}" for v in shown[1:]]  # aligned under the first
        if more:
            lines.append(f"         and {more} more")
    return "\n".join(lines)


def _legend_below(ax: Axes, ncols: int, order: Sequence[str]) -> None:
    """A frameless legend under the x label, where it covers nothing, read row by row.

    ``order`` lists label prefixes in reading order; matplotlib fills columns first, so the
    entries are permuted to read left to right. ``ncols`` is the most columns: the rows are
    balanced (5 entries in 3 columns read 3 + 2, 4 read 2 + 2), so that no entry is left
    alone on a row of its own.
    """
    handles, labels = ax.get_legend_handles_labels()

    def rank(label: str) -> int:
        return next((i for i, p in enumerate(order) if label.startswith(p)), len(order))

    entries = sorted(zip(handles, labels, strict=True), key=lambda e: rank(e[1]))
    rows = max(1, math.ceil(len(entries) / ncols))
    ncols = max(1, math.ceil(len(entries) / rows))
    entries = [
        entries[i * ncols + j]
        for j in range(ncols)
        for i in range(rows)
        if i * ncols + j < len(entries)
    ]
    anchor = offset_copy(ax.transAxes, fig=ax.figure, y=-36, units="points")
    ax.legend(
        [e[0] for e in entries],
        [e[1] for e in entries],
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        bbox_transform=anchor,
        ncols=ncols,
        fontsize=8.5,
        frameon=False,
        handlelength=1.8,
        columnspacing=1.4,
    )


def _draw_turns(ax: Axes, phases: Phases) -> None:
    """An open circle where the plan turns in place, labelled once."""
    for k, turn in enumerate(phases.turns):
        ax.plot(
            turn.x,
            turn.y,
            marker="o",
            markersize=7,
            markerfacecolor="none",
            markeredgecolor=TURN,
            linestyle="none",
            zorder=5,
            label="turn in place" if k == 0 else None,
            gid="turn",
        )


#: Line styles of the plans drawn over the main one (colour, dashes), in turn.
OTHER_PLANS = (
    ("#CC79A7", (0, (6, 2.5))),
    ("0.15", (0, (1.5, 2))),
    ("#E69F00", (0, (6, 2, 1.5, 2))),
    ("#56B4E9", (0, (3, 1.5))),
)


@dataclass(frozen=True)
class _Drawn:
    """What a plan panel drew, in m: its bounds and points covering it, shape (N, 2)."""

    bounds: tuple[float, ...]
    points: FloatArray


def _draw_plan(
    ax: Axes, view: _PlanView, scene: _Scene, *, full: bool, label: str = "path"
) -> _Drawn:
    """The plan in the plane, its poses and discs; ``full`` labels them for a legend."""
    traj = _sampled(view.phases, np.linspace(0.0, 1.0, DENSE_POINTS))
    start = scene.start or (float(traj.x[0]), float(traj.y[0]), float(traj.theta[0]))
    goal = scene.goal or (float(traj.x[-1]), float(traj.y[-1]), float(traj.theta[-1]))
    _draw_discs(ax, scene, labels=full)
    bounds = _bounds([*traj.x, start[0], goal[0]], [*traj.y, start[1], goal[1]], scene)
    size = max(bounds[1] - bounds[0], bounds[3] - bounds[2], MIN_VIEW)
    ax.plot(traj.x, traj.y, color=PATH, linewidth=1.8, zorder=3, label=label, gid="path")
    _heading_arrows(ax, traj.x, traj.y, traj.theta, 0.045 * size)
    _draw_turns(ax, view.phases)
    marker = 7.0 if full else 4.5  # a small panel's marker would hide its pose arrow
    _pose_arrow(ax, start, 0.1 * size, START, "o", "start", marker)
    _pose_arrow(ax, goal, 0.1 * size, GOAL, "s", "goal", marker)
    tips = [
        (p[0] + 0.1 * size * math.cos(p[2]), p[1] + 0.1 * size * math.sin(p[2]))
        for p in (start, goal)
    ]
    points = _drawn_points(traj.x, traj.y, scene, [(*start, 0.1 * size), (*goal, 0.1 * size)])
    return _Drawn(_bounds([*(t[0] for t in tips)], [*(t[1] for t in tips)], scene), points)


def _draw_other_plans(ax: Axes, others: Sequence[tuple[PlanLike, str]], drawn: _Drawn) -> _Drawn:
    """Other plans' paths under the main one, each styled from :data:`OTHER_PLANS`."""
    points = [drawn.points]
    for k, (plan, label) in enumerate(others):
        traj = _sampled(_plan_view(plan).phases, np.linspace(0.0, 1.0, DENSE_POINTS))
        colour, dashes = OTHER_PLANS[k % len(OTHER_PLANS)]
        ax.plot(
            traj.x, traj.y, color=colour, linestyle=dashes, linewidth=1.5, zorder=2,
            label=label, gid=f"other-path-{k}",
        )  # fmt: skip
        points.append(np.column_stack([traj.x, traj.y]))
    every = np.concatenate(points)
    return _Drawn(_union(drawn.bounds, _bounds(every[:, 0], every[:, 1], _Scene())), every)


def _union(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
    """The box around two boxes (xmin, xmax, ymin, ymax)."""
    return min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])


def _frame_plan(ax: Axes, drawn: _Drawn, *, square: bool) -> None:
    """Equal-aspect limits round what was drawn; ``square`` for the panels of a grid."""
    bounds = _union(drawn.bounds, _bounds(drawn.points[:, 0], drawn.points[:, 1], _Scene()))
    if square:  # so that a grid of them lines up
        half = 0.5 * max(bounds[1] - bounds[0], bounds[3] - bounds[2])
        cx, cy = 0.5 * (bounds[0] + bounds[1]), 0.5 * (bounds[2] + bounds[3])
        bounds = (cx - half, cx + half, cy - half, cy + half)
    _set_limits(ax, bounds)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    _style(ax)


def plot_plan(
    plan: PlanLike,
    problem: ProblemLike | None = None,
    ax: Axes | None = None,
    *,
    title: str | None = None,
    label: str = "path",
    others: Sequence[tuple[PlanLike, str]] = (),
    legend_columns: int = 3,
) -> Axes:
    """Draw a plan in the plane: path, headings, end poses, discs and a summary.

    The path is the exact flat output curve on a dense grid, with heading arrows along it;
    start and goal are drawn as pose arrows. True discs are filled and, when the robot has a
    radius, the inflated discs (r + robot radius, what the plan's clearance refers to) are
    dashed outlines. A box states the method, status, final time (s), total cost, clearance
    (certified for all t, and the minimum on the dense grid, both in m) and the violations
    of a plan that has any; it goes in a corner that nothing drawn reaches or, when every
    corner is taken (a thin scene), above the axes.

    Parameters
    ----------
    plan : Plan or dict
        A :class:`planner.Plan` or its contract JSON (``Plan.to_dict()``; ``flat_outputs``
        and ``final_time`` are read, the rest is used for the summary when present).
    problem : Problem or dict, optional
        The problem, for discs, robot radius and end poses. Without it only the plan is drawn,
        with end poses taken from its trajectory.
    ax : matplotlib.axes.Axes, optional
        Where to draw; by default a new 5 x 5 in figure. The legend sits under the x label,
        outside the axes: a figure with ``layout="constrained"`` keeps it in view.
    title : str, optional
        Axes title.
    label : str
        The plan's legend entry.
    others : sequence of (plan, label)
        Other plans (Plan or its JSON) whose paths are drawn under this one, dashed, each
        with its legend entry (the demo's plan without the disc, say). The summary is this
        plan's.
    legend_columns : int
        The most columns of the legend (fewer for long labels); its rows are balanced.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _new_axes((5.0, 5.0)) if ax is None else ax
    view = _plan_view(plan)
    drawn = _draw_plan(ax, view, _scene(problem), full=True, label=label)
    drawn = _draw_other_plans(ax, others, drawn)
    _frame_plan(ax, drawn, square=False)
    order = (label, *(lab for _, lab in others), "obstacle", "inflated", "start", "goal", "turn")
    _legend_below(ax, legend_columns, order)
    if title:
        ax.set_title(title, fontsize=10)
    _place_summary(ax, _summary(view), drawn.points)
    return ax


def plan_figure(plan: PlanLike, problem: ProblemLike | None = None) -> Figure:
    """A figure of a plan in the plane (left) and its v, omega and dv/dt profiles (right).

    What ``uniplan plan --plot`` writes. Parameters as for :func:`plot_plan`; the problem's
    limits, if any, are drawn on the profiles.
    """
    fig = plt.figure(figsize=(10.0, 4.8), layout="constrained")
    # Subfigures: constrained layout would clip the legend of an equal-aspect plan axes
    # sharing a grid with three stacked profile axes.
    left, right = fig.subfigures(1, 2, width_ratios=[1.0, 1.1])
    plot_profiles(plan, right.subplots(3, 1, sharex=True), problem=problem)
    plot_plan(plan, problem, left.add_subplot())  # last: its summary box is placed on the layout
    return fig


# --- profiles against time -----------------------------------------------------------------


def plot_profiles(
    plan: PlanLike,
    axes: Sequence[Axes] | None = None,
    *,
    problem: ProblemLike | None = None,
    label: str = "plan",
    others: Sequence[tuple[PlanLike, str]] = (),
) -> list[Axes]:
    """Draw v(t), omega(t) and dv/dt(t) of a plan, from its exact flat outputs.

    Parameters
    ----------
    plan : Plan or dict
        A :class:`planner.Plan` or its contract JSON.
    axes : sequence of three matplotlib.axes.Axes, optional
        Where to draw v [m/s], omega [rad/s] and dv/dt [m/s^2]; by default a new figure of
        three stacked axes sharing t [s].
    problem : Problem or dict, optional
        When it sets ``limits`` (``v_max``, ``omega_max``, ``a_max``), they are drawn as
        dashed lines (+-limit for omega and dv/dt).
    label : str
        The plan's legend entry, shown when there are ``others``.
    others : sequence of (plan, label)
        Other plans drawn under this one, styled as in :func:`plot_plan`; t runs to the
        longest final time.

    Returns
    -------
    list of matplotlib.axes.Axes
        The v, omega and dv/dt axes.
    """
    view = _plan_view(plan)
    axes = _profile_axes(axes)
    limits = _scene(problem).limits or {}
    _draw_profile_rows(axes, view, limits)
    if others:
        next(line for line in axes[0].lines if line.get_gid() == "v").set_label(label)
    longest = view.phases.final_time
    for k, (other, other_label) in enumerate(others):
        colour, dashes = OTHER_PLANS[k % len(OTHER_PLANS)]
        other_view = _plan_view(other)
        for ax, (t, values, name) in zip(axes, _profile_values(other_view), strict=True):
            ax.plot(
                t, values, color=colour, linestyle=dashes, linewidth=1.4, zorder=2,
                label=other_label if ax is axes[0] else None, gid=f"other-{name}-{k}",
            )  # fmt: skip
        longest = max(longest, other_view.phases.final_time)
    for ax in axes:
        ax.set_xlim(0.0, longest)
    _share_time_axis(axes)
    handles, labels = axes[0].get_legend_handles_labels()
    if any(limits.get(k) is not None for k in ("v_max", "omega_max", "a_max")):
        handles.append(Line2D([], [], color=LIMIT, linestyle="--"))
        labels.append("limit")
    if others or len(handles) > 1:
        axes[0].legend(handles, labels, fontsize=8, loc="best", framealpha=0.85, edgecolor="none")
    elif handles:
        axes[0].legend(handles, labels, fontsize=8.5, loc="best")
    return axes


def _profile_values(view: _PlanView) -> list[tuple[FloatArray, FloatArray, str]]:
    """(t in s, values, name) of v [m/s], omega [rad/s] and dv/dt [m/s^2] on a dense grid."""
    tau = np.linspace(0.0, 1.0, DENSE_POINTS)
    traj = _sampled(view.phases, tau)
    t = tau * view.phases.final_time
    return [(t, traj.v, "v"), (t, traj.omega, "omega"), (t, traj.accel, "accel")]


def _profile_axes(axes: Sequence[Axes] | None) -> list[Axes]:
    """The three given axes, or a new figure of three stacked axes sharing t."""
    if axes is None:
        fig = plt.figure(figsize=(5.0, 5.0), layout="constrained")
        return list(fig.subplots(3, 1, sharex=True))
    axes = list(axes)
    if len(axes) != 3:
        raise ValueError("axes: need three axes (v, omega, dv/dt)")
    return axes


def _draw_profile_rows(
    axes: list[Axes], view: _PlanView, limits: Mapping[str, float | None]
) -> None:
    """v, omega and dv/dt, one an axes, each with its limit (+-limit for omega and dv/dt)."""
    rows = (
        ("$v$ [m/s]", limits.get("v_max"), False),
        ("$\\omega$ [rad/s]", limits.get("omega_max"), True),
        ("$\\dot v$ [m/s$^2$]", limits.get("a_max"), True),
    )
    values = _profile_values(view)
    for ax, (label, bound, symmetric), (t, curve, name) in zip(axes, rows, values, strict=True):
        ax.axhline(0.0, color="0.6", linewidth=0.6, zorder=1)
        ax.plot(t, curve, color=PATH, linewidth=1.6, zorder=3, gid=name)
        if bound is not None:
            for level in (bound, -bound) if symmetric else (bound,):
                ax.axhline(
                    level, color=LIMIT, linestyle="--", linewidth=1.0, zorder=2, gid=f"{name}-limit"
                )
        ax.set_ylabel(label)
        ax.spines[["top", "right"]].set_visible(False)
        _style(ax)


def _share_time_axis(axes: list[Axes]) -> None:
    """t labelled once, under the bottom axes, with the y labels aligned."""
    axes[-1].set_xlabel("$t$ [s]")
    axes[-1].figure.align_ylabels(axes)
    for ax in axes[:-1]:
        if ax.get_shared_x_axes().joined(ax, axes[-1]):
            ax.tick_params(labelbottom=False)  # t is read off the bottom axes


# --- a rollout over its reference ----------------------------------------------------------


@dataclass(frozen=True)
class _RolloutView:
    t: FloatArray
    state: FloatArray  # x, y, theta of the robot (wheel point)
    reference: FloatArray  # x, y, theta of the plan


def _rollout_view(rollout: RolloutLike) -> tuple[_RolloutView, FloatArray | None]:
    """The run, and its P error when the object carries it."""
    if isinstance(rollout, Rollout):
        view = _RolloutView(rollout.t, rollout.state[:3], rollout.reference[:3])
        return view, rollout.p_error
    rollout = _as_mapping(rollout)
    if not isinstance(rollout, Mapping):
        raise TypeError("rollout: a planner.Rollout or a Rollout JSON dict")
    run, ref = rollout.get("trajectory"), rollout.get("reference")
    if not isinstance(run, Mapping) or not isinstance(ref, Mapping):
        raise TypeError("rollout: the Rollout JSON needs 'trajectory' and 'reference'")
    keys = ("x", "y", "theta")
    return (
        _RolloutView(
            np.asarray(run["t"], dtype=float),
            np.array([run[k] for k in keys], dtype=float),
            np.array([ref[k] for k in keys], dtype=float),
        ),
        None,
    )


def plot_rollout(
    rollout: RolloutLike,
    ax: Axes | Sequence[Axes] | None = None,
    *,
    problem: ProblemLike | None = None,
    epsilon: float | None = None,
) -> list[Axes]:
    """Draw a tracked run over its reference in the plane, and its position error against time.

    The error panel shows the error of point P (the controlled point, ``epsilon`` ahead of
    the wheel axle) when it is known, that is for a :class:`planner.Rollout` or when
    ``epsilon`` is given, and always the error of the wheel point itself, each labelled.

    Parameters
    ----------
    rollout : Rollout or dict
        A :class:`planner.Rollout` or the contract's Rollout response JSON.
    ax : matplotlib.axes.Axes or pair of Axes, optional
        A pair (plane, error) to draw both; a single Axes to draw only the plane; by default
        a new figure with both side by side.
    problem : Problem or dict, optional
        For the discs (a Problem, Problem JSON, or the Rollout request with ``obstacles`` and
        ``robot_radius``).
    epsilon : float, optional
        Distance of P ahead of the wheel point, m. A Rollout object's own P error is used
        when None; for a dict without it, only the wheel-point error is drawn.

    Returns
    -------
    list of matplotlib.axes.Axes
        The plane axes, then the error axes if drawn.
    """
    view, p_error = _rollout_view(rollout)
    axes = _rollout_axes(ax)
    scene = _scene(problem)
    _draw_rollout_plane(axes[0], view, scene)
    if len(axes) == 2:
        _draw_position_errors(axes[1], view, p_error, epsilon)
    return axes


def _rollout_axes(ax: Axes | Sequence[Axes] | None) -> list[Axes]:
    """[plane] for one Axes, the pair given, or a new figure's (plane, error) side by side."""
    if ax is None:
        fig = plt.figure(figsize=(9.0, 4.0), layout="constrained")
        return list(fig.subplots(1, 2, width_ratios=[1.0, 1.15]))
    if isinstance(ax, Axes):
        return [ax]
    axes = list(ax)
    if len(axes) != 2:
        raise ValueError("ax: one Axes (the plane) or a pair (plane, error)")
    return axes


def _draw_rollout_plane(plane: Axes, view: _RolloutView, scene: _Scene) -> None:
    """The discs, the reference and the tracked wheel point, with their starts and legend."""
    _draw_discs(plane, scene)
    (x, y, _), (rx, ry, _) = view.state, view.reference
    # The tracked line is wide and pale, the reference thin, dashed and on top: once the
    # robot has converged, the reference is still seen running along the tracked line.
    plane.plot(
        x,
        y,
        color=TRACKED_WIDE,
        linewidth=3.2,
        solid_capstyle="round",
        zorder=3,
        label="tracked (wheel point)",
        gid="tracked",
    )
    plane.plot(
        rx,
        ry,
        color=REFERENCE,
        linestyle=(0, (4, 2.5)),
        linewidth=1.1,
        zorder=4,
        label="reference (plan)",
        gid="reference",
    )
    plane.plot([x[0]], [y[0]], "o", color=TRACKED, markersize=6, zorder=5, label="robot start")
    plane.plot(
        [rx[0]],
        [ry[0]],
        "o",
        color=REFERENCE,
        markersize=5,
        zorder=5,
        markerfacecolor="white",
        label="reference start",
    )
    _set_limits(plane, _bounds([*x, *rx], [*y, *ry], scene))
    plane.set_xlabel("x [m]")
    plane.set_ylabel("y [m]")
    _style(plane)
    order = ("reference (", "tracked", "reference start", "robot start", "obstacle", "inflated")
    _legend_below(plane, 2, order)


def _draw_position_errors(
    err: Axes, view: _RolloutView, p_error: FloatArray | None, epsilon: float | None
) -> None:
    """P's error (the given one, or from ``epsilon``) when known, and the wheel point's."""
    (x, y, theta), (rx, ry, rtheta) = view.state, view.reference
    wheel = np.hypot(x - rx, y - ry)
    if epsilon is not None:
        p_error = np.hypot(
            rx + epsilon * np.cos(rtheta) - x - epsilon * np.cos(theta),
            ry + epsilon * np.sin(rtheta) - y - epsilon * np.sin(theta),
        )
    if p_error is not None:
        lab = "point P" + (f" ($\\varepsilon$ = {epsilon:g} m)" if epsilon is not None else "")
        err.plot(view.t, p_error, color=TRACKED, linewidth=1.6, label=lab, gid="p-error")
    err.plot(
        view.t,
        wheel,
        color=REFERENCE,
        linestyle="--",
        linewidth=1.3,
        label="wheel point",
        gid="wheel-error",
    )
    err.set_xlim(view.t[0], view.t[-1])
    err.set_ylim(bottom=0.0)
    err.set_xlabel("$t$ [s]")
    err.set_ylabel("position error [m]")
    err.spines[["top", "right"]].set_visible(False)
    _style(err)
    err.legend(loc="best", fontsize=8.5, frameon=False)


# --- batch runs ------------------------------------------------------------------------------


#: A panel's values by (suite, method) group: (value, status) pairs.
_Groups = list[list[tuple[float, Any]]]


def _status_colour(status: Any) -> str:
    return STATUS_COLOURS.get(status, OTHER_STATUS) if isinstance(status, str) else OTHER_STATUS


def _strip(ax: Axes, groups: _Groups, rng: np.random.Generator) -> None:
    """Box plots of each group's values, with the values themselves jittered over them."""
    filled = [i for i, g in enumerate(groups) if g]
    if filled:
        ax.boxplot(
            [[v for v, _ in groups[i]] for i in filled],
            positions=filled,
            widths=0.55,
            showfliers=False,
            medianprops={"color": "black", "linewidth": 1.2},
            boxprops={"color": "0.4"},
            whiskerprops={"color": "0.4"},
            capprops={"color": "0.4"},
        )
    for i, group in enumerate(groups):
        if group:
            values = np.array([v for v, _ in group])
            ax.scatter(
                i + rng.uniform(-0.18, 0.18, values.size),
                values,
                s=11,
                c=[_status_colour(s) for _, s in group],
                alpha=0.8,
                linewidths=0,
                zorder=3,
            )


def plot_distributions(records: Iterable[Mapping[str, Any]]) -> Figure:
    """Wall time and cost against the cubic baseline of batch records, per suite and method.

    Two panels of box plots with every record drawn over them, coloured by status: the
    wall time of each record (ms, log scale when it spans more than a decade and a half), and
    ``cost / cubic_cost``, the cost ratio to the cubic baseline at the same final time, for
    every plan with a cost, as in :func:`uniplan.batch.summarise` (the colour tells a plan
    that breaks a constraint). Records missing a value, or with None, are left out of that
    panel only.

    Parameters
    ----------
    records : iterable of dict
        Batch records with keys ``suite``, ``method``, ``status``, ``wall_time_ms``, ``cost``
        and, optionally, ``cubic_cost``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    records = [r for r in records if isinstance(r, Mapping)]
    keys, times, ratios = _group_records(records)
    # One panel above the other, so that each group's label has room under it.
    width = min(16.0, max(7.0, 2.0 + 1.2 * len(keys)))
    fig = plt.figure(figsize=(width, 7.0), layout="constrained")
    ax_time, ax_cost = fig.subplots(2, 1)
    panels = (
        (ax_time, times, "wall time [ms]"),
        (ax_cost, ratios, "cost / cubic's cost at the same $T_f$"),
    )
    _draw_strips(panels, keys)
    values = [v for g in times for v, _ in g]
    if values and max(values) > 30 * min(values):
        ax_time.set_yscale("log")
    handles = _status_handles(records)
    if any(ratios):
        handles.append(_parity_line(ax_cost))
    fig.suptitle(
        "Batch run: wall time and cost against the cubic, per suite and method "
        f"({len(records)} records)",
        fontsize=11,
    )
    ax_cost.set_xlabel("suite, method, number of records", fontsize=9)
    _figure_legend(fig, handles, "outside lower center", 8.5)
    return fig


def _status_handles(records: list[Mapping[str, Any]]) -> list[Any]:
    """A legend marker for each status colour that the records draw."""
    drawn = {_status_colour(r.get("status")) for r in records}
    return [
        Line2D([], [], marker="o", linestyle="none", color=c, markersize=5, label=s)
        for s, c in [*STATUS_COLOURS.items(), ("other", OTHER_STATUS)]
        if c in drawn
    ]


def _parity_line(ax: Axes) -> Line2D:
    """The dotted line at ratio 1 (the cubic's cost), labelled on the axes; its legend entry."""
    parity = "cost = the cubic's (ratio 1)"
    ax.axhline(1.0, color="0.4", linestyle=":", linewidth=1.1, zorder=1, label=parity)
    ax.annotate(
        "1 = the cubic's cost",
        xy=(1.0, 1.0),
        xycoords=("axes fraction", "data"),
        xytext=(-4, 3),
        textcoords="offset points",
        ha="right",
        va="bottom",
        fontsize=8,
        color="0.3",
    )
    return Line2D([], [], color="0.4", linestyle=":", linewidth=1.1, label=parity)


def _group_records(
    records: list[Mapping[str, Any]],
) -> tuple[list[tuple[str, str]], _Groups, _Groups]:
    """(suite, method) keys in order of first appearance, and each one's times and ratios."""
    keys: list[tuple[str, str]] = []
    for r in records:
        key = (str(r.get("suite", "?")), str(r.get("method", "?")))
        if key not in keys:
            keys.append(key)
    times: _Groups = [[] for _ in keys]
    ratios: _Groups = [[] for _ in keys]
    for r in records:
        i = keys.index((str(r.get("suite", "?")), str(r.get("method", "?"))))
        status = r.get("status")
        wall = _number(r.get("wall_time_ms"))
        if wall is not None and wall > 0:
            times[i].append((wall, status))
        cost, cubic = _number(r.get("cost")), _number(r.get("cubic_cost"))
        if cost is not None and cubic is not None and cubic > 0:
            ratios[i].append((cost / cubic, status))
    return keys, times, ratios


def _draw_strips(panels: Sequence[tuple[Axes, _Groups, str]], keys: list[tuple[str, str]]) -> None:
    """Each panel's strips, labelled by group; one jitter generator for all, in turn."""
    rng = np.random.default_rng(0)
    for ax, groups, label in panels:
        _strip(ax, groups, rng)
        # "method" said each time: the seed suite run by the seed method would otherwise
        # read "seed / seed".
        ax.set_xticks(
            range(len(keys)),
            [f"{s}\nmethod {m}\nn = {len(g)}" for (s, m), g in zip(keys, groups, strict=True)],
            fontsize=8.5,
        )
        ax.set_xlim(-0.6, max(len(keys), 1) - 0.4)
        ax.set_ylabel(label)
        ax.spines[["top", "right"]].set_visible(False)
        _style(ax)
        ax.grid(False, axis="x")
        if not any(groups):
            ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", color="0.5")


def plot_plan_grid(
    pairs: Sequence[tuple[ProblemLike | None, PlanLike]],
    columns: int = 4,
    *,
    titles: Sequence[str] | None = None,
) -> Figure:
    """A grid of plans drawn over their obstacles, one small panel each.

    Parameters
    ----------
    pairs : sequence of (problem, plan)
        Problem JSON (or Problem, or None) and Plan JSON (or Plan) of each panel.
    columns : int
        Panels per row.
    titles : sequence of str, optional
        A title per panel (a scenario id, say); the panel's status, cost and certified
        clearance are written under it.

    Returns
    -------
    matplotlib.figure.Figure
    """
    pairs = list(pairs)
    columns = max(1, min(int(columns), max(len(pairs), 1)))
    rows = max(1, math.ceil(len(pairs) / columns))
    fig = plt.figure(figsize=(2.7 * columns, 2.7 * rows + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, columns, squeeze=False)).ravel()
    for i, ax in enumerate(axes):
        if i >= len(pairs):
            ax.set_axis_off()
            continue
        problem, plan = pairs[i]
        head = titles[i] if titles is not None and i < len(titles) else None
        _grid_panel(ax, problem, plan, head)
    if not pairs:
        axes[0].text(0.5, 0.5, "no plans", ha="center", va="center", color="0.5")
    else:
        handles = [
            Line2D([], [], color=PATH, linewidth=1.8, label="path"),
            Line2D([], [], marker="o", color=START, linestyle="none", label="start"),
            Line2D([], [], marker="s", color=GOAL, linestyle="none", label="goal"),
            Patch(facecolor=DISC_FACE, edgecolor=DISC_EDGE, label="obstacle"),
            Patch(fill=False, edgecolor=DISC_EDGE, linestyle="--", label="inflated"),
        ]
        if any(_plan_view(plan).phases.turns for _, plan in pairs):
            handles.append(
                Line2D(
                    [],
                    [],
                    marker="o",
                    markerfacecolor="none",
                    markeredgecolor=TURN,
                    linestyle="none",
                    label="turn in place",
                )
            )
        _figure_legend(fig, handles, "outside lower center", 8.0)
        fig.suptitle(
            "J: the plan's cost;  clr: its clearance from the inflated discs, m, certified "
            "for all t (none without discs)",
            fontsize=8.5,
            color="0.25",
        )
    return fig


def _grid_panel(ax: Axes, problem: ProblemLike | None, plan: PlanLike, head: str | None) -> None:
    """One small plan, titled with ``head`` over its status, cost and certified clearance."""
    view = _plan_view(plan)
    _frame_plan(ax, _draw_plan(ax, view, _scene(problem), full=False), square=True)
    ax.xaxis.label.set_fontsize(8)
    ax.yaxis.label.set_fontsize(8)
    ax.tick_params(labelsize=7.5)
    facts = [view.status or "?"]
    if view.cost is not None:
        facts.append(f"J {view.cost:.2f}")
    if view.certified is not None:
        facts.append(f"clr {view.certified:.3f} m")
    text = ", ".join(facts) if head is None else f"{head}\n{', '.join(facts)}"
    ax.set_title(
        text,
        fontsize=8,
        color=_status_colour(view.status)
        if view.status not in ("optimal", "feasible")
        else "black",
    )


def _figure_legend(fig: Figure, handles: Sequence[Any], where: str, fontsize: float) -> None:
    """One row of legend entries outside the axes (constrained layout keeps it in view)."""
    if handles:
        fig.legend(handles=handles, loc=where, ncols=len(handles), fontsize=fontsize, frameon=False)


# --- saving --------------------------------------------------------------------------------


def save(fig_or_ax: Figure | Axes | Sequence[Axes], path: str | Path, dpi: int = 150) -> Path:
    """Write a figure to ``path`` (format from the suffix: .png, .pdf, .svg, ...).

    The image is ``figsize * dpi`` pixels: the figures are laid out by matplotlib's
    constrained layout, so nothing is cropped. Parent directories are created.

    Parameters
    ----------
    fig_or_ax : Figure, Axes or sequence of Axes
        The figure, or any axes of it (what the plot functions return).
    path : str or Path
    dpi : int
        Dots per inch (for raster formats).

    Returns
    -------
    Path
        The path written.
    """
    target: Any = fig_or_ax
    if not isinstance(target, (Figure, Axes, SubFigure)):
        target = next(iter(target))
    while not isinstance(target, Figure):
        target = target.figure
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    target.savefig(path, dpi=dpi)
    return path
