"""Fixtures shared by the estimator's tests."""

from __future__ import annotations

import pytest

from bench.pipeline import Takes, make_takes, scenario
from estimator.rig import Rig
from tests.helpers import Glove, four_finger_glove


@pytest.fixture(scope="session")
def four_fingers(example_rig: Rig) -> Glove:
    """tests.helpers.four_finger_glove, built once (a gesture, a glide and a fit)."""
    return four_finger_glove(example_rig)


@pytest.fixture(scope="session")
def four_on_four() -> Takes:
    """bench/pipeline.py's 4/4-still seed 0 with a 30 s test and a tendon glide, built once:
    its worst glove with the gesture alone (one finger's flexion read on its neighbours)."""
    return make_takes(scenario("4/4-still"), 0, 30.0, glide=True)
