"""The uniform background field: projection, estimation while the hand turns, the auto choice."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from estimator.errors import InputError
from estimator.frontend import measurements, resolve_background
from estimator.io import write_recording
from estimator.model import compiled_model, geometry, predict_readings
from estimator.pipeline import _field_floor, estimate_recording
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.solver import EstimateOptions
from estimator.solver.sequence import make_tracker
from estimator.uniform import complement, smooth_field, uniform_basis
from tests.estimator.test_cli import run
from tests.helpers import two_rows_of_four


def one_finger(rig: Rig) -> Rig:
    return replace(rig, magnets_on=("index",))


def test_projection_removes_any_uniform_field(example_rig: Rig) -> None:
    geom = geometry(example_rig)
    q = complement(geom)
    basis = uniform_basis(geom)
    assert q.shape == (9, 12)
    np.testing.assert_allclose(q @ q.T, np.eye(9), atol=1e-12)
    np.testing.assert_allclose(q @ basis, 0.0, atol=1e-12)  # a uniform field leaves no trace
    model = compiled_model(geom)
    model.set_projection(q)
    x = np.radians([[30, 40, 5], [10, 0, 0], [60, 20, -5], [0, 0, 0]])
    np.testing.assert_allclose(model.predict(np.ascontiguousarray(x.reshape(1, -1)))[0],
                               q @ predict_readings(geom, x).ravel(), rtol=1e-9, atol=1e-9)
    plain = compiled_model(geom).jacobian(np.ascontiguousarray(x.ravel()))
    np.testing.assert_allclose(model.jacobian(np.ascontiguousarray(x.ravel())), q @ plain,
                               rtol=1e-9, atol=1e-9)


def test_turning_hand_without_imu_estimates_the_earth_field(example_rig: Rig) -> None:
    rig = one_finger(example_rig)
    sim = simulate(rig, make_motion("random", 50.0, 16.0), SimulationOptions(
        noise_ut=0.5, earth_field_ut=50.0, orientation="turning", turning_deg=35.0, seed=3))
    truth = sim.truth.angles[:, :, [0, 1, 3]]
    auto = estimate_recording(rig, sim.recording, EstimateOptions())
    assert auto.background == "estimated"
    error = np.nanmean(np.abs(auto.poses().angles[:, :, [0, 1, 3]] - truth))
    ignored = estimate_recording(rig, sim.recording, EstimateOptions(), background="static")
    worse = np.nanmean(np.abs(ignored.poses().angles[:, :, [0, 1, 3]] - truth))
    assert auto.estimated_fraction >= 0.99
    assert error <= 3.0, error  # 2.4° here; 0.6° for the same motion with no earth field
    assert worse > 5 * error  # the turning earth field, left in, ruins the estimate


def test_auto_falls_back_when_not_overdetermined(example_rig: Rig, tmp_path: Path) -> None:
    sim = simulate(example_rig, make_motion("individual", 50.0, 2.0), SimulationOptions(seed=0))
    geom = geometry(example_rig)  # four fingers, four sensors: 12 readings, 15 unknowns
    has_q = sim.recording.quaternions is not None
    mode, reason = resolve_background("auto", geom, None, quaternions=has_q, live=False)
    assert mode == "none" and "not overdetermined" in reason  # without a fit nothing is removed
    with pytest.raises(InputError, match="cannot be estimated"):
        resolve_background("estimated", geom, None, quaternions=has_q, live=False)
    with pytest.raises(InputError, match="quaternions"):
        resolve_background("imu", geom, None, quaternions=has_q, live=False)
    rec, rig = tmp_path / "r.csv", tmp_path / "rig.json"
    write_recording(rec, sim.recording)
    rig.write_text(json.dumps(example_rig.to_dict()))
    done = run("estimate", rec, "--rig", rig, "--background", "estimated", "-o", tmp_path / "p.csv")
    assert done.returncode == 2 and "not overdetermined" in done.stderr
    assert not (tmp_path / "p.csv").exists()


def test_smoothing_bridges_gaps() -> None:
    t = np.arange(100) / 50.0
    field = np.column_stack([t, -t, np.ones_like(t)])
    valid = np.ones(100, dtype=bool)
    valid[40:60] = False
    field[~valid] = 1e6  # must not leak in
    out = smooth_field(t, field, valid, 0.05)
    assert np.all(np.abs(out) < 10)
    np.testing.assert_allclose(out[10:30, 2], 1.0)
    np.testing.assert_allclose(out[10:30, 0], t[10:30], atol=1e-3)


@pytest.mark.accuracy
def test_auto_returns_the_repaired_estimate_when_the_field_turned(example_rig: Rig) -> None:
    """auto compares the estimated-field pass before its repair and repairs it once kept: the
    poses are those of background='estimated' (repaired), which here differ from unrepaired."""
    rig = two_rows_of_four(example_rig)
    sim = simulate(rig, make_motion("individual", 50.0, 10.0), SimulationOptions(
        noise_ut=0.5, earth_field_ut=50.0, orientation="turning", turning_deg=35.0, seed=1))
    auto = estimate_recording(rig, sim.recording, EstimateOptions())
    assert auto.background == "estimated"
    explicit = estimate_recording(rig, sim.recording, EstimateOptions(), background="estimated")
    plain = estimate_recording(rig, sim.recording, EstimateOptions(repair=False),
                               background="estimated")
    assert np.array_equal(auto.states, explicit.states, equal_nan=True)
    assert np.nanmax(np.abs(explicit.states - plain.states)) > np.radians(10.0)


def test_the_reseed_pause_needs_one_and_a_half_readings_per_unknown(example_rig: Rig) -> None:
    options = EstimateOptions()
    assert options.cooldown_s(24, 12) == pytest.approx(0.1)  # 4 fingers, 8 sensors
    assert options.cooldown_s(12, 12) == 0.0  # 4 fingers, 4 sensors: no redundancy
    assert options.cooldown_s(9, 12) == 0.0  # and with the uniform field projected out
    assert options.cooldown_s(12, 3) == pytest.approx(0.1)  # 1 finger, 4 sensors
    assert EstimateOptions(reseed_cooldown_s=0.3).cooldown_s(12, 12) == pytest.approx(0.3)
    # the estimated-field pass of 4 fingers on 8 sensors: 21 rows for 12 unknowns pause too
    geom = geometry(two_rows_of_four(example_rig))
    projected = compiled_model(geom, "cylinder")
    projected.set_projection(complement(geom))
    tracker = make_tracker(projected, replace(options, noise_ut=0.5), 0.02)
    assert projected.n_out == 21 and tracker.reseed_cooldown == 5
    with pytest.raises(InputError, match="reseed_cooldown_s"):
        EstimateOptions(reseed_cooldown_s=-1.0).validate()


@pytest.mark.parametrize("turning", [False, True])
def test_the_field_floor_is_below_what_the_estimated_pass_leaves(example_rig: Rig,
                                                                  turning: bool) -> None:
    """auto keeps the static background, skipping the estimated-field passes, when it leaves
    at most twice _field_floor: that must not exceed what the estimated pass itself leaves."""
    rig = two_rows_of_four(example_rig)
    sim = simulate(rig, make_motion("individual", 50.0, 8.0), SimulationOptions(
        noise_ut=0.5, earth_field_ut=50.0 if turning else 0.0,
        orientation="turning" if turning else "still", turning_deg=35.0, seed=2))
    geom = geometry(rig)
    # the one-finger ab/adduction Gaussian for all four: the neighbours' tighter core pulls this
    # uncalibrated hand's static residual up (0.65 → 0.77 µT, past 2× the floor; the error
    # falls 3.3° → 1.2°) and the skip is then left to the passes' comparison
    options = EstimateOptions(noise_ut=0.5, neighbour_abd_deg=None)
    meas = measurements(rig, sim.recording, geom)
    n = sim.recording.n_frames
    y, mask = meas.y.reshape(n, -1), meas.usable.reshape(n, -1)
    static = estimate_recording(rig, sim.recording, options, background="static", refine=False)
    estimated = estimate_recording(rig, sim.recording, options, background="estimated",
                                   refine=False)
    floor = _field_floor(geom, y, mask, static, options)
    r_static = float(np.nanmean(static.residual_ut))
    r_estimated = float(np.nanmean(estimated.residual_ut))
    assert floor <= r_estimated
    assert floor >= 0.5 * np.sqrt((24 - 12 - 3) / 24)  # a least squares fit leaves some noise
    if turning:  # the turning field left in: many times what an estimated field leaves
        assert r_static > 10 * floor
    else:
        assert r_static <= 2 * floor
        auto = estimate_recording(rig, sim.recording, options, refine=False)
        assert auto.background == "none" and "could" in auto.message  # no fit: none removed
        assert np.array_equal(auto.states, static.states, equal_nan=True)
