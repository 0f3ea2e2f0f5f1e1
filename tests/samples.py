"""Self-made counterparts of ../shared/data's sample folders, written at test time.

A fresh clone has no ../shared, so every test on a shared sample also runs on a folder of the
same files (docs/formats.md) that the tests make here: `make_ideal4` like sample-ideal4 (four
magnets, four sensors, the exact default rig, no noise), its readings computed by magpylib so
that they come from another implementation of the physics, as the shared sample's do;
`make_real1` like sample-real1 (the index magnet, four sensors, a simulated glove with noise,
iron, the earth's field, a caliper rig, an off-axis magnet of lower remanence; a figure-eight,
a fitting gesture, a tendon glide and a test recording).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import magpylib
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from estimator.io import write_poses, write_recording
from estimator.io.poses import Poses
from estimator.io.recording import Recording
from estimator.rig import FINGERS, Rig, default_rig
from estimator.simulate import Motion, SimulationOptions, make_motion, simulate

FloatArray = NDArray[np.float64]
Source = Literal["own", "shared"]
RATE_HZ = 50.0

#: sample-real1's kinds of imperfection (bench/pipeline.py's glove), seeded.
REAL1_GLOVE = SimulationOptions(noise_ut=0.5, quantisation_ut=0.16, hard_iron_ut=40.0,
                                soft_iron=0.03, earth_field_ut=48.0, caliper_error_mm=3.0,
                                sensor_error_mm=0.5, magnet_offset_mm=3.0, remanence_scale=0.96,
                                seed=0)


@dataclass(frozen=True)
class Sample:
    """A sample folder and where it comes from: 'own' (made here) or 'shared' (../shared/data)."""

    folder: Path
    source: Source

    def limit(self, *, own: float, shared: float) -> float:
        """The threshold a test holds this sample to: each measured on its own data."""
        return own if self.source == "own" else shared


def magpylib_readings(rig: Rig, states: ArrayLike) -> FloatArray:
    """Readings (F, N, 3) µT in each sensor's axes of the rig's magnets at states (F, K, 3) rad
    (θ_MCP, θ_PIP, φ_MCP per magnet finger, in magnets_on order), computed with magpylib and
    the kinematics of docs/conventions.md written out afresh: no code of the estimator's physics."""
    x = np.asarray(states, dtype=float)
    fingers = [rig.fingers[f] for f in rig.magnets_on]
    if x.ndim != 3 or x.shape[1:] != (len(fingers), 3):
        raise ValueError(f"states must be (F, {len(fingers)}, 3), not {x.shape}")
    if any(any(f.magnet_offset) for f in fingers):
        raise ValueError("magpylib_readings models magnets at the fingertip (no mounting offset)")
    theta_mcp, theta_pip, phi = x[..., 0], x[..., 1], x[..., 2]
    cumulative = [theta_mcp, theta_mcp + theta_pip, theta_mcp + 5.0 / 3.0 * theta_pip]
    tip = np.array([f.mcp for f in fingers], dtype=float) + 0.0 * x  # (F, K, 3)
    for i, theta in enumerate(cumulative):
        bone = Rotation.from_euler("ZY", np.stack([phi, theta], -1).reshape(-1, 2))
        length = np.array([f.bones[i] for f in fingers])[:, None]
        tip += length * bone.apply([1.0, 0.0, 0.0]).reshape(x.shape)
    # the cylinder's own axis is z: R_z(φ) R_y(Θ3 + 90°) takes it to d3; a magnet tilted on
    # its ring first points z at (1, tan lateral, tan dorsal) of the distal frame (x, y, z)
    axis = Rotation.from_euler("ZY", np.stack([phi, cumulative[2]], -1).reshape(-1, 2))
    tilted = []
    for f in fingers:
        lean = np.array([1.0, np.tan(f.magnet_tilt[0]), np.tan(f.magnet_tilt[1])])
        tilted.append(Rotation.align_vectors([lean], [[0.0, 0.0, 1.0]])[0])
    axis = axis * Rotation.concatenate(tilted * x.shape[0])
    sensors = np.array([s.position for s in rig.sensors], dtype=float)  # (N, 3)
    n_rows, n_sensors = tip.size // 3, len(sensors)
    m = rig.magnet
    field = magpylib.func.cylinder_field(
        "B", np.tile(sensors, (n_rows, 1)), (m.diameter, m.length),
        (0.0, 0.0, m.polarity * m.remanence), np.repeat(tip.reshape(-1, 3), n_sensors, axis=0),
        Rotation.from_quat(np.repeat(axis.as_quat(), n_sensors, axis=0)))
    per_magnet = field.reshape(x.shape[0], len(fingers), n_sensors, 3) * 1e6
    rotations = np.array([s.rotation_matrix for s in rig.sensors])
    readings: FloatArray = np.einsum("nji,fnj->fni", rotations, per_magnet.sum(axis=1))
    return readings


def write_sample(folder: Path, rig: Rig, takes: dict[str, Recording], truth: Poses) -> Path:
    """The sample's files in `folder`: rig.json, NAME.csv per take and truth.csv (of test)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "rig.json").write_text(json.dumps(rig.to_dict(), indent=2) + "\n", encoding="utf-8")
    for name, recording in takes.items():
        write_recording(folder / f"{name}.csv", recording)
    write_poses(folder / "truth.csv", truth)
    return folder


def make_ideal4(folder: Path) -> Path:
    """sample-ideal4's counterpart: the default rig (the true one), each finger in turn then a
    fist (the `session` motion, 35 s as in the sample), readings from magpylib without noise,
    earth or iron."""
    rig = default_rig()
    motion = make_motion("session", RATE_HZ, 35.0)
    sim = simulate(rig, motion, SimulationOptions())
    idx = [FINGERS.index(f) for f in rig.magnets_on]
    readings = magpylib_readings(rig, motion.states[:, idx])
    return write_sample(folder, rig, {"test": replace(sim.recording, raw=readings)}, sim.truth)


def make_real1(folder: Path) -> Path:
    """sample-real1's counterpart: one simulated glove (REAL1_GLOVE) on the index finger, its
    figure-eight (magnets off, all orientations), fitting gesture, tendon glide and a test
    motion (16 s of random motion, then a fist twice) with the hand still; rig.json is the
    caliper rig.

    The true hand is not the example rig: its index MCP sits 4 mm further radial (+y), as a
    real hand is not lined up with the bracket. (In the example rig it is exactly in line with
    s0, where the magnet gives s0 almost no y field, and the thesis' scale factor for that axis
    is noise: 0.3-0.5 for seeds 0-3.)"""
    example = default_rig()
    index = example.fingers["index"]
    mcp = (index.mcp[0], index.mcp[1] + 0.004, index.mcp[2])
    hand = replace(example, fingers={**example.fingers, "index": replace(index, mcp=mcp)},
                   magnets_on=("index",))
    figure8 = simulate(hand, make_motion("figure8", RATE_HZ, 20.0),
                       replace(REAL1_GLOVE, orientation="figure8"))
    gesture = simulate(hand, make_motion("gesture", RATE_HZ, 14.0), REAL1_GLOVE)
    glide = simulate(hand, make_motion("glide", RATE_HZ), REAL1_GLOVE)
    test = simulate(hand, _then(make_motion("random", RATE_HZ, 16.0),
                                make_motion("fist", RATE_HZ, 8.0)), REAL1_GLOVE)
    takes = {"figure8": figure8.recording, "gesture": gesture.recording,
             "glide": glide.recording, "test": test.recording}
    return write_sample(folder, test.measured_rig, takes, test.truth)


def _then(first: Motion, second: Motion) -> Motion:
    """`first` followed by `second`, one frame apart."""
    step = first.t[1] - first.t[0]
    t = np.concatenate([first.t, first.t[-1] + step + second.t])
    return Motion(t, np.concatenate([first.states, second.states]))
