"""Self-calibration against injected errors; the thesis' scale factors; a dead sensor,
drop-outs and saturation through the whole pipeline."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import apply_fit_to_rig, load_fit, save_fit
from estimator.calibration.selfcal import Priors, default_priors
from estimator.io import read_poses
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from tests.estimator.test_cli import run
from tests.helpers import two_rows_of_four
from tests.samples import Sample


def mean_error(poses: Path, truth: Path) -> tuple[float, float]:
    estimate, true = read_poses(poses), read_poses(truth)
    error = np.abs(estimate.angles - true.angles)[:, :, [0, 1, 3]]
    return float(np.nanmean(error)), float(np.mean(np.isfinite(estimate.angles[:, 0, 0])))


ONE_FINGER = default_priors(1)


@pytest.mark.parametrize(("priors", "shrink"), [(ONE_FINGER, 0.6),
                                                (replace(ONE_FINGER, mcp_m=0.002, bone_m=0.002,
                                                         magnet_m=0.003), 0.25)])
@pytest.mark.accuracy
def test_self_calibration_shrinks_injected_caliper_errors(example_rig: Rig, priors: Priors,
                                                          shrink: float) -> None:
    rig = replace(example_rig, magnets_on=("index",))
    finger = rig.fingers["index"]
    true = replace(rig, fingers={**rig.fingers, "index": replace(finger, magnet_offset=(
        0.0, 0.0, 0.003))}, magnet=replace(rig.magnet, remanence=rig.magnet.remanence * 0.95))
    injected = np.array([0.003, 0.0, -0.002])
    caliper = replace(rig, fingers={**rig.fingers, "index": replace(
        finger, mcp=tuple(np.array(finger.mcp) + injected),
        bones=(finger.bones[0] - 0.002, finger.bones[1], finger.bones[2] + 0.001))})
    gesture = simulate(true, make_motion("gesture", 50.0, 14.0), SimulationOptions(
        noise_ut=0.5, earth_field_ut=48.0, seed=4)).recording
    fit = calibrate_fit(caliper, gesture, None, priors)
    fitted = fit.fingers["index"]
    mcp_error = np.linalg.norm(np.array(fitted.mcp) - finger.mcp)
    assert mcp_error < shrink * np.linalg.norm(injected)
    assert abs(fitted.magnet_offset[2] - 0.003) < 0.001  # the dorsal mounting offset, found
    assert abs(sum(fitted.bones) - sum(finger.bones)) < 0.001  # the finger's whole length
    report = json.loads(json.dumps(fit.to_dict()))["identifiability"]
    assert report["index_magnet_dorsal_mm"]["sd"] < report["index_magnet_dorsal_mm"]["prior_sd"]


@pytest.mark.accuracy
def test_self_calibration_places_the_sensors_with_four_fingers(example_rig: Rig,
                                                               tmp_path: Path) -> None:
    """Four magnets, eight sensors whose bracket positions are off by up to 0.5 mm: the fit
    halves the position error, writes it to fit.json, and estimate's rig takes it."""
    rig = two_rows_of_four(example_rig)
    sim = simulate(rig, make_motion("gesture", 50.0, 14.0), SimulationOptions(
        noise_ut=0.5, earth_field_ut=48.0, sensor_error_mm=0.5, seed=2))
    fit = calibrate_fit(sim.measured_rig, sim.recording, None)

    def rms_error(positions: dict[str, tuple[float, float, float]]) -> float:
        return float(np.sqrt(np.mean([np.subtract(positions[s.id], s.position) ** 2
                                      for s in rig.sensors])))

    caliper = rms_error({s.id: s.position for s in sim.measured_rig.sensors})
    assert rms_error(fit.sensor_positions) < 0.6 * caliper
    path = tmp_path / "fit.json"
    save_fit(path, fit)
    loaded = load_fit(path, list(rig.sensor_ids), list(rig.magnets_on))
    moved = apply_fit_to_rig(sim.measured_rig, loaded)
    assert rms_error({s.id: s.position for s in moved.sensors}) < 0.6 * caliper
    assert "s0_position_x_mm" in fit.to_dict()["identifiability"]


def test_thesis_scale_factors_are_a_weaker_correction(real1: Sample, tmp_path: Path) -> None:
    folder = real1.folder
    iron = tmp_path / "iron.json"
    assert run("calibrate", "iron", folder / "figure8.csv", "-o", iron).returncode == 0
    errors = {}
    for method in ("thesis", "selfcal"):
        fit, poses = tmp_path / f"{method}.json", tmp_path / f"{method}.csv"
        done = run("calibrate", "fit", folder / "gesture.csv", "--rig", folder / "rig.json",
                   "--iron", iron, "--method", method, "-o", fit)
        assert done.returncode == 0, done.stderr
        done = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "--iron",
                   iron, "--fit", fit, "-o", poses, "--quiet")
        assert done.returncode == 0, done.stderr
        errors[method], _ = mean_error(poses, folder / "truth.csv")
    scales = json.loads((tmp_path / "thesis.json").read_text())["sensors"]
    assert all(0.8 < v < 1.2 for s in scales.values() for v in s["scale"])
    assert errors["thesis"] < real1.limit(own=5.0, shared=4.0)
    assert errors["selfcal"] < errors["thesis"]


def _spoil(source: Path, target: Path, dead: str, dropout: float, seed: int) -> None:
    """A copy of a recording with one sensor dead (empty) and random empty cells."""
    rng = np.random.default_rng(seed)
    with source.open(newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    for row in rows[1:]:
        for i, name in enumerate(header):
            if name.startswith(f"{dead}_") or (i > 0 and rng.random() < dropout):
                row[i] = ""
    with target.open("w", newline="") as f:
        csv.writer(f).writerows(rows)


def test_dead_sensor_and_dropouts_are_not_fatal(real1: Sample, tmp_path: Path) -> None:
    folder = real1.folder
    for name in ("figure8", "gesture", "test"):
        _spoil(folder / f"{name}.csv", tmp_path / f"{name}.csv", "s2", 0.02, 1)
    iron, fit, poses = tmp_path / "iron.json", tmp_path / "fit.json", tmp_path / "poses.csv"
    done = run("calibrate", "iron", tmp_path / "figure8.csv", "-o", iron)
    assert done.returncode == 0, done.stderr
    assert "'s2' gave no readings" in done.stderr
    assert json.loads(iron.read_text())["missing_sensors"] == ["s2"]
    done = run("calibrate", "fit", tmp_path / "gesture.csv", "--rig", folder / "rig.json",
               "--iron", iron, "-o", fit)
    assert done.returncode == 0, done.stderr
    assert json.loads(fit.read_text())["missing_sensors"] == ["s2"]
    done = run("estimate", tmp_path / "test.csv", "--rig", folder / "rig.json", "--iron", iron,
               "--fit", fit, "-o", poses)
    assert done.returncode == 0, done.stderr
    error, frames = mean_error(poses, folder / "truth.csv")
    assert frames >= 0.99
    # three sensors left; with all four 1.3° (shared), 1.25° (ours)
    assert error < real1.limit(own=1.8, shared=3.0)


def test_saturated_readings_are_left_out(real1: Sample, tmp_path: Path) -> None:
    folder = real1.folder
    # our hand's magnet comes less near the sensors than the shared sample's (readings up to
    # ~360 µT, not ~600 µT): 100 µT clips a like share (3.4 %) and still none of the readings
    # at rest (earth and iron, up to 88 µT); clipped but not left out, ours is off by 1.46°
    saturation = real1.limit(own=100.0, shared=250.0)
    rig = json.loads((folder / "rig.json").read_text())
    for sensor in rig["sensors"]:
        sensor["range_uT"] = saturation
    rig_path = tmp_path / "rig.json"
    rig_path.write_text(json.dumps(rig))
    with (folder / "test.csv").open() as f:
        values = np.array([[float(v) for v in row[1:]] for row in list(csv.reader(f))[1:]])
    assert np.mean(np.abs(values) >= saturation) > 0.02  # a good share is clipped
    iron, fit, poses = tmp_path / "iron.json", tmp_path / "fit.json", tmp_path / "poses.csv"
    assert run("calibrate", "iron", folder / "figure8.csv", "--rig", rig_path,
               "-o", iron).returncode == 0
    done = run("calibrate", "fit", folder / "gesture.csv", "--rig", rig_path, "--iron", iron,
               "-o", fit)
    assert done.returncode == 0, done.stderr
    done = run("estimate", folder / "test.csv", "--rig", rig_path, "--iron", iron, "--fit", fit,
               "-o", poses, "--quiet")
    assert done.returncode == 0, done.stderr
    error, frames = mean_error(poses, folder / "truth.csv")
    assert frames >= 0.99 and error < real1.limit(own=1.4, shared=2.0)
