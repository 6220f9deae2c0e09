"""The solver process's JSON encoding: the same numbers as the standard library, strict."""

from __future__ import annotations

import json
import math

import pytest

from api.worker import encode
from planner import Problem, plan


def test_a_plan_encodes_to_the_same_numbers_as_the_standard_library():
    body = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0, "theta": 0},
                "goal": {"x": 5, "y": 5, "theta": 0},
                "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
            }
        )
    ).to_dict()
    # Shortest round-trip floats: every number parses back to the very same double.
    assert json.loads(encode(body)) == json.loads(json.dumps(body)) == body


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_number_is_refused(bad):
    with pytest.raises(ValueError, match="not JSON compliant"):
        encode({"cost": {"total": bad}, "status": "optimal"})


def test_strings_that_spell_nan_are_fine():
    assert json.loads(encode({"note": "NaN and Infinity are words here"})) == {
        "note": "NaN and Infinity are words here"
    }
