"""The full pipeline calibrate iron → calibrate fit → estimate, and its bad inputs."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from estimator.calibration.gesture import FitCalibration, segment_gesture
from estimator.errors import InputError
from estimator.frontend import fit_background
from estimator.io import read_poses
from estimator.model import geometry
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from tests.estimator.test_cli import run
from tests.samples import Sample


@pytest.mark.accuracy
def test_sample_real1_full_pipeline_within_two_degrees(real1: Sample, tmp_path: Path) -> None:
    folder = real1.folder
    iron, fit, poses = tmp_path / "iron.json", tmp_path / "fit.json", tmp_path / "poses.csv"
    done = run("calibrate", "iron", folder / "figure8.csv", "-o", iron)
    assert done.returncode == 0, done.stderr
    done = run("calibrate", "fit", folder / "gesture.csv", "--rig", folder / "rig.json",
               "--iron", iron, "-o", fit)
    assert done.returncode == 0, done.stderr
    keys = json.loads(fit.read_text())
    assert len(keys["segments"]["bends"]) == 2
    assert 40 < np.linalg.norm(keys["background_H_uT"]) < 55
    done = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "--iron", iron,
               "--fit", fit, "-o", poses)
    assert done.returncode == 0, done.stderr
    estimate, truth = read_poses(poses), read_poses(folder / "truth.csv")
    error = np.abs(estimate.angles - truth.angles)[:, :, [0, 1, 3]]
    assert np.mean(np.isfinite(estimate.angles[:, 0, 0])) >= 0.99
    assert np.nanmean(error) <= real1.limit(own=1.8, shared=2.0)
    # without the fit (no background removed) the same recording is far off
    done = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "--iron", iron,
               "-o", poses)
    far = np.nanmean(np.abs(read_poses(poses).angles - truth.angles)[:, :, [0, 1, 3]])
    assert far > real1.limit(own=7.0, shared=5.0)


def test_imu_rotation_cancels_the_earth_field_under_large_rotations(example_rig: Rig) -> None:
    sim = simulate(example_rig, make_motion("figure8", 50.0, 20.0), SimulationOptions(
        earth_field_ut=48, orientation="figure8", imu=True, seed=2))
    rec = sim.recording
    geom = geometry(example_rig)
    world = sim.earth_field_world_ut
    q0 = rec.quaternions
    assert q0 is not None
    still_h = Rotation.from_quat(q0[0, [1, 2, 3, 0]]).inv().apply(world)
    fit = FitCalibration(1.0, still_h, {s: still_h for s in geom.sensor_ids}, {}, world, {})
    background = fit_background(geom, fit, rec.n_frames, rec.quaternions)
    np.testing.assert_allclose(background, rec.raw, atol=1e-6)  # magnets off: only the earth
    angles = Rotation.from_quat(q0[:, [1, 2, 3, 0]]).magnitude()
    assert np.degrees(angles.max()) > 150  # large rotations indeed
    # the thesis' subtraction of orientations (R_d = R_I − R_h) does not cancel it
    static = fit_background(geom, fit, rec.n_frames)
    assert np.abs(static - rec.raw).max() > 40


def test_gesture_segmentation_and_bad_takes(example_rig: Rig) -> None:
    sim = simulate(example_rig, make_motion("gesture", 50.0, 14.0), SimulationOptions(
        noise_ut=0.5, earth_field_ut=48, seed=1))
    rec = sim.recording
    ok = np.isfinite(rec.raw)
    seg = segment_gesture(rec.t, rec.raw, ok, "g.csv")
    assert len(seg.bends) == 2
    assert rec.t[seg.rest[1]] > 1.0
    moved = simulate(example_rig, make_motion("gesture", 50.0, 14.0), SimulationOptions(
        noise_ut=0.5, earth_field_ut=48, orientation="turning", seed=1)).recording
    with pytest.raises(InputError, match=r"hand moved|still for only"):
        segment_gesture(moved.t, moved.raw, np.isfinite(moved.raw), "g.csv")
    flat = simulate(example_rig, make_motion("figure8", 50.0, 6.0), SimulationOptions(
        noise_ut=0.5, earth_field_ut=48, seed=1)).recording
    with pytest.raises(InputError, match="no flexion"):
        segment_gesture(flat.t, flat.raw, np.isfinite(flat.raw), "g.csv")


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_noisier_sensor_still_shows_the_rest_phase(example_rig: Rig, seed: int) -> None:
    """0.8 µT noise (issue 11's harder gloves): its peaks passed the fixed 2 µT rest test."""
    rig = replace(example_rig, magnets_on=("index",))
    rec = simulate(rig, make_motion("gesture", 50.0, 14.0), SimulationOptions(
        noise_ut=0.8, quantisation_ut=0.16, earth_field_ut=48, seed=seed)).recording
    seg = segment_gesture(rec.t, rec.raw, np.isfinite(rec.raw), "g.csv")
    assert rec.t[seg.rest[1]] > 1.5 and len(seg.bends) == 2


@pytest.mark.parametrize(("content", "expected"), [
    ("{", "not valid JSON"),
    ('{"version": 1, "gain": 1.0, "background_H_uT": [1, 2], "sensors": {}}', "background_H_uT"),
    ('{"version": 1, "gain": "x", "background_H_uT": [1, 2, 3], "sensors": {}}', "gain"),
    ('{"version": 1, "gain": 1.0, "background_H_uT": [1, 2, 3], "sensors": {}}',
     "no background for sensor"),
    ('{"gain": 1.0, "background_H_uT": [1, 2, 3], "sensors": {}}', "missing key 'version'"),
    ('{"version": 2, "gain": 1.0, "background_H_uT": [1, 2, 3], "sensors": {}}',
     "key 'version' must be 1"),
    ('{"version": 1, "gain": 1.0, "background_H_uT": [1e9, 2, 3], "sensors": {}}',
     "background_H_uT' must be within"),
    ('{"version": 1, "gain": 1.0, "background_H_uT": [1, 2, 3], "sensors": {'
     + ", ".join(f'"s{i}": {{"background_uT": [0, 0, 0]}}' for i in range(4))
     + '}, "fingers": {"index": {"mcp_mm": [0, 0, 0], '
     '"bones_mm": [40, 1e6, 20]}}}', "fingers.index.bones_mm[1]': 1e+06 mm is outside"),
])
def test_estimate_rejects_bad_fit_files(real1: Sample, tmp_path: Path, content: str,
                                        expected: str) -> None:
    folder = real1.folder
    bad = tmp_path / "fit.json"
    bad.write_text(content)
    done = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "--fit", bad,
               "-o", tmp_path / "p.csv")
    assert done.returncode == 2
    assert str(bad) in done.stderr and expected in done.stderr
    assert not (tmp_path / "p.csv").exists()
