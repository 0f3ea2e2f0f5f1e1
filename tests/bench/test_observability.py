"""bench/observability.py: the neighbour that mimics a finger's flex."""

from __future__ import annotations

import numpy as np

from bench.common import FOUR, rig_with
from bench.observability import bent, mimic
from estimator.model import compiled_model, geometry


def test_a_neighbours_own_flex_is_found_as_its_exact_mimic() -> None:
    """Readings made by the middle finger bending alone are reproduced, to the µT's
    thousandth, by the middle finger at the same angles, and not by another finger."""
    model = compiled_model(geometry(rig_with(4, FOUR)))
    target = model.predict(bent(1, 4, 40.0, 30.0)[None])[0]
    norm, finger, angles = mimic(model, 0, target)
    assert finger == 1
    assert norm < 1e-3
    np.testing.assert_allclose(np.degrees(angles), [40.0, 30.0], atol=0.1)


def test_a_lone_flex_is_not_mimicked_exactly_by_a_neighbour_on_the_bench_bracket() -> None:
    """On four sensors under the knuckles, the ring finger's 46°/30° flex moves the readings
    by far more than the noise, and the best lone neighbour leaves more than the noise over
    the twelve readings (0.5 µT × √12): what the estimator relies on to tell them apart."""
    model = compiled_model(geometry(rig_with(4, FOUR)))
    open_hand = model.predict(np.zeros((1, 12)))[0]
    target = model.predict(bent(2, 4, 46.0, 30.0)[None])[0]
    norm, finger, _ = mimic(model, 2, target)
    floor = 0.5 * np.sqrt(12)
    assert finger != 2
    assert np.linalg.norm(target - open_hand) > 10 * floor
    assert norm > floor
