"""The median of a recording's estimates on several rigs (estimator.consensus), which four
fingers on four sensors get from their fit's alternative rigs; checked against the
simulation's true poses."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bench.pipeline import Takes, errors
from bench.rows import ROWS, one_row
from estimator.calibration.gesture import load_fit, save_fit
from estimator.calibration.iron import save_iron
from estimator.consensus import median_states
from estimator.errors import InputError
from estimator.io import read_poses, write_recording
from estimator.pipeline import estimate_recording
from estimator.solver import EstimateOptions
from estimator.solver.result import FrameStatus
from tests.estimator.test_cli import run
from tests.helpers import Glove


def test_the_median_keeps_the_estimates_that_agree() -> None:
    truth = np.array([[[0.1, 0.2, 0.0]], [[0.5, 0.4, -0.1]]])  # (F=2, K=1, 3)
    astray = truth + np.array([0.9, -0.7, 0.3])
    failed = np.full_like(truth, np.nan)
    out = median_states(np.stack([truth + 0.01, astray, truth - 0.01]))
    # joint by joint: the one of the two that agree on the side of the one astray
    np.testing.assert_allclose(out, np.where(astray > truth, truth + 0.01, truth - 0.01),
                               atol=1e-12)
    # a failed estimate leaves the other two: their mean
    out = median_states(np.stack([truth + 0.02, failed, truth]))
    np.testing.assert_allclose(out, truth + 0.01, atol=1e-12)
    assert np.all(np.isnan(median_states(np.stack([failed, failed]))))


@pytest.mark.accuracy
def test_four_sensors_fit_two_alternative_rigs(four_on_four: Takes,
                                               four_fingers: Glove) -> None:
    fit, alone = four_on_four.glide_fit, four_on_four.fit
    assert fit is not None and alone is not None
    assert [a.extra["alternative_source"] for a in fit.alternatives] == [
        "the tendon glide, MCP centres ±1.5 mm", "the gesture alone"]
    for other in fit.alternatives:
        assert other.alternatives == () and other.fingers.keys() == fit.fingers.keys()
        assert other.background_h_ut is fit.background_h_ut
    # the gesture alone is the fit without the glide
    assert fit.alternatives[1].gain == pytest.approx(alone.gain, rel=1e-9)
    assert alone.alternatives == ()  # the gesture alone: one rig
    assert four_fingers.fit.alternatives == ()  # eight sensors: readings to spare


@pytest.mark.accuracy
def test_the_median_reads_four_sensors_better_than_each_rig(four_on_four: Takes) -> None:
    fit = four_on_four.glide_fit
    assert fit is not None
    alone = [float(np.nanmean(errors(four_on_four, replace(f, alternatives=()),
                                     EstimateOptions(), True)[0]))
             for f in (fit, *fit.alternatives)]
    median = float(np.nanmean(errors(four_on_four, fit, EstimateOptions(), True)[0]))
    # seed 0: the glide's rig 4.68°, MCP centres freer 4.53°, the gesture alone 9.23°; the
    # median 4.11° (seeds 0–9 4.33° → 3.55°, docs/notes/2026-12-22-four-sensors.md)
    assert median < min(alone) - 0.25, (median, alone)
    sim = four_on_four.test
    result = estimate_recording(four_on_four.measured_rig, sim.recording, EstimateOptions(),
                                iron=four_on_four.iron, fit=fit)
    assert np.all(result.status != FrameStatus.FAILED) and result.rigs == 3
    # the residual is the median poses' under the fit's own rig: near the 0.5 µT noise
    assert 0.4 < float(np.median(result.residual_ut)) < 1.5, np.median(result.residual_ut)


@pytest.mark.slow  # the 4/4 fit with its glide takes 20 s
def test_the_alternatives_survive_the_fit_file(four_on_four: Takes, tmp_path: Path) -> None:
    fit = four_on_four.glide_fit
    assert fit is not None
    rig = four_on_four.measured_rig
    path = tmp_path / "fit.json"
    save_fit(path, fit)
    data = json.loads(path.read_text())
    assert [set(a) for a in data["alternatives"]] == [{"source", "gain", "sensors", "fingers"}] * 2
    back = load_fit(path, list(rig.sensor_ids), list(rig.magnets_on))
    assert len(back.alternatives) == 2
    for read, made in zip(back.alternatives, fit.alternatives, strict=True):
        assert read.extra["alternative_source"] == made.extra["alternative_source"]
        assert read.gain == pytest.approx(made.gain, rel=1e-5)
        for name, finger in made.fingers.items():
            np.testing.assert_allclose(read.fingers[name].mcp, finger.mcp, atol=1e-6)
        for sid in rig.sensor_ids:
            np.testing.assert_allclose(read.sensor_background_ut[sid],
                                       made.sensor_background_ut[sid], atol=1e-4)
    for bad, says in [("yes", "key 'alternatives' must be a list"),
                      (["yes"], r"key 'alternatives\[0\]' must be an object with keys gain"),
                      ([{**data["alternatives"][0], "gain": 9.0}],
                       r"key 'alternatives\[0\]': key 'gain'")]:
        path.write_text(json.dumps({**data, "alternatives": bad}))
        with pytest.raises(InputError, match=says):
            load_fit(path, list(rig.sensor_ids), list(rig.magnets_on))


@pytest.mark.accuracy
def test_sample_real4x8_on_one_row_of_sensors(shared_data: Path) -> None:
    """An independently made 4/4 glove (bench/rows.py): the median must not cost more than it
    gains, and both rows stay near what they read with the repair's search at the fist's
    strongest field (the glide's rig alone → the median: front row 3.66° → 3.45°, back row
    4.37° → 4.22°; without that search 4.64° and 5.21°; see
    docs/notes/2026-12-22-four-sensors.md)."""
    folder = shared_data / "sample-real4x8"
    median, alone = [], []
    for sensors in ROWS.values():
        row = one_row(folder, sensors)
        assert len(row.fit.alternatives) == 2
        median.append(row.error(row.fit))
        alone.append(row.error(replace(row.fit, alternatives=())))
    assert max(median) < 4.6 and np.mean(median) <= np.mean(alone) + 0.1, (median, alone)


@pytest.mark.slow  # the 4/4 fit with its glide takes 20 s
def test_estimate_on_the_command_line_says_it_took_the_median(four_on_four: Takes,
                                                              tmp_path: Path) -> None:
    fit = four_on_four.glide_fit
    assert fit is not None
    rig, iron = tmp_path / "rig.json", tmp_path / "iron.json"
    rig.write_text(json.dumps(four_on_four.measured_rig.to_dict()))
    save_iron(iron, four_on_four.iron)
    save_fit(tmp_path / "fit.json", fit)
    write_recording(tmp_path / "test.csv", four_on_four.test.recording)
    done = run("estimate", tmp_path / "test.csv", "--rig", rig, "--iron", iron,
               "--fit", tmp_path / "fit.json", "-o", tmp_path / "poses.csv")
    assert done.returncode == 0, done.stderr
    assert "the median of 3 rigs' estimates" in done.stderr
    error = np.abs(read_poses(tmp_path / "poses.csv").angles - four_on_four.test.truth.angles)
    assert np.nanmean(error[:, :, [0, 1, 3]]) < 4.5  # 4.02° (4.11° before the file's rounding)
