"""Optimal, provably collision-free trajectory planning for unicycle robots.

>>> from planner import Problem, plan
>>> result = plan(Problem.from_dict({"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 5}}))
>>> result.status
'optimal'
"""

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

#: The module of each exported name, imported on first use: ``import planner.schema`` then
#: loads neither numpy nor CasADi, so the service's models and its client can use it.
_EXPORTS = {
    "BezierCurve": "planner.curve",
    "Disc": "planner.problem",
    "FeedbackLinearization": "planner.tracking",
    "FieldError": "planner.errors",
    "InvalidProblem": "planner.errors",
    "Limits": "planner.problem",
    "MonomialCurve": "planner.curve",
    "Plan": "planner.result",
    "PlannerOptions": "planner.problem",
    "Pose": "planner.problem",
    "Problem": "planner.problem",
    "Rollout": "planner.tracking",
    "RolloutRequest": "planner.tracking",
    "Weights": "planner.problem",
    "curve_from_dict": "planner.curve",
    "plan": "planner.planning",
    "rollout": "planner.tracking",
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    value = getattr(import_module(_EXPORTS[name]), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
