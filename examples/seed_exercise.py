"""The exam's unicycle exercise, end to end, with the numbers to compare against it.

Run: ``python examples/seed_exercise.py``
"""

from __future__ import annotations

import math
import time

from planner import Problem, plan

SEED = {"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": {"x": 5.0, "y": 5.0, "theta": 0.0}}
DISC = {"x": 2.5, "y": 2.5, "radius": 1.0}


def _timed(data: dict):
    began = time.perf_counter()
    result = plan(Problem.from_dict(data))
    return result, 1e3 * (time.perf_counter() - began)


def main() -> None:
    print("Exercise 3.2: the cubic from (0, 0, 0) to (5, 5, 0), at rest at both ends, t_f = 1 s")
    cubic, _ = _timed({**SEED, "method": "cubic", "final_time": 1.0})
    a, b = cubic.curve.x, cubic.curve.y
    print(f"  x(t) = {a[2]:g} t^2 {a[3]:+g} t^3,  y(t) = {b[2]:g} t^2 {b[3]:+g} t^3")
    print(
        f"  heading error at the ends: {cubic.assessment.boundary_heading:.4f} rad "
        f"(pi/4 = {math.pi / 4:.4f}): it drives the diagonal, not theta = 0"
    )
    print(
        f"  cost integral (v^2 + 0.1 omega^2) dt = {cubic.cost_effort:.3f}, status {cubic.status}"
    )

    print("\nExercise 3.3: quartic x, cubic y, (a4, T_f) optimised; cost + 1.0 * T_f")
    seed, ms = _timed({**SEED, "method": "seed"})
    print(
        f"  a4 = {seed.options['a4']:.3e}, T_f = {seed.final_time:.3f} s, "
        f"cost {seed.cost:.4f} (effort {seed.cost_effort:.4f} + time {seed.cost_time:.4f})"
    )
    print(f"  heading error {seed.assessment.boundary_heading:.4f} rad: status {seed.status}")

    print("\nOptimal planner: Bezier flat outputs, free T_f, heading held at rest")
    for label, data in (
        ("no obstacle", SEED),
        ("disc r=1 at (2.5, 2.5)", {**SEED, "obstacles": [DISC]}),
    ):
        result, ms = _timed(data)
        a = result.assessment
        print(
            f"  {label}: status {result.status}, T_f = {result.final_time:.3f} s, "
            f"cost {result.cost:.4f}, {result.solver.iterations} iterations, {ms:.0f} ms "
            f"(first call includes building the solver)"
        )
        print(
            f"    end errors: position {a.boundary_position:.1e} m, heading "
            f"{a.boundary_heading:.1e} rad, speed {a.boundary_speed:.1e} m/s"
        )
        if a.certified_lower_bound is not None:
            print(
                f"    clearance: sampled min {a.min_sampled:.4f} m, proven lower bound "
                f"{a.certified_lower_bound:.4f} m for all t"
            )
    print("\n  A dense multiple-shooting solve of the same continuous problem gives 14.555 and")
    print("  15.205 (benchmarks/bench_planner.py measures it again).")


if __name__ == "__main__":
    main()
