"""The live rig (estimator.calibration.live_rig): the fit's rig refined on the tendon glide,
stored in fit.json's "live" object and run by the live estimator."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from estimator.calibration.gesture import FitCalibration, load_fit, save_fit
from estimator.calibration.live_rig import live_fit
from estimator.errors import InputError
from estimator.rig import Rig
from estimator.streaming import StreamingEstimator
from tests.helpers import Glove


def live_error(glove: Glove, fit: FitCalibration) -> float:
    rec = glove.test.recording
    est = StreamingEstimator(glove.rig, rec.sensor_ids, fit=fit)
    angles = np.array([est.feed(float(rec.t[f]), rec.raw[f]).angles_deg
                       for f in range(rec.n_frames)])
    return float(np.nanmean(np.abs(angles - glove.test.truth.angles)[:, :, [0, 1, 3]]))


@pytest.mark.accuracy
def test_the_glide_refines_the_rig_the_live_view_runs_on(four_fingers: Glove) -> None:
    fit = four_fingers.fit
    assert fit.live is not None and fit.for_live() is fit.live
    assert "tendon glide" in fit.live.extra["live_source"]
    # the hand dimensions moved, the offline fit's own are kept
    moved = [np.max(np.abs(np.subtract(fit.live.fingers[n].bones, fit.fingers[n].bones)))
             for n in fit.fingers]
    assert max(moved) > 1e-4
    # against the truth: the live estimator is nearer with the glide-refined rig
    alone = live_error(four_fingers, replace(fit, live=None))
    assert live_error(four_fingers, fit) < 0.95 * alone


def test_the_live_rig_survives_the_fit_file(four_fingers: Glove, tmp_path: Path) -> None:
    path = tmp_path / "fit.json"
    save_fit(path, four_fingers.fit)
    data = json.loads(path.read_text())
    assert set(data["live"]) == {"source", "gain", "sensors", "fingers"}
    rig = four_fingers.rig
    back = load_fit(path, rig.sensor_ids, list(rig.magnets_on))
    live, before = back.live, four_fingers.fit.live
    assert live is not None and before is not None and live.live is None
    assert live.gain == pytest.approx(before.gain, rel=1e-5)
    for sid in rig.sensor_ids:
        np.testing.assert_allclose(live.sensor_background_ut[sid],
                                   before.sensor_background_ut[sid], atol=1e-4)
        np.testing.assert_allclose(live.sensor_positions[sid], before.sensor_positions[sid],
                                   atol=1e-6)
    for name, finger in before.fingers.items():
        np.testing.assert_allclose(live.fingers[name].bones, finger.bones, atol=1e-6)
    assert back.gain == pytest.approx(four_fingers.fit.gain, rel=1e-5)  # the offline fit's own


def test_a_bad_live_object_is_named(four_fingers: Glove, tmp_path: Path) -> None:
    rig = four_fingers.rig
    data = four_fingers.fit.to_dict()
    path = tmp_path / "fit.json"
    for live, says in [("yes", "key 'live' must be an object"),
                       ({**data["live"], "gain": 9.0}, "key 'live': key 'gain'"),
                       ({"gain": 1.0}, "key 'live' must be an object with keys gain")]:
        path.write_text(json.dumps({**data, "live": live}))
        with pytest.raises(InputError, match=says):
            load_fit(path, rig.sensor_ids, list(rig.magnets_on))


def test_one_finger_gets_no_live_rig(four_fingers: Glove, example_rig: Rig) -> None:
    """The recording's refinement needs several magnets; so does the glide's."""
    one = replace(example_rig, magnets_on=("index",))
    fit = replace(four_fingers.fit, live=None)
    assert live_fit(one, fit, four_fingers.test.recording, list(one.sensor_ids[:4]), None) \
        is None
