"""The front end the offline and live paths share (estimator.frontend): the same solver input
from either, one background mode without a fit, one rule for the noise level."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from estimator.calibration.gesture import FitCalibration
from estimator.errors import InputError
from estimator.frontend import front_end, known_noise
from estimator.model import geometry
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.solver import EstimateOptions
from estimator.streaming import StreamingEstimator


def world_fit(rig: Rig, world: np.ndarray) -> FitCalibration:
    """A fit with the world field and a rest background per sensor, noise σ 0.5 µT."""
    sensors = geometry(rig).sensor_ids
    return FitCalibration(1.0, world, {s: world + i for i, s in enumerate(sensors)}, {}, world,
                          {"noise_uT": 0.5})


@pytest.mark.parametrize("background", ["imu", "static"])
def test_a_frame_at_a_time_gets_what_the_recording_gets(example_rig: Rig, background: str
                                                         ) -> None:
    sim = simulate(example_rig, make_motion("figure8", 50.0, 2.0), SimulationOptions(
        earth_field_ut=48, orientation="figure8", imu=True, seed=1))
    rec, q = sim.recording, sim.recording.quaternions
    assert q is not None
    fit = world_fit(example_rig, sim.earth_field_world_ut)
    options = EstimateOptions()
    offline = front_end(example_rig, options, fit=fit, background=background,
                        quaternions=True, live=False)
    live = front_end(example_rig, options, fit=fit, background=background,
                     quaternions=True, live=True)
    assert offline.background == live.background == background
    whole = offline.recording(rec)
    for f in range(0, rec.n_frames, 7):
        frame = live.readings(rec.raw[f][None], q[f][None])
        np.testing.assert_allclose(frame.solver_y[0], whole.solver_y[f], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(frame.kinds[0], whole.kinds[f])


def test_without_a_fit_both_paths_remove_nothing_and_say_none(example_rig: Rig) -> None:
    sim = simulate(example_rig, make_motion("individual", 50.0, 2.0), SimulationOptions(seed=0))
    offline = estimate_recording(example_rig, sim.recording, EstimateOptions(), refine=False)
    live = StreamingEstimator(example_rig, sim.recording.sensor_ids)
    assert offline.background == live.background == "none"  # 4/4: not overdetermined
    for path in (False, True):
        for mode in ("static", "auto"):
            front = front_end(example_rig, EstimateOptions(), background=mode,
                              quaternions=False, live=path)
            assert front.background == "none" and front.background_of(3) is None
    with pytest.raises(InputError, match="unknown background mode 'none'"):
        front_end(example_rig, EstimateOptions(), background="none", quaternions=False,
                  live=False)


def test_the_recording_s_own_noise_comes_before_the_fit_s(example_rig: Rig) -> None:
    fit = world_fit(example_rig, np.array([20.0, 0.0, 40.0]))
    assert known_noise(EstimateOptions(), fit, live=False) == (None, "estimated from the readings")
    assert known_noise(EstimateOptions(), fit, live=True) == (0.5, "fit")
    assert known_noise(EstimateOptions(noise_ut=0.7), fit, live=True) == (0.7, "options")
    assert known_noise(EstimateOptions(noise_ut=0.7), fit, live=False) == (0.7, "options")
    unknown = replace(fit, extra={})
    assert known_noise(EstimateOptions(), unknown, live=True) == (None, "provisional")


def test_a_fit_without_a_sensor_s_background_is_an_input_error(example_rig: Rig) -> None:
    fit = world_fit(example_rig, np.array([20.0, 0.0, 40.0]))
    missing = replace(fit, sensor_background_ut=dict(list(fit.sensor_background_ut.items())[1:]))
    for path in (False, True):
        with pytest.raises(InputError, match="no background for sensor"):
            front_end(example_rig, EstimateOptions(), fit=missing, background="static",
                      quaternions=False, live=path)
