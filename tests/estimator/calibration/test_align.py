"""The sensors' axes aligned to each other on the figure-eight (estimator.calibration.align),
checked against the simulator's true sensor rotations."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from estimator.calibration.align import MIN_TURN_DEG, mean_rotation, turn_deg
from estimator.calibration.iron_fit import fit_iron
from estimator.cli import main
from estimator.io.recording import write_recording
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.simulate.simulator import draw_glove
from estimator.solver import EstimateOptions
from tests.helpers import FOUR, two_rows_of_four

FIGURE8 = SimulationOptions(hard_iron_ut=40, soft_iron=0.03, earth_field_ut=48,
                            orientation="figure8", noise_ut=0.5, quantisation_ut=0.16, seed=3)


def _true_turns(rig: Rig, options: SimulationOptions) -> dict[str, np.ndarray]:
    """Per sensor, the rotation from its rig axes to its true axes (hand frame), with the
    mean over the sensors removed (the figure-eight cannot see a turn of the whole bracket)."""
    true = draw_glove(rig, options).true_rig.sensor_rotations
    turns = {s.id: true[s.id] @ s.rotation_matrix.T for s in rig.sensors}
    mean = mean_rotation(list(turns.values()))
    return {sid: mean.T @ q for sid, q in turns.items()}


def test_turned_sensors_are_found_and_folded_into_the_soft_iron(example_rig: Rig) -> None:
    rig = two_rows_of_four(example_rig)
    options = replace(FIGURE8, sensor_rotation_deg=2.0)
    rec = simulate(rig, make_motion("figure8", 50.0, 20.0), options).recording
    usable = np.isfinite(rec.raw)
    plain, _ = fit_iron(rec.raw, usable, rec.sensor_ids)
    aligned, report = fit_iron(rec.raw, usable, rec.sensor_ids, rotations=rig.sensor_rotations)
    truth = _true_turns(rig, options)
    assert set(report.turned) == set(rec.sensor_ids)
    for sensor in rig.sensors:
        r = sensor.rotation_matrix
        # W⁻¹ ← Rᵀ Q R W⁻¹: the turn Q in the hand frame, recovered from the two matrices
        q = r @ aligned.sensors[sensor.id].soft_iron_inv \
            @ np.linalg.inv(plain.sensors[sensor.id].soft_iron_inv) @ r.T
        assert turn_deg(truth[sensor.id]) > MIN_TURN_DEG  # every sensor is turned here
        assert turn_deg(q.T @ truth[sensor.id]) < 0.1, sensor.id  # found to a tenth of a degree
        assert abs(report.turned[sensor.id] - turn_deg(truth[sensor.id])) < 0.1
        np.testing.assert_array_equal(aligned.sensors[sensor.id].offset_ut,
                                      plain.sensors[sensor.id].offset_ut)
    assert aligned.extra["axes_turned_deg"] == report.turned
    # a turn keeps every calibrated magnitude, so the sensors stay equalised
    n, sid = 3, rec.sensor_ids[3]
    magnitudes = [np.linalg.norm((rec.raw[:, n] - c.sensors[sid].offset_ut)
                                 @ c.sensors[sid].soft_iron_inv.T, axis=1) for c in (plain, aligned)]
    np.testing.assert_allclose(magnitudes[1], magnitudes[0], rtol=1e-9)


def test_a_bracket_as_designed_is_left_as_it_was(example_rig: Rig) -> None:
    rig = two_rows_of_four(example_rig)
    rec = simulate(rig, make_motion("figure8", 50.0, 20.0), FIGURE8).recording
    usable = np.isfinite(rec.raw)
    plain, _ = fit_iron(rec.raw, usable, rec.sensor_ids)
    aligned, report = fit_iron(rec.raw, usable, rec.sensor_ids, rotations=rig.sensor_rotations)
    assert 0 < max(report.turned.values()) < MIN_TURN_DEG  # what was found is noise
    assert "axes_turned_deg" not in aligned.extra
    for sid in rec.sensor_ids:
        np.testing.assert_array_equal(aligned.sensors[sid].soft_iron_inv,
                                      plain.sensors[sid].soft_iron_inv)


def test_cli_aligns_the_axes_given_the_rig(example_rig: Rig, tmp_path: Path,
                                           capsys: object) -> None:
    """`calibrate iron --rig` aligns and says so; without the rig it cannot."""
    rig = two_rows_of_four(example_rig)
    options = replace(FIGURE8, sensor_rotation_deg=2.0)
    rec = simulate(rig, make_motion("figure8", 50.0, 20.0), options).recording
    (tmp_path / "rig.json").write_text(json.dumps(rig.to_dict()), encoding="utf-8")
    write_recording(tmp_path / "figure8.csv", rec)
    assert main(["calibrate", "iron", str(tmp_path / "figure8.csv"), "--rig",
                 str(tmp_path / "rig.json"), "-o", str(tmp_path / "aligned.json")]) == 0
    assert "axes aligned" in capsys.readouterr().err  # type: ignore[attr-defined]
    turned = json.loads((tmp_path / "aligned.json").read_text())["axes_turned_deg"]
    assert set(turned) == set(rig.sensor_ids) and min(turned.values()) > MIN_TURN_DEG
    assert main(["calibrate", "iron", str(tmp_path / "figure8.csv"),
                 "-o", str(tmp_path / "plain.json")]) == 0
    assert "axes_turned_deg" not in json.loads((tmp_path / "plain.json").read_text())


@pytest.mark.accuracy
def test_aligned_axes_bring_the_poses_back(example_rig: Rig) -> None:
    """Four magnets on eight sensors turned 2° (nothing else wrong but iron and noise): the
    turns misread a nearby magnet's field by several µT, which the poses absorb. With the axes
    aligned on the figure-eight the median error is back near an untouched bracket's (seen:
    4.40° turned, 1.36° aligned, 1.21° untouched; the median, because on an 8 s session a
    wrong branch held for a while moves the mean of even the untouched bracket)."""
    rig = replace(two_rows_of_four(example_rig), magnets_on=FOUR)
    errors = []
    for degrees, rotations in ((2.0, None), (2.0, rig.sensor_rotations), (0.0, None)):
        glove = replace(FIGURE8, sensor_rotation_deg=degrees)
        figure8 = simulate(rig, make_motion("figure8", 50.0, 20.0), glove).recording
        iron, _ = fit_iron(figure8.raw, np.isfinite(figure8.raw), figure8.sensor_ids,
                           rotations=rotations)
        # the same glove (seed) without the earth field in the session: iron and noise only
        test = simulate(rig, make_motion("session", 50.0, 8.0),
                        replace(glove, earth_field_ut=0.0, orientation="still"))
        result = estimate_recording(rig, test.recording, EstimateOptions(noise_ut=0.5),
                                    iron=iron, background="static")
        errors.append(float(np.nanmedian(np.abs(result.poses().angles
                                                - test.truth.angles)[:, :, [0, 1, 3]])))
    turned, aligned, untouched = errors
    assert aligned < 0.5 * turned, errors
    assert aligned < untouched + 0.5, errors
