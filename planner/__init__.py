"""Optimal, provably collision-free trajectory planning for unicycle robots.

>>> from planner import Problem, plan
>>> result = plan(Problem.from_dict({"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 5}}))
>>> result.status
'optimal'
"""

from planner.curve import BezierCurve, MonomialCurve, curve_from_dict
from planner.errors import FieldError, InvalidProblem
from planner.planning import plan
from planner.problem import Disc, Limits, PlannerOptions, Pose, Problem, Weights
from planner.result import Plan
from planner.tracking import FeedbackLinearization, Rollout, RolloutRequest, rollout

__version__ = "0.1.0"

__all__ = [
    "BezierCurve",
    "Disc",
    "FeedbackLinearization",
    "FieldError",
    "InvalidProblem",
    "Limits",
    "MonomialCurve",
    "Plan",
    "PlannerOptions",
    "Pose",
    "Problem",
    "Rollout",
    "RolloutRequest",
    "Weights",
    "__version__",
    "curve_from_dict",
    "plan",
    "rollout",
]
