"""uniplan.plot: every figure writes a PNG of the promised size that is not blank, and
draws what it says (the exact path, discs true and inflated, the errors it names)."""

from __future__ import annotations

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
    assert figsize == pytest.approx((2 * 2.7, 2 * 2.7 + 0.35))
    write(P.plot_plan_grid([]), tmp_path, "grid-empty")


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
