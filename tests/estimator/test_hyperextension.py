"""Hyperextension (negative flexion) within the widened bounds, held in check by the one-sided
prior below straight, and a wide spread under the yielding ab/adduction prior: truth from the
simulator (checked against magpylib elsewhere). The
glove is fitted from a noise-free-rig gesture (uncalibrated, and with an estimated field, the
estimator keeps the thesis' bounds); the takes have no earth field, so the static background
is the right one."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.errors import InputError
from estimator.kinematics import EXTENSION_SD, THESIS_LOWER
from estimator.model import compiled_model, geometry
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import Motion, SimulationOptions, make_motion, simulate
from estimator.simulate.motions import spread
from estimator.solver import EstimateOptions
from tests.helpers import two_rows_of_four

NOISY = SimulationOptions(noise_ut=0.5, seed=3)


@pytest.fixture(scope="module")
def fitted(example_rig: Rig) -> tuple[Rig, FitCalibration]:
    """Eight sensors, four fingers, fitted from a fitting gesture of the same glove."""
    rig = two_rows_of_four(example_rig)
    gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), NOISY)
    return rig, calibrate_fit(rig, gesture.recording, None)


def test_the_prior_is_one_sided(example_rig: Rig) -> None:
    geom = geometry(example_rig, ["index"])
    plain = compiled_model(replace(geom, extension_sd=None))
    held = compiled_model(geom)
    ones = np.ones(12, dtype=np.uint8)
    flexed = np.radians([20.0, 30.0, 5.0])
    y = plain.predict(flexed[None, :])[0]
    x_plain, _, _ = plain.solve_frame(y, ones, np.zeros(3))
    x_held, _, _ = held.solve_frame(y, ones, np.zeros(3))
    np.testing.assert_allclose(x_held, x_plain, atol=1e-9)  # no pull above straight
    extended = np.radians([-20.0, -6.0, 0.0])
    y = plain.predict(extended[None, :])[0]
    start = 0.8 * extended  # a single frame past straight has a flexed twin: start nearby
    x_plain, _, _ = plain.solve_frame(y, ones, start, noise_ut=0.5)
    x_held, _, _ = held.solve_frame(y, ones, start, noise_ut=0.5)
    np.testing.assert_allclose(x_plain, extended, atol=1e-5)
    # pulled towards straight, but the readings win, even from one frame of one finger on four
    # sensors at 0.5 µT noise (the weakly seen PIP the most)
    pull = np.degrees(x_held[:2] - extended[:2])
    assert np.all(pull > 1e-4)
    assert pull[0] < 1.0 and pull[1] < 4.0


@pytest.mark.accuracy
def test_hyperextended_fingers_are_measured(fitted: tuple[Rig, FitCalibration]) -> None:
    """All MCPs to −30° (PIPs −8°), then the little finger alone to −45°: with the thesis'
    bounds (0…90°, 0…110°) every such frame reads 27–29° off (issue 14)."""
    rig, fit = fitted
    sim = simulate(rig, make_motion("hyperextension", 50.0, 8.0), NOISY)
    result = estimate_recording(rig, sim.recording, EstimateOptions(), fit=fit,
                                background="static")
    angles, truth = result.poses().angles, sim.truth.angles
    err = np.abs(angles - truth)[:, :, [0, 1, 3]]
    # the middle fingers read part of their extension (−18° for −30°); under a 15° Gaussian
    # ab/adduction prior they trade it for ±20–25° of ab/adduction (3.2° mean; 1.8° under the
    # neighbours' prior)
    assert np.nanmean(err) < 2.5
    assert np.all(np.nanmin(angles[:, :, 0], axis=0) < -10.0)
    little = rig.magnets_on.index("pinky")
    deepest = int(np.argmin(truth[:, little, 0]))
    assert truth[deepest, little, 0] < -44.0
    assert abs(angles[deepest, little, 0] - truth[deepest, little, 0]) < 5.0  # 3.9° here


@pytest.mark.accuracy
def test_resting_fingers_are_held_straight(fitted: tuple[Rig, FitCalibration]) -> None:
    """The open hand with noise: the prior keeps the fingers from wandering past straight,
    which the readings near the open hand can hardly tell from straight."""
    rig, fit = fitted
    sim = simulate(rig, make_motion("still", 50.0, 6.0), NOISY)
    held = estimate_recording(rig, sim.recording, EstimateOptions(), fit=fit,
                              background="static").poses().angles
    assert np.percentile(held[:, :, :2], 1) > -3.0
    assert np.mean(np.abs(held[:, :, [0, 1, 3]])) < 1.0


def test_the_thesis_method_keeps_the_thesis_bounds(example_rig: Rig) -> None:
    t = np.arange(20) / 50.0
    states = np.zeros((t.size, 4, 3))
    states[:, 0, 0] = np.radians(-20.0)
    sim = simulate(example_rig, Motion(t, states), SimulationOptions())
    result = estimate_recording(example_rig, sim.recording, EstimateOptions(method="slsqp"),
                                ["index"])
    assert np.nanmin(result.poses().angles[:, 0, 0]) >= np.degrees(THESIS_LOWER[0]) - 1e-9
    assert EXTENSION_SD[2] == np.inf  # ab/adduction has its own prior, not this one


@pytest.mark.accuracy
def test_a_wide_spread_is_not_pulled_in(fitted: tuple[Rig, FitCalibration]) -> None:
    """Index +22°, middle +4°, ring −14°, little −26° (issue 14's session): the neighbours'
    prior is as tight as a Gaussian σ 4° near 0°, but past 8° it pulls no harder than the
    one-finger 15°, so the outer fingers' wide spread reads true; the Gaussian of the tight σ
    pulls it in. (On this layout the ring's −14° is weakly seen and is pulled in by either
    tight prior: −6.5° here, −11.6° under the 15° Gaussian; see
    docs/notes/2026-12-22-estimator-choices.md.)"""
    rig, fit = fitted
    sim = simulate(rig, spread(50.0, 6.0, (22.0, 4.0, -14.0, -26.0)), NOISY)
    truth = sim.truth.angles[:, :, 3]
    widest = int(np.argmax(np.abs(truth[:, 3])))
    near = slice(widest - 25, widest + 25)
    outer = [rig.magnets_on.index("index"), rig.magnets_on.index("pinky")]

    def spread_error(options: EstimateOptions) -> float:
        angles = estimate_recording(rig, sim.recording, options, fit=fit,
                                    background="static").poses().angles[:, :, 3]
        return float(np.mean(np.abs(angles[near, outer] - truth[near, outer])))

    sd = EstimateOptions().neighbour_abd_deg
    assert sd is not None and sd[0] <= 4.0
    yielding = spread_error(EstimateOptions())
    gaussian = spread_error(EstimateOptions(abd_prior_deg=sd[0], neighbour_abd_deg=None))
    assert yielding < 1.0
    assert gaussian > 2.0 * yielding


@pytest.mark.parametrize("value", [(0.0, 10.0), (3.0, -1.0), (3.0, float("nan")), (3.0,)])
def test_a_bad_neighbour_prior_is_refused(value: tuple[float, ...]) -> None:
    with pytest.raises(InputError, match="neighbour_abd_deg"):
        EstimateOptions(neighbour_abd_deg=value).validate()  # type: ignore[arg-type]
