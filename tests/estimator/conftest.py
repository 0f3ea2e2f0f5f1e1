"""Fixtures shared by the estimator's tests."""

from __future__ import annotations

import pytest

from estimator.rig import Rig
from tests.helpers import Glove, four_finger_glove


@pytest.fixture(scope="session")
def four_fingers(example_rig: Rig) -> Glove:
    """tests.helpers.four_finger_glove, built once (a gesture, a glide and a fit)."""
    return four_finger_glove(example_rig)
