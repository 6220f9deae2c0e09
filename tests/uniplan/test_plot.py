"""uniplan.plot: every figure writes a PNG of the promised size that is not blank, and
draws what it says (the exact path, discs true and inflated, the errors it names)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")  # headless, whatever the machine's default

import matplotlib.pyplot as plt
from matplotlib.patches import Circle

from planner import Problem, RolloutRequest, curve_from_dict, plan, rollout
from planner.curve import sample_normalised
from tests.conftest import check_png
from uniplan import plot as P

ROOT = Path(__file__).resolve().parents[2]
PROBLEM = {
    "start": {"x": 0, "y": 0, "theta": 0},
    "goal": {"x": 5, "y": 5, "theta": 0},
    "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
    "robot_radius": 0.2,
}
DPI = 80


@pytest.fixture(scope="module")
def planned():
    result = plan(Problem.from_dict(PROBLEM))
    assert result.status == "optimal"
    return result


@pytest.fixture(scope="module")
def run(planned):
    return rollout(
        RolloutRequest.from_dict(
            {
                "plan": planned.to_dict(),
                "controller": {"epsilon": 0.1, "gain": 2.0},
                "initial_error": {"x": -0.3, "y": 0.3, "theta": 0.3},
                "obstacles": PROBLEM["obstacles"],
                "robot_radius": PROBLEM["robot_radius"],
            }
        )
    )


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def write(fig_or_ax, tmp_path: Path, name: str) -> tuple[Path, tuple[float, float]]:
    """Save, and check that every axes with its labels and legend lies inside the figure."""
    path = P.save(fig_or_ax, tmp_path / "sub" / f"{name}.png", dpi=DPI)
    assert path.is_file() and path.stat().st_size > 0
    axes = fig_or_ax if not isinstance(fig_or_ax, list) else fig_or_ax[0]
    figure = axes if isinstance(axes, matplotlib.figure.Figure) else axes.figure
    renderer = figure.canvas.get_renderer()
    for ax in figure.axes:
        box, frame = ax.get_tightbbox(renderer), figure.bbox
        assert box.x0 >= -1 and box.y0 >= -1, f"{name}: cut off at the left or bottom"
        assert box.x1 <= frame.x1 + 1 and box.y1 <= frame.y1 + 1, f"{name}: cut off"
    return path, tuple(figure.get_size_inches())


def path_line(ax):
    (line,) = [line for line in ax.lines if line.get_gid() == "path"]
    return line.get_xydata()


@pytest.mark.parametrize("inputs", ["objects", "dicts"])
def test_plot_plan_writes_a_png(planned, tmp_path, inputs):
    if inputs == "objects":
        ax = P.plot_plan(planned, Problem.from_dict(PROBLEM), title="seed + disc")
    else:
        ax = P.plot_plan(planned.to_dict(), PROBLEM)
    check_png(*write(ax, tmp_path, "plan"), DPI)
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert ax.get_aspect() == 1.0
    (summary,) = [t for t in ax.texts if t.get_gid() == "summary"]
    text = summary.get_text()
    assert "optimal" in text and "certified" in text and f"{planned.cost:.3f}" in text


def test_the_drawn_path_is_the_exact_curve_and_clears_the_inflated_disc(planned):
    data = planned.to_dict()
    xy = path_line(P.plot_plan(data, PROBLEM))
    assert len(xy) > len(data["trajectory"]["t"])  # dense, not the returned samples
    np.testing.assert_allclose(xy[0], [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(xy[-1], [5.0, 5.0], atol=1e-9)
    exact = sample_normalised(curve_from_dict(data["flat_outputs"]), np.linspace(0, 1, len(xy)))
    np.testing.assert_allclose(xy, np.column_stack([exact.x, exact.y]), atol=1e-12)
    disc = PROBLEM["obstacles"][0]
    clearance = np.hypot(xy[:, 0] - disc["x"], xy[:, 1] - disc["y"]) - (
        disc["radius"] + PROBLEM["robot_radius"]
    )
    assert clearance.min() >= 0.0
    # Objects and dicts draw the same path.
    np.testing.assert_array_equal(xy, path_line(P.plot_plan(planned, Problem.from_dict(PROBLEM))))


def test_discs_are_drawn_true_and_inflated(planned):
    ax = P.plot_plan(planned, PROBLEM)
    patches = {p.get_gid(): p for p in ax.patches if isinstance(p, Circle)}
    true, inflated = patches["disc-0"], patches["inflated-disc-0"]
    assert true.get_radius() == pytest.approx(1.0)
    assert inflated.get_radius() == pytest.approx(1.0 + 0.2)
    assert true.center == inflated.center == (2.5, 2.5)
    assert true.get_fill() and not inflated.get_fill()
    assert inflated.get_linestyle() != "solid"


def test_an_infeasible_plan_says_what_it_violates(planned, tmp_path):
    cubic_problem = {**PROBLEM, "method": "cubic", "final_time": planned.final_time}
    cubic = plan(Problem.from_dict(cubic_problem))
    assert cubic.status == "infeasible"
    ax = P.plot_plan(cubic.to_dict(), cubic_problem, title="cubic")
    (summary,) = [t for t in ax.texts if t.get_gid() == "summary"]
    assert "infeasible" in summary.get_text() and "obstacles.0" in summary.get_text()
    check_png(*write(ax, tmp_path, "cubic"), DPI)


def test_plot_plan_without_a_problem_draws_the_plan_alone(planned, tmp_path):
    ax = P.plot_plan(planned.to_dict())
    assert not [p for p in ax.patches if isinstance(p, Circle)]
    start = next(line for line in ax.lines if line.get_gid() == "start").get_xydata()
    np.testing.assert_allclose(start[0], [0.0, 0.0], atol=1e-9)
    check_png(*write(ax, tmp_path, "plan-alone"), DPI)


def test_plot_profiles(planned, tmp_path):
    limited = {**PROBLEM, "limits": {"v_max": 1.2, "omega_max": 2.5, "a_max": 8.0}}
    axes = P.plot_profiles(planned.to_dict(), problem=limited)
    assert len(axes) == 3
    assert [ax.get_ylabel() for ax in axes] == [
        "$v$ [m/s]",
        "$\\omega$ [rad/s]",
        r"$\dot v$ [m/s$^2$]",
    ]
    assert axes[-1].get_xlabel() == "$t$ [s]"
    (v,) = [line for line in axes[0].lines if line.get_gid() == "v"]
    t, speed = v.get_xdata(), v.get_ydata()
    assert t[0] == 0.0 and t[-1] == pytest.approx(planned.final_time)
    assert speed[0] == pytest.approx(0.0, abs=1e-9) and speed[-1] == pytest.approx(0.0, abs=1e-9)
    limits = [line for ax in axes for line in ax.lines if (line.get_gid() or "").endswith("limit")]
    assert len(limits) == 1 + 2 + 2  # v_max, +-omega_max, +-a_max
    check_png(*write(axes, tmp_path, "profiles"), DPI)
    assert len(P.plot_profiles(planned)) == 3  # a Plan object, no limits


def test_plot_rollout_object_draws_the_p_error(run, tmp_path):
    axes = P.plot_rollout(run, problem=PROBLEM)
    assert len(axes) == 2
    (p_error,) = [line for line in axes[1].lines if line.get_gid() == "p-error"]
    np.testing.assert_array_equal(p_error.get_ydata(), run.p_error)
    assert p_error.get_ydata()[0] > 0.3  # the initial error is there
    assert any(isinstance(p, Circle) for p in axes[0].patches)
    check_png(*write(axes, tmp_path, "rollout"), DPI)


def test_plot_rollout_dict_labels_what_it_knows(run, tmp_path):
    data = run.to_dict()
    axes = P.plot_rollout(data)
    gids = {line.get_gid() for line in axes[1].lines}
    assert "wheel-error" in gids and "p-error" not in gids  # no epsilon: no P error
    (wheel,) = [line for line in axes[1].lines if line.get_gid() == "wheel-error"]
    expected = np.hypot(run.state[0] - run.reference[0], run.state[1] - run.reference[1])
    np.testing.assert_allclose(wheel.get_ydata(), expected, atol=1e-12)
    check_png(*write(axes, tmp_path, "rollout-dict"), DPI)
    axes = P.plot_rollout(data, problem={"obstacles": PROBLEM["obstacles"]}, epsilon=0.1)
    (p_error,) = [line for line in axes[1].lines if line.get_gid() == "p-error"]
    np.testing.assert_allclose(p_error.get_ydata(), run.p_error, atol=1e-9)
    _, plane = plt.subplots()
    assert P.plot_rollout(data, plane) == [plane]  # one Axes: the plane only


def records() -> list[dict]:
    rng = np.random.default_rng(1)
    out: list[dict] = []
    for suite in ("named", "random"):
        for method in ("optimal", "cubic"):
            for k in range(12):
                status = "optimal" if method == "optimal" else ("infeasible", "feasible")[k % 2]
                out.append(
                    {
                        "suite": suite,
                        "scenario": f"{suite}-{k}",
                        "method": method,
                        "status": status,
                        "cost": float(rng.uniform(14, 22)) if k != 3 else None,
                        "final_time": 7.7,
                        "certified_clearance": None,
                        "iterations": None,
                        "wall_time_ms": float(
                            rng.lognormal(2.5 if method == "optimal" else 0, 0.4)
                        ),
                        "worker": "w0",
                        **({"cubic_cost": float(rng.uniform(15, 23))} if k % 4 else {}),
                    }
                )
    out.append({"suite": "broken", "method": "optimal", "status": "failed", "wall_time_ms": 3.0})
    return out


@pytest.mark.slow
def test_plot_distributions(tmp_path):
    fig = P.plot_distributions(records())
    check_png(*write(fig, tmp_path, "distributions"), DPI)
    assert len(fig.axes) == 2
    empty = P.plot_distributions([])
    write(empty, tmp_path, "distributions-empty")


def test_plot_plan_grid(planned, tmp_path):
    cubic_problem = {**PROBLEM, "method": "cubic", "final_time": planned.final_time}
    cubic = plan(Problem.from_dict(cubic_problem))
    pairs = [(PROBLEM, planned.to_dict()), (cubic_problem, cubic.to_dict()), (None, planned)]
    fig = P.plot_plan_grid(pairs, columns=2, titles=["seed + disc", "cubic"])
    path, figsize = write(fig, tmp_path, "grid")
    check_png(path, figsize, DPI)
    assert len(fig.axes) == 4 and not fig.axes[3].axison  # 3 plans on a 2 x 2 grid
    assert figsize == pytest.approx((2 * 2.7, 2 * 2.7 + 0.6))
    write(P.plot_plan_grid([]), tmp_path, "grid-empty")


def test_the_grid_legend_names_turns_in_place_only_where_one_is_drawn(planned):
    turn_around = {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": -2, "y": 1.5, "theta": 3}}
    turning = plan(Problem.from_dict(turn_around))
    assert turning.phases.turns

    def labels(pairs: list) -> set[str]:
        return {t.get_text() for t in P.plot_plan_grid(pairs).legends[0].get_texts()}

    assert "turn in place" in labels([(PROBLEM, planned), (turn_around, turning.to_dict())])
    assert "turn in place" not in labels([(PROBLEM, planned)])


def test_import_planner_does_not_import_matplotlib():
    code = "import planner, sys; assert 'matplotlib' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_missing_matplotlib_names_the_extra():
    code = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "try:\n    import uniplan.plot\nexcept ImportError as exc:\n    print(exc)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, cwd=ROOT, capture_output=True, text=True
    )
    assert "pip install 'uniplan[plot]'" in out.stdout


# --- what the pictures must not hide (issue 15) --------------------------------------------

THIN = {
    "start": {"x": 0, "y": 0, "theta": 0},
    "goal": {"x": 12, "y": 0.3, "theta": 0},
    "obstacles": [
        {"x": 0.5, "y": -0.7, "radius": 0.3},
        {"x": 3, "y": 0.9, "radius": 0.4},
        {"x": 6, "y": -0.7, "radius": 0.4},
        {"x": 9, "y": 0.8, "radius": 0.3},
        {"x": 11.5, "y": -0.6, "radius": 0.3},
    ],
    "robot_radius": 0.1,
}


def summary_box_in_data(ax):
    """The summary's frame in data coordinates (x0, x1, y0, y1), on the saved layout."""
    (summary,) = [t for t in ax.texts if t.get_gid() == "summary"]
    ax.get_figure(root=True).canvas.draw()
    frame = summary.get_bbox_patch().get_window_extent()
    (x0, y0), (x1, y1) = ax.transData.inverted().transform(
        [[frame.x0, frame.y0], [frame.x1, frame.y1]]
    )
    return x0, x1, y0, y1


def covered(box, xy) -> int:
    x0, x1, y0, y1 = box
    return int(
        np.count_nonzero((xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1))
    )


def disc_area(problem) -> np.ndarray:
    """Points filling each inflated disc, shape (N, 2)."""
    angles, parts = np.linspace(0, 2 * np.pi, 90), []
    for d in problem["obstacles"]:
        for r in np.linspace(0, d["radius"] + problem["robot_radius"], 8):
            parts.append(
                np.column_stack([d["x"] + r * np.cos(angles), d["y"] + r * np.sin(angles)])
            )
    return np.concatenate(parts)


@pytest.mark.slow  # about a second each: a figure drawn and its pixels searched
@pytest.mark.parametrize("scene", ["seed + disc", "thin"])
def test_the_summary_box_covers_neither_path_nor_discs(planned, tmp_path, scene):
    problem, result = (PROBLEM, planned) if scene == "seed + disc" else (THIN, None)
    result = result or plan(Problem.from_dict(THIN))
    fig = P.plan_figure(result, problem)
    ax = fig.axes[-1]  # the plan axes is drawn last
    write(fig, tmp_path, "summary-" + scene.replace(" ", ""))
    box = summary_box_in_data(ax)
    assert covered(box, path_line(ax)) == 0
    assert covered(box, disc_area(problem)) == 0
    inside = (
        ax.get_xlim()[0] <= box[0] and box[1] <= ax.get_xlim()[1] and box[3] <= ax.get_ylim()[1]
    )
    # Five discs along a 12 m strip leave no corner free: the box goes above the axes.
    assert inside == (scene == "seed + disc")


def test_the_legend_leaves_no_entry_alone_on_a_row(planned):
    ax = P.plot_plan(planned, {**PROBLEM, "robot_radius": 0.0})  # path, obstacle, start, goal
    legend = ax.get_legend()
    assert len(legend.get_texts()) == 4 and legend._ncols == 2  # 2 + 2, not 3 + 1


def test_the_reference_stays_visible_over_the_tracked_line(run):
    plane, _ = P.plot_rollout(run, problem=PROBLEM)
    lines = {line.get_gid(): line for line in plane.lines}
    reference, tracked = lines["reference"], lines["tracked"]
    assert reference.get_zorder() > tracked.get_zorder()
    assert reference.get_linestyle() != "-" and reference.get_linewidth() < tracked.get_linewidth()


def test_the_batch_plots_say_what_they_show(planned):
    fig = P.plot_distributions(records())
    assert "wall time and cost against the cubic" in fig.get_suptitle()
    ax_time, ax_cost = fig.axes
    (parity,) = [line for line in ax_cost.lines if line.get_label().startswith("cost = the cubic")]
    assert set(parity.get_ydata()) == {1.0}
    legend_texts = {t.get_text() for t in fig.legends[0].get_texts()}
    assert parity.get_label() in legend_texts
    ticks = [t.get_text() for t in ax_time.get_xticklabels()]
    assert ticks[0] == "named\nmethod optimal\nn = 12"
    grid = P.plot_plan_grid([(PROBLEM, planned)])
    assert "clr: its clearance from the inflated discs" in grid.get_suptitle()
    assert "clr 0.0" in grid.axes[0].get_title()


def test_grid_markers_leave_the_pose_arrows_visible(planned):
    ax = P.plot_plan_grid([(PROBLEM, planned)]).axes[0]
    start = next(line for line in ax.lines if line.get_gid() == "start")
    arrows = [t for t in ax.texts if getattr(t, "arrow_patch", None) is not None]
    assert start.get_markersize() < 7.0
    assert arrows and all(a.get_zorder() > start.get_zorder() for a in arrows)


@pytest.mark.slow
def test_the_demo_draws_every_plan_it_prints(tmp_path, capsys):
    from uniplan.demo import demo_figure, run_demo

    plans = run_demo(picture=None)
    out = capsys.readouterr().out
    assert re.search(r"passes the disc on the (left|right); the other side costs the same", out)
    fig = demo_figure(plans, {**PROBLEM, "robot_radius": 0.0})
    check_png(*write(fig, tmp_path, "demo"), DPI)
    plane = next(ax for ax in fig.axes if ax.get_title().startswith("Plans"))
    lines = {line.get_gid(): line for line in plane.lines}
    tau = np.linspace(0, 1, P.DENSE_POINTS)
    for gid, key in (
        ("path", "optimal_disc"),
        ("other-path-0", "optimal"),
        ("other-path-1", "seed"),
    ):
        exact = plans[key].phases.sample(tau * plans[key].final_time)
        np.testing.assert_allclose(
            lines[gid].get_xydata(), np.column_stack([exact.x, exact.y]), atol=1e-9
        )
    # The cubic's path is the exam optimum's (the diagonal), drawn once and labelled for both.
    assert "cubic and exam's optimum" in lines["other-path-1"].get_label()
    cubic = plans["cubic"].phases.sample(np.linspace(0, 1, 11))
    np.testing.assert_allclose(cubic.x, cubic.y, atol=1e-12)
    assert "other-path-2" not in lines
    labels = {t.get_text() for t in plane.get_legend().get_texts()}
    assert {"optimal, round the disc", "optimal, no disc", "start", "goal"} <= labels
    v_axes = next(ax for ax in fig.axes if any(line.get_gid() == "other-v-1" for line in ax.lines))
    seed_v = next(line for line in v_axes.lines if line.get_gid() == "other-v-1")
    exact = plans["seed"].phases.sample(tau * plans["seed"].final_time)
    np.testing.assert_allclose(seed_v.get_ydata(), exact.v, atol=1e-9)
