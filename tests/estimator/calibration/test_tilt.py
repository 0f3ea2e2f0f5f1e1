"""A magnet tilted on its ring: one finger's glide fit finds the tilt (against the
simulator's true magnet axis, whose field is checked against magpylib in test_model and
test_simulate_harder), estimates better for it, and holds a tilt too small to tell apart.

The dorsal tilt comes out about 2.5° high: the calibration bundle keeps PIP ≥ 0 (the thesis'
bounds), so the gesture's straight PIP is estimated a little bent on average and the tilt
makes up for it (with PIP free below 0 the same fit finds it within 0.6°, but poses come out
worse: docs/notes/2026-12-22-calibration.md, "Magnet tilt")."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from estimator.calibration import fit as fit_module
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration, fit_from_dict
from estimator.calibration.selfcal import default_priors
from estimator.kinematics import axis_tilt
from estimator.pipeline import estimate_recording
from estimator.rig import Rig, default_rig
from estimator.simulate import Simulation, SimulationOptions, make_motion, simulate
from estimator.simulate.simulator import draw_glove
from estimator.solver import EstimateOptions

TILTED = SimulationOptions(noise_ut=0.5, magnet_tilt_deg=8.0, caliper_error_mm=1.0, seed=4)


def one_finger() -> Rig:
    return replace(default_rig(), magnets_on=("index",))


def takes(options: SimulationOptions) -> tuple[Rig, FitCalibration, FitCalibration, Simulation]:
    """The caliper rig, its glide fit, the same fit with the tilt held, a test session."""
    rig = one_finger()
    measured = draw_glove(rig, options).measured_rig
    gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), options).recording
    glide = simulate(rig, make_motion("glide", 50.0), options).recording
    fit = calibrate_fit(measured, gesture, None, glide=glide)
    held = calibrate_fit(measured, gesture, None, glide=glide,
                         priors=replace(default_priors(1, glide=True), tilt_rad=0.0))
    test = simulate(rig, make_motion("random", 50.0, 20.0), options)
    return measured, fit, held, test


def error(rig: Rig, fit: FitCalibration, test: Simulation) -> float:
    poses = estimate_recording(rig, test.recording, EstimateOptions(), fit=fit).poses()
    return float(np.nanmean(np.abs(poses.angles - test.truth.angles)[:, :, [0, 1, 3]]))


@pytest.mark.accuracy
def test_the_glide_finds_a_tilted_magnet() -> None:
    rig, fit, held, test = takes(TILTED)
    true = np.degrees(axis_tilt(np.array(draw_glove(one_finger(), TILTED).magnet_axis["index"])))
    found = np.degrees(fit.fingers["index"].magnet_tilt)
    assert np.max(np.abs(true)) > 4.0  # the glove's tilt is there to be found
    assert abs(found[0] - true[0]) < 0.5  # lateral
    assert 0.0 < found[1] - true[1] < 3.5  # dorsal, see above
    assert np.all(held.fingers["index"].magnet_tilt == (0.0, 0.0))
    assert fit.extra["magnet_tilt"]["fitted"] is True
    assert "index_magnet_tilt_dorsal_deg" in fit.extra["identifiability"]
    assert error(rig, fit, test) < 0.7 * error(rig, held, test)
    # the fit file keeps it
    again = fit_from_dict(fit.to_dict(), "fit.json", list(rig.sensor_ids), ["index"])
    np.testing.assert_allclose(np.degrees(again.fingers["index"].magnet_tilt), found, atol=1e-3)


def test_an_untilted_magnet_keeps_the_rigs_axis() -> None:
    """No tilt on the glove: the fit finds about the dorsal bias above, under MIN_TILT_DEG, so
    it is redone with the axis held."""
    _, fit, held, _ = takes(replace(TILTED, magnet_tilt_deg=0.0))
    assert 0.0 < fit.extra["magnet_tilt"]["largest_deg"] < fit_module.MIN_TILT_DEG
    assert fit.extra["magnet_tilt"]["fitted"] is False
    assert fit.fingers == held.fingers


@pytest.mark.accuracy
def test_a_small_tilt_is_held(monkeypatch: pytest.MonkeyPatch) -> None:
    """A fitted tilt under MIN_TILT_DEG is redone with the axis held, and the file says so
    (the threshold raised here so that this glove's tilt falls under it)."""
    monkeypatch.setattr(fit_module, "MIN_TILT_DEG", 20.0)
    _, fit, held, _ = takes(TILTED)
    assert fit.extra["magnet_tilt"] == {"fitted": False, "min_deg": 20.0,
                                        "largest_deg": pytest.approx(8.2, abs=1.0)}
    assert fit.fingers == held.fingers
    assert fit.fingers["index"].magnet_tilt == (0.0, 0.0)
    assert "magnet_tilt_deg" not in fit.to_dict()["fingers"]["index"]


@pytest.mark.parametrize("tilt", [[0, 45], [1, 2, 3], "x"])
def test_a_bad_tilt_in_a_fit_file_is_refused(tilt: object) -> None:
    rig = one_finger()
    data = {"version": 1, "gain": 1.0, "background_H_uT": [0, 0, 0],
            "sensors": {s: {"background_uT": [0, 0, 0]} for s in rig.sensor_ids},
            "fingers": {"index": {"mcp_mm": [0, 20, -10], "bones_mm": [45, 25, 20],
                                  "magnet_tilt_deg": tilt}}}
    with pytest.raises(Exception, match=r"fit\.json.*fingers\.index\.magnet_tilt_deg"):
        fit_from_dict(data, "fit.json", list(rig.sensor_ids), ["index"])


def test_a_refused_glide_takes_its_tilt_along(monkeypatch: pytest.MonkeyPatch) -> None:
    """A glide whose fit leaves too much residual is left out, and with it what that fit said
    of the tilt: the gesture's fit holds the axis (the residual limit lowered here so that this
    glide is refused)."""
    monkeypatch.setattr(fit_module, "GLIDE_MAX_RESIDUAL", 0.5)
    rig = one_finger()
    gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), TILTED).recording
    glide = simulate(rig, make_motion("glide", 50.0), TILTED).recording
    fit = calibrate_fit(rig, gesture, None, glide=glide)
    assert fit.extra["glide"]["used"] is False and "residual" in fit.extra["glide"]["reason"]
    assert "magnet_tilt" not in fit.extra
    assert fit.fingers["index"].magnet_tilt == (0.0, 0.0)
