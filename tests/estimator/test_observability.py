"""estimator.observability: which lone flexes a layout barely tells from a neighbour's."""

from __future__ import annotations

import numpy as np
import pytest

from bench.common import FOUR, rig_with, toward_wrist
from bench.pipeline import Takes
from estimator.model import compiled_model, geometry
from estimator.observability import MIN_SIGMA, bent, mimic, observability


def test_a_neighbours_own_flex_is_its_exact_mimic() -> None:
    """Readings made by the middle finger bending alone are reproduced, to a thousandth of a
    µT, by the middle finger at the same angles, and by no other finger."""
    model = compiled_model(geometry(rig_with(4, FOUR)))
    target = model.predict(bent(1, 4, 40.0, 30.0)[None])[0]
    norm, finger, angles = mimic(model, 0, target)
    assert finger == 1
    assert norm < 1e-3
    np.testing.assert_allclose(np.degrees(angles), [40.0, 30.0], atol=0.1)


def test_a_bracket_far_from_the_knuckles_is_reported() -> None:
    """Under the knuckles a lone flex moves the twelve readings by over ten times their noise
    and no neighbour reproduces it within MIN_SIGMA; the same bracket 25 mm toward the wrist
    (like sample-real4x8's back row) moves them by a few σ and index, middle and ring are each
    mimicked by a neighbour."""
    rig = rig_with(4, FOUR)
    near = observability(geometry(rig), 0.5)
    assert near.floor_ut == 0.5 * np.sqrt(12)
    assert near.ambiguous() == []
    assert np.all(near.change[:, 1] > 10 * near.floor_ut)
    far = observability(geometry(toward_wrist(rig, 25.0)), 0.5)
    assert [finger for finger, _ in far.ambiguous()] == ["index", "middle", "ring"]
    assert all(neighbour != finger for finger, neighbour in far.ambiguous())
    assert np.all(far.change[:, 1] < 0.5 * near.change[:, 1])
    report = far.to_dict()
    assert report["min_sigma"] == MIN_SIGMA and report["flex_deg"] == [46.0, 30.0]
    assert report["fingers"]["ring"]["neighbour_sigma"] < MIN_SIGMA
    assert report["ambiguous"] == [list(pair) for pair in far.ambiguous()]


@pytest.mark.slow  # the 4/4 fit with its glide takes 20 s
def test_the_fit_reports_what_its_rig_tells_apart(four_on_four: Takes) -> None:
    """fit.json's observability: every finger with its best neighbour, on the fitted rig;
    the bench's bracket under the knuckles leaves nothing ambiguous."""
    fit = four_on_four.glide_fit
    assert fit is not None
    report = fit.to_dict()["observability"]
    assert set(report["fingers"]) == set(FOUR)
    assert report["ambiguous"] == []
    assert all(entry["neighbour"] in FOUR and entry["neighbour"] != finger
               and entry["neighbour_sigma"] >= MIN_SIGMA
               for finger, entry in report["fingers"].items())
