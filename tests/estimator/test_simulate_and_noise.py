"""The simulator's physics pieces, iron application and the noise estimate."""

from __future__ import annotations

import numpy as np

from estimator.calibration.iron import apply_iron
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.solver.noise import NOISE_FLOOR_UT, estimate_noise


def test_true_iron_calibration_recovers_the_earth_field(example_rig: Rig) -> None:
    motion = make_motion("figure8", 50.0, 10.0)
    sim = simulate(example_rig, motion, SimulationOptions(
        hard_iron_ut=40, soft_iron=0.03, earth_field_ut=48, orientation="figure8", imu=True))
    raw = sim.recording.raw
    calibrated, ok, _ = apply_iron(raw, np.isfinite(raw), sim.recording.sensor_ids, sim.iron)
    assert ok.all()
    np.testing.assert_allclose(np.linalg.norm(calibrated, axis=-1), 48.0, rtol=1e-9)
    # with the IMU quaternion the world field is the same vector in every frame
    q = sim.recording.quaternions
    assert q is not None
    from scipy.spatial.transform import Rotation
    world = Rotation.from_quat(q[:, [1, 2, 3, 0]]).apply(calibrated[:, 0])
    np.testing.assert_allclose(world, np.tile(sim.earth_field_world_ut, (len(world), 1)), atol=1e-8)


def test_noise_estimate_recovers_sigma(example_rig: Rig) -> None:
    motion = make_motion("thesis", 50.0, 30.0)
    for sigma in (0.2, 0.5, 2.0):
        sim = simulate(example_rig, motion, SimulationOptions(noise_ut=sigma, seed=1))
        y = sim.recording.raw.reshape(len(motion.t), -1)
        assert abs(estimate_noise(y, np.isfinite(y)) / sigma - 1.0) < 0.1
    clean = simulate(example_rig, motion, SimulationOptions()).recording.raw.reshape(len(motion.t), -1)
    assert estimate_noise(clean, np.isfinite(clean)) < 0.01
    assert estimate_noise(clean[:3], np.isfinite(clean[:3])) == NOISE_FLOOR_UT


def test_saturation_and_quantisation(example_rig: Rig) -> None:
    sim = simulate(example_rig, make_motion("fist", 50.0, 4.0),
                   SimulationOptions(quantisation_ut=0.16, noise_ut=0.1))
    raw = sim.recording.raw
    assert np.nanmax(np.abs(raw)) <= 1200
    steps = raw / 0.16
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
