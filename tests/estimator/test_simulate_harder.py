"""A harder glove than the estimator's model: its own DIP ratio per finger, magnets tilted on
their rings, bracket sensors turned. Checked against magpylib and a hand-built finger chain."""

from __future__ import annotations

from dataclasses import replace

import magpylib
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from estimator.rig import FINGERS, Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.simulate.simulator import draw_glove

HARDER = SimulationOptions(dip_ratio_error=0.12, magnet_tilt_deg=5.0, sensor_rotation_deg=2.0,
                           magnet_offset_mm=3.0, seed=5)


def _direction(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """docs/conventions.md: d = R_z(φ) R_y(Θ) e_x."""
    return np.stack([np.cos(phi) * np.cos(theta), np.sin(phi) * np.cos(theta), -np.sin(theta)], -1)


def test_the_glove_draws_what_was_asked(example_rig: Rig) -> None:
    glove = draw_glove(example_rig, HARDER)
    for name in example_rig.magnets_on:
        tilt = np.degrees(np.arccos(glove.magnet_axis[name][0]))
        assert tilt == pytest.approx(5.0)
        assert abs(glove.dip_ratio[name] - 2.0 / 3.0) <= 0.12
    assert len({round(r, 6) for r in glove.dip_ratio.values()}) > 1  # each finger its own
    for true, nominal, measured in zip(glove.true_rig.sensors, example_rig.sensors,
                                       glove.measured_rig.sensors, strict=True):
        turn = true.rotation_matrix @ nominal.rotation_matrix.T
        assert np.degrees(Rotation.from_matrix(turn).magnitude()) == pytest.approx(2.0)
        assert measured.rotation == nominal.rotation  # the caliper rig keeps the nominal axes


def test_default_glove_is_the_model(example_rig: Rig) -> None:
    glove = draw_glove(example_rig, replace(HARDER, dip_ratio_error=0.0, magnet_tilt_deg=0.0,
                                            sensor_rotation_deg=0.0))
    assert all(r == 2.0 / 3.0 for r in glove.dip_ratio.values())
    assert all(a == (1.0, 0.0, 0.0) for a in glove.magnet_axis.values())
    assert glove.true_rig.sensors == example_rig.sensors


def test_a_harder_glove_reads_what_magpylib_gives(example_rig: Rig) -> None:
    """The readings of one tilted magnet on a finger with its own DIP ratio, at turned
    sensors, against magpylib's cylinder placed by a finger chain built here."""
    rig = replace(example_rig, magnets_on=("middle",),  # no saturation: every reading compared
                  sensors=tuple(replace(s, range_ut=None) for s in example_rig.sensors))
    motion = make_motion("glide", 50.0)
    sim = simulate(rig, motion, HARDER)
    glove = draw_glove(rig, HARDER)
    finger = glove.true_rig.fingers["middle"]
    frames = np.arange(0, motion.t.size, 97)
    x = motion.states[frames, FINGERS.index("middle")]
    truth = np.radians(sim.truth.angles[frames, 0])  # θ_MCP, θ_PIP, θ_DIP, φ
    np.testing.assert_allclose(truth[:, 2], glove.dip_ratio["middle"] * x[:, 1], atol=1e-12)
    theta1, theta2 = truth[:, 0], truth[:, 0] + truth[:, 1]
    theta3, phi = theta2 + truth[:, 2], truth[:, 3]
    bones = finger.bones
    tip = (np.asarray(finger.mcp) + bones[0] * _direction(theta1, phi)
           + bones[1] * _direction(theta2, phi) + bones[2] * _direction(theta3, phi))
    along = _direction(theta3, phi)
    lateral = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], -1)
    dorsal = np.cross(along, lateral)
    o, a = finger.magnet_offset, glove.magnet_axis["middle"]
    centre = tip + o[0] * along + o[1] * lateral + o[2] * dorsal
    axis = rig.magnet.polarity * (a[0] * along + a[1] * lateral + a[2] * dorsal)
    rotations = Rotation.concatenate([Rotation.align_vectors([u], [[0.0, 0.0, 1.0]])[0]
                                      for u in axis])
    m = rig.magnet
    for n, sensor in enumerate(glove.true_rig.sensors):
        obs = np.tile(sensor.position, (len(frames), 1))
        b = magpylib.func.cylinder_field("B", obs, np.tile([m.diameter, m.length], (len(frames), 1)),
                                         np.tile([0.0, 0.0, m.remanence], (len(frames), 1)),
                                         centre, rotations)
        reading = b @ sensor.rotation_matrix * 1e6  # Rᵀ B, row-wise, µT
        np.testing.assert_allclose(sim.recording.raw[frames, n], reading, rtol=1e-8,
                                   atol=1e-6 * np.abs(reading).max())
