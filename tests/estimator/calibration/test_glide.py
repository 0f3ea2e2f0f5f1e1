"""The tendon glide: its holds found and named on simulated recordings (checked against the
simulation's true poses), bad takes refused with the reason, and the fit that uses it."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bench.pipeline import Takes, errors
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.glide import POSES_DEG, segment_glide
from estimator.errors import InputError
from estimator.frontend import measurements
from estimator.io import read_poses, read_recording
from estimator.model import geometry
from estimator.rig import Rig, default_rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.solver import EstimateOptions
from tests.estimator.test_cli import run
from tests.samples import Sample


def test_holds_are_found_and_named_in_the_exercise_order() -> None:
    rig = default_rig()
    sim = simulate(rig, make_motion("glide", 50.0), SimulationOptions(noise_ut=0.5, seed=3))
    rec = sim.recording
    meas = measurements(rig, rec, geometry(rig), None)
    holds = segment_glide(rec.t, meas.y, meas.usable, 0.5, "glide.csv")
    names = [h.name for h in holds]
    assert len(names) == 13 and set(names[0::2]) == {"straight"}
    assert names[1::2] == ["hook fist", "full fist", "tabletop"] * 2
    for hold in holds:  # every hold is within the simulated hand's reach of its nominal pose
        true = sim.truth.angles[hold.start:hold.end, :, :2].mean(axis=0)  # degrees
        nominal = np.array(POSES_DEG[hold.name])
        assert np.all(np.abs(true - nominal) <= 20.0), (hold, true)
        assert rec.t[hold.end - 1] - rec.t[hold.start] >= 0.8


def test_what_the_hand_holds_after_the_exercise_is_left_out() -> None:
    """Issue 33: a correct take was rejected with "14 held poses that do not alternate". The
    take went on after the exercise's last straight hold (the simulated glove plays its take
    again from the start; a wearer relaxes before Finish is pressed), and the 14th hold was
    counted as part of the exercise. The exercise is its first 13 holds; what follows is
    ignored."""
    rig = default_rig()
    rec = simulate(rig, make_motion("glide", 50.0), SimulationOptions(noise_ut=0.5, seed=3)
                   ).recording
    again = np.arange(int(49.0 * 50)) % rec.n_frames  # 5 s past the end: a hook fist again
    meas = measurements(rig, replace(rec, t=np.arange(again.size) / 50.0, raw=rec.raw[again]),
                        geometry(rig), None)
    holds = segment_glide(np.arange(again.size) / 50.0, meas.y, meas.usable, 0.5, "glide.csv")
    assert [h.name for h in holds][1::2] == ["hook fist", "full fist", "tabletop"] * 2
    assert len(holds) == 13 and holds[-1].end <= 47.0 * 50


def test_a_fist_that_clips_every_sensor_is_still_a_hold() -> None:
    """Four sensors in a row under a 350 µT range: through the second, deeper full fist every
    sensor clips (no reading left), yet the exercise is found in order, and the fit takes its
    frames from the other holds."""
    rig = default_rig()
    rig = replace(rig, sensors=tuple(replace(s, range_ut=350.0) for s in rig.sensors))
    opts = SimulationOptions(noise_ut=0.5, seed=3)
    rec = simulate(rig, make_motion("glide", 50.0), opts).recording
    meas = measurements(rig, rec, geometry(rig), None)
    holds = segment_glide(rec.t, meas.y, meas.usable, 0.5, "glide.csv")
    assert [h.name for h in holds][1::2] == ["hook fist", "full fist", "tabletop"] * 2
    blind = [h for h in holds if not meas.usable[h.start:h.end].any()]
    assert [h.name for h in blind] == ["full fist"]
    gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), opts).recording
    fit = calibrate_fit(rig, gesture, None, glide=rec)
    assert fit.extra["glide"]["used"] is True
    assert [h["pose"] for h in fit.extra["glide"]["holds"]] == [h.name for h in holds]


def test_a_gesture_is_not_a_glide() -> None:
    rig = default_rig()
    rec = simulate(rig, make_motion("gesture", 50.0, 14.0), SimulationOptions(noise_ut=0.5)
                   ).recording
    meas = measurements(rig, rec, geometry(rig), None)
    with pytest.raises(InputError, match=r"glide\.csv.*(held|alternate)"):
        segment_glide(rec.t, meas.y, meas.usable, 0.5, "glide.csv")


def test_fit_with_the_glide_reports_its_holds_and_priors(example_rig: Rig) -> None:
    one = replace(example_rig, magnets_on=("index",))
    opts = SimulationOptions(noise_ut=0.5, earth_field_ut=48.0, seed=1)
    gesture = simulate(one, make_motion("gesture", 50.0, 14.0), opts).recording
    glide = simulate(one, make_motion("glide", 50.0), opts).recording
    fit = calibrate_fit(one, gesture, None, glide=glide)
    held = fit.extra["glide"]
    assert [h["pose"] for h in held["holds"]][1::2] == ["hook fist", "full fist", "tabletop"] * 2
    assert held["prior_sd_deg"] == 20.0 and held["used"] is True
    assert fit.extra["residual_uT"] < 1.5
    assert fit.alternatives == ()  # readings to spare: one rig (estimator.consensus)
    # what each recording identified: neither alone pins the middle bone down (its sd stays
    # near the 1.5 mm prior), the two together do; both know at least as much as either
    middle = fit.extra["identifiability"]["index_middle_mm"]
    assert min(middle["sd_gesture_alone"], middle["sd_glide_alone"]) > 0.6 * middle["prior_sd"]
    assert middle["sd"] < 0.3 * middle["prior_sd"], middle
    for entry in fit.extra["identifiability"].values():
        assert entry["sd"] <= min(entry["sd_gesture_alone"], entry["sd_glide_alone"]) + 1e-6
    with pytest.raises(InputError, match="gesture"):  # a gesture given as the glide
        calibrate_fit(one, gesture, None, glide=replace(gesture, source="gesture as glide"))


def test_cli_fit_with_the_glide(real1: Sample, tmp_path: Path) -> None:
    folder = real1.folder
    iron, fit, poses = tmp_path / "iron.json", tmp_path / "fit.json", tmp_path / "poses.csv"
    assert run("calibrate", "iron", folder / "figure8.csv", "-o", iron).returncode == 0
    done = run("calibrate", "fit", folder / "gesture.csv", "--rig", folder / "rig.json",
               "--iron", iron, "--glide", folder / "glide.csv", "-o", fit)
    assert done.returncode == 0, done.stderr
    assert "glide" in done.stderr
    assert len(json.loads(fit.read_text())["glide"]["holds"]) == 13
    done = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "--iron", iron,
               "--fit", fit, "-o", poses)
    assert done.returncode == 0, done.stderr
    error = np.abs(read_poses(poses).angles - read_poses(folder / "truth.csv").angles)
    # own 1.24°, shared 0.69° (with the sensors and the MCP centre freed on one finger's
    # glide, selfcal.ONE_FINGER_GLIDE: own 1.04° → 1.24°, shared 0.82° → 0.69°;
    # docs/notes/2026-12-22-calibration.md)
    assert np.nanmean(error[:, :, [0, 1, 3]]) <= real1.limit(own=1.35, shared=0.85)
    bad = run("calibrate", "fit", folder / "gesture.csv", "--rig", folder / "rig.json",
              "--glide", folder / "gesture.csv", "-o", tmp_path / "bad.json")
    assert bad.returncode == 2 and "gesture.csv" in bad.stderr
    thesis = run("calibrate", "fit", folder / "gesture.csv", "--rig", folder / "rig.json",
                 "--glide", folder / "glide.csv", "--method", "thesis", "-o", tmp_path / "t.json")
    assert thesis.returncode == 2 and "--glide" in thesis.stderr
    assert read_recording(folder / "glide.csv").n_frames > 1000


@pytest.mark.accuracy
def test_four_fingers_on_four_sensors_use_the_glide(four_on_four: Takes) -> None:
    """4/4-still seed 0, the worst glove with the gesture alone: with the glide its fit reads
    the test recording at about half the error, on the fit's own rig (without the median of
    estimator.consensus). Over seeds 0–9 the glide takes the mean from 4.71° to 4.33° (see
    docs/notes/2026-12-22-four-sensors.md)."""
    takes = four_on_four
    assert takes.fit is not None and takes.glide_fit is not None
    assert takes.glide_fit.extra["glide"]["used"] is True
    assert "sd_glide_alone" in next(iter(takes.glide_fit.extra["identifiability"].values()))
    gesture, _ = errors(takes, takes.fit, EstimateOptions(), True)
    glide, _ = errors(takes, replace(takes.glide_fit, alternatives=()), EstimateOptions(), True)
    assert np.nanmean(glide) < 6.0 and np.nanmean(glide) < np.nanmean(gesture) - 2.0, (
        np.nanmean(glide), np.nanmean(gesture))
