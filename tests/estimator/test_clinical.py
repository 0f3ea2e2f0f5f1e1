"""Issue 14's clinical range-of-motion session (spread, hyperextension, a flexion while
abducted, a fist) on the bench's four-finger, eight-sensor glove (bench/pipeline.py's
4/8-clinical, a seed not used to choose the priors): the whole pipeline — iron from a
figure-eight, the fit from a gesture and a tendon glide, the offline estimate and the live
estimator — against the simulator's truth and issue 14's targets."""

from __future__ import annotations

import numpy as np
import pytest

from bench.live import Case, live, simulated
from bench.pipeline import PHASE_TARGETS
from estimator.pipeline import estimate_recording
from estimator.simulate.motions import clinical_phase
from estimator.solver import EstimateOptions

pytestmark = pytest.mark.accuracy


@pytest.fixture(scope="module")
def case() -> Case:
    glove = simulated("4/8-clinical", 3, 30.0)  # the clinical session's own length
    assert glove.fit is not None and glove.fit.live is not None  # fitted with the glide
    return glove


def test_the_clinical_session_meets_its_targets(case: Case) -> None:
    angles = estimate_recording(case.rig, case.test, EstimateOptions(), iron=case.iron,
                                fit=case.fit).poses().angles
    error = np.abs(angles - case.truth)[:, :, [0, 1, 3]]  # MCP, PIP, ab/adduction
    assert np.mean(np.isfinite(error[:, :, 0])) >= 0.99
    assert np.nanmean(error) <= 2.5
    phase = np.array(clinical_phase(case.test.t))
    for name, target in PHASE_TARGETS.items():
        assert np.nanmean(error[phase == name]) <= target, name
    # the MCPs past −20° (the index, middle, ring to −26°, the little finger alone to −45°)
    # read as hyperextension, not pinned at straight as the thesis' bounds would have them;
    # the ring, weakly seen here, reads about −11° for −26°
    for k in range(case.truth.shape[1]):
        deep = case.truth[:, k, 0] < -20.0
        assert deep.sum() > 50
        assert np.mean(angles[deep, k, 0]) < -10.0
    deep_error = [np.mean(np.abs(angles[:, k, 0] - case.truth[:, k, 0])[case.truth[:, k, 0] < -20.0])
                  for k in range(case.truth.shape[1])]
    assert np.mean(deep_error) < 8.0


def test_the_live_estimator_on_the_clinical_session(case: Case) -> None:
    assert np.nanmean(live(case).error) <= 3.5
