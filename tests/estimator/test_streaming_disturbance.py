"""Steel near a simulated glove (estimator.simulate.steel): the streaming estimator flags its
frames `disturbed` within 0.5 s and finds the hand again after it goes; the offline estimate
marks the same stretch DISTURBED and does not blame the calibration for it."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest
from numpy.typing import NDArray

from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.calibration.iron import IronCalibration
from estimator.calibration.iron_fit import iron_from_figure8
from estimator.disturbance import SMOOTHER_REACH_S
from estimator.io.recording import Recording
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import Simulation, SimulationOptions, make_motion, simulate
from estimator.simulate.simulator import draw_glove
from estimator.simulate.steel import steel_field, with_steel
from estimator.solver import EstimateOptions, FrameStatus
from estimator.streaming import StreamingEstimator

FloatArray = NDArray[np.float64]
#: issue 3's glove (the server's simulated glove's imperfections)
GLOVE = SimulationOptions(noise_ut=0.5, quantisation_ut=0.16, hard_iron_ut=40.0, soft_iron=0.03,
                          earth_field_ut=48.0, caliper_error_mm=3.0, sensor_error_mm=0.5,
                          magnet_offset_mm=3.0, remanence_scale=0.96, seed=3)
STEEL = (4.0, 8.0)  # s: brought near, taken away


@dataclass(frozen=True)
class Glove:
    rig: Rig  # as a caliper measures it
    iron: IronCalibration
    fit: FitCalibration
    test: Simulation


@pytest.fixture(scope="module")
def glove(example_rig: Rig) -> Glove:
    """One finger on four sensors, calibrated from a figure-eight and a fitting gesture; a
    12 s test of random flexion with the hand still."""
    rig = replace(example_rig, magnets_on=("index",))
    measured = draw_glove(rig, GLOVE).measured_rig
    figure8 = simulate(rig, make_motion("figure8", 50.0, 20.0),
                       replace(GLOVE, orientation="figure8")).recording
    iron, _ = iron_from_figure8(figure8, measured)
    fit = calibrate_fit(measured, simulate(rig, make_motion("gesture", 50.0, 14.0),
                                           GLOVE).recording, iron)
    return Glove(measured, iron, fit, simulate(rig, make_motion("random", 50.0, 12.0), GLOVE))


def steel_recording(rec: Recording, size_ut: float) -> Recording:
    return replace(rec, raw=with_steel(rec.raw, rec.t, *STEEL, size_ut, seed=1))


def live_statuses(glove: Glove, rec: Recording) -> tuple[list[str], FloatArray]:
    est = StreamingEstimator(glove.rig, rec.sensor_ids, iron=glove.iron, fit=glove.fit)
    poses = [est.feed(float(t), raw) for t, raw in zip(rec.t, rec.raw, strict=True)]
    return [p.status for p in poses], np.array([p.residual_ut for p in poses])


def test_steel_field_is_zero_without_steel_and_differs_per_sensor() -> None:
    assert not steel_field(4, 0.0).any()
    field = steel_field(4, 100.0, seed=1)
    np.testing.assert_allclose(np.linalg.norm(field, axis=1), [100.0, 76.7, 53.3, 30.0],
                               atol=0.1)


@pytest.mark.parametrize("size_ut", [20.0, 100.0])
def test_the_streaming_estimator_flags_steel_and_recovers(glove: Glove, size_ut: float) -> None:
    rec = glove.test.recording
    normal, normal_residual = live_statuses(glove, rec)
    assert "disturbed" not in normal
    status, residual = live_statuses(glove, steel_recording(rec, size_ut))
    disturbed = np.array([s == "disturbed" for s in status])
    t = rec.t
    first = t[np.argmax(disturbed)]
    assert STEEL[0] <= first <= STEEL[0] + 0.5  # detected within 0.5 s of session time
    assert disturbed[(t >= first) & (t < STEEL[1])].all()
    assert not disturbed[t < STEEL[0]].any()
    after = np.flatnonzero((t >= STEEL[1]) & ~disturbed)
    assert after.size and t[after[0]] <= STEEL[1] + 0.5  # its end soon after it goes
    assert not disturbed[t >= STEEL[1] + 0.5].any()
    # the filter found the hand again: it fits as well as without the steel
    late = t >= STEEL[1] + 1.0
    assert np.nanmedian(residual[late]) < 1.5 * np.nanmedian(normal_residual[late])


def test_the_offline_estimate_marks_the_same_stretch_and_blames_no_calibration(
        glove: Glove) -> None:
    rec = steel_recording(glove.test.recording, 100.0)
    result = estimate_recording(glove.rig, rec, EstimateOptions(), iron=glove.iron,
                                fit=glove.fit, refine=False)
    disturbed = result.status == FrameStatus.DISTURBED
    t = rec.t
    near = (t >= STEEL[0]) & (t < STEEL[1])
    assert disturbed[near].all()  # from its first frame: the onset the detector waited for
    # and the smoother's reach around it (estimator.disturbance.SMOOTHER_REACH_S)
    assert disturbed[(t >= STEEL[0] - SMOOTHER_REACH_S + 0.02) & (t < STEEL[0])].all()
    reach = SMOOTHER_REACH_S + 0.02
    assert not disturbed[(t < STEEL[0] - reach) | (t >= STEEL[1] + reach + 0.5)].any()
    # 100 µT of steel is 58× the noise: without leaving its frames out of the misfit
    # judgement a third of the recording would blame the calibration
    assert np.nanmedian(result.residual_ut[near]) > 10 * 0.5
    assert result.misfit_culprit == ""
    assert not np.any(result.status == FrameStatus.MISFIT)
