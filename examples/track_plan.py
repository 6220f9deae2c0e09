"""Plan around a disc, then simulate the robot tracking it from an offset start.

Run: ``python examples/track_plan.py``

The saturated case clips |v| at 1.3 m/s and |omega| at 2 rad/s, a little above what the plan
itself asks (about 1.1 m/s and 2 rad/s): the offset is corrected with the commands clipped now
and then. Saturating below the plan's own speeds (v_max 1.0 m/s) breaks the exponential
decay of the error: the robot falls behind, ends with a heading error, and its tracked path
clips the disc by a millimetre although the plan clears it. Plan with limits at least as
tight as the robot's (``limits`` in the Problem), and track with saturation above them.
"""

from __future__ import annotations

from planner import Problem, RolloutRequest, plan, rollout

DISC = {"x": 2.5, "y": 2.5, "radius": 1.0}


def main() -> None:
    problem = Problem.from_dict(
        {
            "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
            "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
            "obstacles": [DISC],
            "robot_radius": 0.2,
        }
    )
    planned = plan(problem)
    print(
        f"plan: {planned.status}, T_f = {planned.final_time:.2f} s, cost {planned.cost:.3f}, "
        f"proven clearance {planned.assessment.certified_lower_bound:.3f} m"
    )
    for label, extra in (
        ("ideal", {}),
        ("offset 0.3 m, 0.3 rad", {"initial_error": {"x": -0.3, "y": 0.3, "theta": 0.3}}),
        (
            "same, saturated",
            {
                "initial_error": {"x": -0.3, "y": 0.3, "theta": 0.3},
                "limits": {"v_max": 1.3, "omega_max": 2.0},
            },
        ),
        (
            "same, digital 50 ms",
            {"initial_error": {"x": -0.3, "y": 0.3, "theta": 0.3}, "sample_time": 0.05},
        ),
    ):
        request = RolloutRequest.from_dict(
            {
                "plan": planned.to_dict(),
                "controller": {"epsilon": 0.1, "gain": 2.0},
                "obstacles": [DISC],
                "robot_radius": 0.2,
                **extra,
            }
        )
        m = rollout(request).metrics
        print(
            f"{label:>22}: P error max {m['max_position_error']:.4f} m, rms "
            f"{m['rms_position_error']:.4f} m, final {m['final_position_error']:.2e} m; "
            f"final heading error {m['final_heading_error']:.4f} rad; saturated "
            f"{100 * m['saturated_fraction']:.0f}% of the time; tracked clearance "
            f"{m['min_clearance']:.3f} m"
        )


if __name__ == "__main__":
    main()
