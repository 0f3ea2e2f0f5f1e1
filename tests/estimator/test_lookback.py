"""The live look-back (estimator.solver.lookback): a wrong branch the causal filter took is
left within a window, at a bounded cost, and a glove the model fits is not disturbed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from estimator.io.recording import Recording
from estimator.rig import Rig
from estimator.simulate import Simulation, SimulationOptions, make_motion, simulate
from estimator.solver.lookback import LookBackSettings
from estimator.streaming import LivePose, StreamingEstimator
from tests.helpers import FOUR, Glove, two_rows_of_four


def feed_all(est: StreamingEstimator, rec: Recording) -> list[LivePose]:
    return [est.feed(float(rec.t[f]), rec.raw[f]) for f in range(rec.n_frames)]


def mean_error(poses: list[LivePose], sim: Simulation) -> float:
    angles = np.array([p.angles_deg for p in poses])
    return float(np.nanmean(np.abs(angles - sim.truth.angles)[:, :, [0, 1, 3]]))


def test_a_wrong_branch_is_left_live(four_fingers: Glove) -> None:
    glove = four_fingers
    rec = glove.test.recording
    alone = StreamingEstimator(glove.rig, rec.sensor_ids, fit=glove.fit, look_back=False)
    assert alone.lookback is None
    looked = StreamingEstimator(glove.rig, rec.sensor_ids, fit=glove.fit)
    poses = feed_all(looked, rec)
    lookback = looked.lookback
    assert lookback is not None and lookback.taken >= 1
    # seen: 5.68° with the filter alone, 4.88° with the look-back
    assert mean_error(poses, glove.test) < 0.92 * mean_error(feed_all(alone, rec), glove.test)
    # at most one look per window of frames, and a branch taken is reported as re-seeded
    window = round(LookBackSettings().window_s / 0.02)
    assert lookback.looks <= rec.n_frames // window + 1
    assert sum(p.reseeded for p in poses) >= lookback.taken
    assert all(p.status != "failed" for p in poses)


@pytest.mark.parametrize(("seed", "seconds"), [(1, 6.0), (2, 8.0)])
def test_with_the_exact_rig_it_does_no_harm(example_rig: Rig, seed: int, seconds: float) -> None:
    """The exact rig and no imperfection but noise: where the filter lags a fast motion a
    window fits worse than the noise and is looked at; a branch is taken only where it brings
    the poses nearer the truth (seen: seed 1, 1.79° → 1.24°, two taken), and where none is
    taken (seed 2) the poses are the filter's alone, to the bit."""
    rig = replace(two_rows_of_four(example_rig), magnets_on=FOUR)
    sim = simulate(rig, make_motion("individual", 50.0, seconds),
                   SimulationOptions(noise_ut=0.5, seed=seed))
    rec = sim.recording
    looked = StreamingEstimator(rig, rec.sensor_ids, noise_ut=0.5)
    poses = feed_all(looked, rec)
    alone = feed_all(StreamingEstimator(rig, rec.sensor_ids, noise_ut=0.5, look_back=False), rec)
    assert looked.lookback is not None and looked.lookback.looks > 0
    assert mean_error(poses, sim) <= mean_error(alone, sim) + 0.02
    assert mean_error(poses, sim) < 1.5
    if looked.lookback.taken == 0:
        np.testing.assert_array_equal([p.angles_deg for p in poses],
                                      [p.angles_deg for p in alone])
    else:
        assert mean_error(poses, sim) < 0.9 * mean_error(alone, sim)
