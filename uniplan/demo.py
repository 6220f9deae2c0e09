"""``uniplan demo``: the exam's exercise end to end, with the numbers to compare against it.

The cubic of Exercise 3.2, the seed's optimum of Exercise 3.3, the optimal plan without and
with the exam's disc, and the robot tracking the plan with the controller of Exercise 4
from an offset start; then one picture of it all (:func:`demo_figure` says what it draws).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from planner.planning import plan
from planner.problem import Problem
from planner.result import Plan
from planner.tracking import RolloutRequest, rollout
from uniplan.suites import SEED_DISC, SEED_PROBLEM

INITIAL_ERROR = {"x": -0.3, "y": 0.3, "theta": 0.3}  # m, m, rad


def _timed(data: dict[str, Any]) -> tuple[Plan, float]:
    began = time.perf_counter()
    result = plan(Problem.from_dict(data))
    return result, 1e3 * (time.perf_counter() - began)


def run_demo(picture: str | Path | None = "uniplan-demo.png") -> dict[str, Any]:
    """Print the exercise's numbers and write the picture (skipped without matplotlib).

    Returns the plans and the rollout, keyed ``cubic``, ``seed``, ``optimal``,
    ``optimal_disc`` and ``rollout``.
    """
    plans: dict[str, Any] = {"cubic": _exercise_cubic(), "seed": _exercise_seed()}
    with_disc = {**SEED_PROBLEM, "obstacles": [SEED_DISC]}
    plans.update(_optimal_plans(with_disc))
    run = _tracking(plans["optimal_disc"])
    plans["rollout"] = run
    if picture is not None:
        _write_picture(picture, plans, with_disc)
    return plans


def disc_side(result: Plan) -> str:
    """Which side of the exam's disc a plan passes: ``left`` (above the diagonal y = x,
    through the upper left) or ``right``, read at the plan's closest approach."""
    t = np.linspace(0.0, result.final_time, 2001)
    x, y = result.phases.sample(t).x, result.phases.sample(t).y
    nearest = int(np.argmin(np.hypot(x - SEED_DISC["x"], y - SEED_DISC["y"])))
    return "left" if y[nearest] - x[nearest] > 0 else "right"


def _exercise_cubic() -> Plan:
    """Exercise 3.2: the cubic through the ends at rest, and the heading it misses."""
    print("Exercise 3.2: the cubic from (0, 0, 0) to (5, 5, 0), at rest at both ends, T_f = 1 s")
    cubic, _ = _timed({**SEED_PROBLEM, "method": "cubic", "final_time": 1.0})
    a, b = cubic.curve.x, cubic.curve.y
    print(f"  x(t) = {a[2]:g} t^2 {a[3]:+g} t^3,  y(t) = {b[2]:g} t^2 {b[3]:+g} t^3")
    print(
        f"  heading error at the ends: {cubic.assessment.boundary_heading:.4f} rad "
        f"(pi/4 = {math.pi / 4:.4f}): it drives the diagonal, not theta = 0; "
        f"status {cubic.status}"
    )
    return cubic


def _exercise_seed() -> Plan:
    """Exercise 3.3: the seed's optimum, against its closed form."""
    print("\nExercise 3.3: quartic x, cubic y, (a4, T_f) optimised; cost + 1.0 * T_f")
    seed, _ = _timed({**SEED_PROBLEM, "method": "seed"})
    print(
        f"  a4 = {seed.options['a4']:.3e}, T_f = {seed.final_time:.4f} s "
        f"(sqrt(60) = {math.sqrt(60):.4f}), cost {seed.cost:.4f} (2 sqrt(60) = "
        f"{2 * math.sqrt(60):.4f})"
    )
    print(
        f"  heading error {seed.assessment.boundary_heading:.4f} rad at rest: status {seed.status}"
    )
    return seed


def _optimal_plans(with_disc: dict[str, Any]) -> dict[str, Plan]:
    """The optimal planner without and with the disc, keyed ``optimal`` and ``optimal_disc``."""
    print("\nOptimal planner: Bezier flat outputs, free T_f, heading held at rest")
    plans: dict[str, Plan] = {}
    for key, label, data in (
        ("optimal", "no obstacle", SEED_PROBLEM),
        ("optimal_disc", "disc r = 1 m at (2.5, 2.5)", with_disc),
    ):
        result, ms = _timed(data)
        plans[key] = result
        _print_optimal(label, result, ms)
    print("  (a dense multiple-shooting solve of the same problems gives 14.555 and 15.205)")
    print(
        f"  the plan passes the disc on the {disc_side(plans['optimal_disc'])}; the other side "
        "costs the same: a half-turn about the disc's centre, run backwards, maps the problem "
        "onto itself (which side the solver settles on is a tie)"
    )
    return plans


def _print_optimal(label: str, result: Plan, ms: float) -> None:
    check = result.assessment
    print(
        f"  {label}: status {result.status}, T_f = {result.final_time:.3f} s, cost "
        f"{result.cost:.4f}, {result.solver.iterations if result.solver else 0} iterations, "
        f"{ms:.0f} ms (a first call builds the solver)"
    )
    print(
        f"    end errors: position {check.boundary_position:.1e} m, heading "
        f"{check.boundary_heading:.1e} rad, speed {check.boundary_speed:.1e} m/s"
    )
    if check.certified_lower_bound is not None:
        print(
            f"    clearance: sampled min {check.min_sampled:.4f} m, proven lower bound "
            f"{check.certified_lower_bound:.4f} m for all t"
        )


def _tracking(optimal_disc: Plan) -> Any:
    """Exercise 4: the robot tracking the plan around the disc from an offset start."""
    request = {
        "plan": optimal_disc.to_dict(),
        "initial_error": INITIAL_ERROR,
        "obstacles": [SEED_DISC],
    }
    run = rollout(RolloutRequest.from_dict(request))
    m = run.metrics
    print(
        "\nTracking (Exercise 4, epsilon 0.1 m, gain 2 /s) from an offset of "
        f"({INITIAL_ERROR['x']}, {INITIAL_ERROR['y']}) m, {INITIAL_ERROR['theta']} rad:"
    )
    print(
        f"  P error max {m['max_position_error']:.3f} m, rms {m['rms_position_error']:.3f} m, "
        f"final {m['final_position_error']:.1e} m; tracked path's clearance "
        f"{m['min_clearance']:.3f} m"
    )
    return run


def _write_picture(picture: str | Path, plans: dict[str, Any], problem: dict[str, Any]) -> None:
    """Write :func:`demo_figure`, or say why not where matplotlib is missing."""
    try:
        from uniplan import plot
    except ImportError as exc:
        print(f"\nno picture: {exc}")
    else:
        from matplotlib import pyplot

        figure = demo_figure(plans, problem)
        plot.save(figure, picture)
        pyplot.close(figure)
        print(f"\npicture: {picture}")


def _same_path(a: Plan, b: Plan) -> bool:
    """Whether two plans trace one path in the plane (to 1 mm), whatever their timing."""
    tau = np.linspace(0.0, 1.0, 401)
    pa, pb = a.phases.sample(tau * a.final_time), b.phases.sample(tau * b.final_time)
    ha = np.column_stack([pa.x, pa.y])
    hb = np.column_stack([pb.x, pb.y])
    gaps = np.min(np.linalg.norm(ha[:, None, :] - hb[None, :, :], axis=2), axis=1)
    return bool(gaps.max() < 1e-3)


def demo_figure(plans: dict[str, Any], problem: dict[str, Any]) -> Any:
    """Every plan of the demo in the plane, their profiles, and the robot tracking the plan.

    ``plans`` as :func:`run_demo` returns them. The plane shows the optimal plan round the
    disc over the optimal plan without it and the path of the cubic and the exam's optimum
    (one straight diagonal: the exam's optimum has ``a4 = 0``, so it is the cubic slowed to
    ``T_f = sqrt(60)``). The profiles show the two optimal plans and the exam's optimum; the
    cubic's (``T_f = 1 s``, v up to 10.6 m/s) would flatten them and is left out.
    """
    from matplotlib import pyplot

    from uniplan import plot

    cubic, seed = plans["cubic"], plans["seed"]
    exam = f"exam's optimum, $T_f$ = {seed.final_time:.2f} s"
    diagonal = (
        [(seed, "cubic and exam's optimum (one path)")]
        if _same_path(cubic, seed)
        else [(cubic, "cubic, $T_f$ = 1 s"), (seed, exam)]
    )
    around, without = "optimal, round the disc", (plans["optimal"], "optimal, no disc")
    figure = pyplot.figure(figsize=(15.0, 5.8), layout="constrained")
    left, middle, right = figure.subfigures(1, 3, width_ratios=[1.0, 1.0, 0.9])
    axes = middle.subplots(3, 1, sharex=True)
    plot.plot_profiles(
        plans["optimal_disc"], axes, label=around,
        others=[without, (seed, exam)],
    )  # fmt: skip
    axes[0].set_title("Profiles (the cubic's, at 1 s, left out)", fontsize=10)
    rows = right.subplots(2, 1, height_ratios=[2.0, 1.0])
    plane, _ = plot.plot_rollout(plans["rollout"], rows, problem=problem)
    plane.set_title("Tracking from an offset start", fontsize=10)
    plot.plot_plan(
        plans["optimal_disc"], problem, left.add_subplot(),
        title="Plans (the other side of the disc costs the same)",
        label=around, others=[without, *diagonal], legend_columns=2,
    )  # fmt: skip
    return figure
