"""Rig refinement on the recording being estimated (estimator.calibration.refine)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from estimator.calibration import refine
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.model import geometry
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.solver import EstimateOptions, EstimateResult
from tests.helpers import two_rows_of_four

pytestmark = pytest.mark.accuracy

GLOVE = SimulationOptions(noise_ut=0.5, earth_field_ut=48.0, caliper_error_mm=3.0,
                          sensor_error_mm=0.5, magnet_offset_mm=3.0, remanence_scale=0.96, seed=1)


def test_refinement_on_the_recording_lowers_the_error(example_rig: Rig) -> None:
    """Four magnets, eight sensors, caliper rigs: the gesture leaves the bone splits open, the
    session's curled fingers and fist pin them down. On a 14 s session a single glove comes
    out up to 1° better or worse at small changes to the search (which re-seed is taken
    where), so the mean over nine gloves is judged: three cannot tell (with re-seed starts
    given up after 20 iterations seeds 1–3 read 2.41° → 2.26° while the nine read
    2.47° → 2.45°). With today's 10 iterations the nine go 2.47° → 2.36° (see
    docs/notes/2026-12-22-estimator-choices.md, "Wrong basins"). bench/pipeline.py 4/8-still
    (35 s sessions) gains 2.8° → 2.2°."""
    rig = two_rows_of_four(example_rig)
    errors: dict[bool, list[float]] = {False: [], True: []}
    for seed in range(1, 10):
        glove = replace(GLOVE, seed=seed)
        gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), glove)
        fit = calibrate_fit(gesture.measured_rig, gesture.recording, None)
        assert fit.sensor_background == "rest"
        test = simulate(rig, make_motion("session", 50.0, 14.0), glove)
        for on in (False, True):
            result = estimate_recording(gesture.measured_rig, test.recording, EstimateOptions(),
                                        fit=fit, background="static", refine=on)
            assert ("refined" in result.refined) if on else result.refined == ""
            assert result.estimated_fraction == 1.0
            errors[on].append(float(np.nanmean(np.abs(result.poses().angles
                                                      - test.truth.angles)[:, :, [0, 1, 3]])))
    assert np.mean(errors[True]) < 0.97 * np.mean(errors[False]), errors


def test_refinement_applies_only_where_the_recording_can_carry_it(example_rig: Rig) -> None:
    rig = two_rows_of_four(example_rig)
    fit = FitCalibration(1.0, np.zeros(3), {}, {}, None, {}, sensor_background="rest")
    assert refine.applies(geometry(rig), fit)
    assert not refine.applies(geometry(rig), None)
    assert not refine.applies(geometry(rig), replace(fit, method="thesis"))
    assert not refine.applies(geometry(example_rig), fit)  # 4 magnets, 4 sensors
    assert not refine.applies(geometry(rig, ["index"]), replace(fit, sensor_background="uniform"))


def test_too_few_estimated_frames_keep_the_first_estimate(example_rig: Rig) -> None:
    geom = geometry(two_rows_of_four(example_rig))
    n = 200
    t = np.arange(n) / 50.0
    states = np.full((n, geom.n_fingers, 3), np.nan)
    states[:refine.MIN_FRAMES - 1] = 0.0  # one frame short of enough
    first = EstimateResult(t, list(geom.fingers), states, np.zeros(n, dtype=np.int8),
                           np.zeros(n), np.zeros(n, dtype=bool))
    reported: list[int] = []
    done = refine.refine_rig(geom, t, np.zeros((n, 3 * geom.n_sensors)),
                             np.ones((n, 3 * geom.n_sensors), dtype=bool), first,
                             EstimateOptions(), reported.append)
    assert done.result is first and done.message == ""
    assert sum(reported) == refine.ROUNDS * n  # the progress bar still reaches its end
