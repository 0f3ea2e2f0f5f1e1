"""Saturation as information (issue 14): an axis clipped at the sensor's range still says the
field there is at least (or at most) the clipped value, and bounds the pose. Checked against
the true field the clipped reading hid, and against the same estimate with the clipped axes
dropped, on simulated fists (truth from the simulator, checked against magpylib elsewhere)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from estimator.calibration.iron import IronCalibration, SensorIron, apply_iron
from estimator.frontend import clipped_raw, measurements, usable_raw
from estimator.model import Geometry, compiled_model, geometry
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import Simulation, SimulationOptions, make_motion, simulate
from estimator.solver import EstimateOptions, EstimateResult, estimate_sequence
from estimator.solver.rows import AT_LEAST, AT_MOST, READING, UNUSED, readings_only, residuals
from estimator.streaming import StreamingEstimator
from tests.helpers import two_rows_of_four

RANGE_UT = 300.0  # low enough that a fist drives the nearest sensors past it


def test_a_clipped_row_costs_only_while_the_prediction_falls_short() -> None:
    y = np.array([5.0, 5.0, 5.0, -5.0, -5.0, 9.0])
    predicted = np.array([3.0, 7.0, 3.0, -7.0, -3.0, 1.0])
    kinds = np.array([READING, AT_LEAST, AT_LEAST, AT_MOST, AT_MOST, UNUSED], dtype=np.uint8)
    np.testing.assert_array_equal(residuals(y, predicted, kinds), [2.0, 0.0, 2.0, 0.0, -2.0, 0.0])


def test_the_bound_holds_through_the_soft_iron() -> None:
    """x clipped at +range: calibrated x mixes it in positively (at least), calibrated y
    negatively (at most), calibrated z not at all (still a reading); the true field the
    unclipped reading would have given lies on the bound's side."""
    inv = np.array([[1.02, 0.0, 0.0], [-0.03, 0.98, 0.0], [0.0, 0.0, 1.01]])
    cal = IronCalibration("ellipsoid", 48.0, {"s0": SensorIron(np.array([20.0, -10.0, 5.0]), inv)},
                          {})
    limits = np.array([RANGE_UT])
    truth = np.array([[[420.0, 60.0, -80.0]]])  # (F, N, 3) raw, before the sensor clips it
    raw = np.clip(truth, -RANGE_UT, RANGE_UT)
    usable, clipped = usable_raw(raw, limits), clipped_raw(raw, limits)
    np.testing.assert_array_equal(clipped[0, 0], [1, 0, 0])
    bound, ok, direction = apply_iron(raw, usable, ["s0"], cal, clipped)
    np.testing.assert_array_equal(ok[0, 0], [False, False, True])
    np.testing.assert_array_equal(direction[0, 0], [1, -1, 0])
    true_field = (truth[0, 0] - cal.sensors["s0"].offset_ut) @ inv.T
    assert true_field[0] > bound[0, 0, 0] and true_field[1] < bound[0, 0, 1]
    np.testing.assert_allclose(bound[0, 0, 2], true_field[2])


@dataclass(frozen=True)
class Fist:
    """A simulated fist with its measurements: readings with the clipped axes as bounds (y,
    kinds), the readings alone (plain), and the frames where some axis clipped."""

    rig: Rig
    sim: Simulation
    geom: Geometry
    y: np.ndarray
    kinds: np.ndarray
    plain: np.ndarray
    clipped: np.ndarray

    def estimate(self, y: np.ndarray, kinds: np.ndarray,
                 options: EstimateOptions) -> EstimateResult:
        return estimate_sequence(compiled_model(self.geom), list(self.geom.fingers),
                                 self.sim.recording.t, y, kinds, options)

    def error(self, angles: np.ndarray) -> float:
        """Mean error (°) over MCP, PIP, ab/ad on the clipped frames of angles (F, K, 4)."""
        err = np.abs(angles[:, :, [0, 1, 3]] - self.sim.truth.angles[:, :, [0, 1, 3]])
        return float(np.nanmean(err[self.clipped]))


@pytest.fixture(scope="module")
def fist(example_rig: Rig) -> Fist:
    rig = two_rows_of_four(example_rig)
    rig = replace(rig, sensors=tuple(replace(s, range_ut=RANGE_UT) for s in rig.sensors))
    sim = simulate(rig, make_motion("fist", 50.0, 6.0), SimulationOptions(noise_ut=0.5, seed=1))
    geom = geometry(rig)
    meas = measurements(rig, sim.recording, geom)
    y, kinds = meas.for_solver()
    return Fist(rig, sim, geom, y, kinds, meas.y.reshape(len(y), -1),
                np.any(kinds > READING, axis=1))


def test_clipped_axes_bound_a_fist(fist: Fist) -> None:
    """Eight sensors at a 300 µT range, four fingers in a fist: about a quarter of the frames
    clip. With the clipped axes as bounds the clipped frames are estimated clearly better than
    with them dropped, and the estimated poses respect the bounds."""
    assert 0.1 < np.mean(fist.clipped) < 0.5
    options = EstimateOptions(noise_ut=0.5)
    bounded_run = fist.estimate(fist.y, fist.kinds, options)
    bounded = fist.error(bounded_run.poses().angles)
    dropped = fist.error(fist.estimate(fist.plain, readings_only(fist.kinds), options)
                         .poses().angles)
    assert bounded < 0.7 * dropped
    states = np.ascontiguousarray(bounded_run.states.reshape(len(fist.y), -1))
    short = residuals(fist.y, compiled_model(fist.geom).predict(states), fist.kinds)
    assert np.percentile(np.abs(short[fist.kinds > READING]), 90) < 5.0  # µT: met, near enough

    # the pipeline passes the bounds to the solver: the same error as the bounded run
    whole = estimate_recording(fist.rig, fist.sim.recording, options, background="static")
    assert fist.error(whole.poses().angles) < 0.8 * dropped


def test_the_live_estimator_uses_the_bounds(fist: Fist) -> None:
    """Frame by frame, the same fist: the clipped frames beat the causal filter with the
    clipped axes dropped (both without the look-back, which is not what is compared here)."""
    options = EstimateOptions(noise_ut=0.5, prior="filter")
    dropped = fist.error(fist.estimate(fist.plain, readings_only(fist.kinds), options)
                         .poses().angles)
    live = StreamingEstimator(fist.rig, fist.sim.recording.sensor_ids, options=options,
                              look_back=False)
    rec = fist.sim.recording
    angles = np.array([live.feed(float(rec.t[f]), rec.raw[f]).angles_deg
                       for f in range(rec.n_frames)])
    assert fist.error(angles) < 0.85 * dropped
