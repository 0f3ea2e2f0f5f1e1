"""The solver recovers known states; masks, bounds, statuses and the thesis' methods."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.typing import NDArray

from estimator import threads
from estimator.errors import InputError
from estimator.io.poses import Poses
from estimator.io.recording import Recording
from estimator.model import compiled_model, geometry, predict_readings
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.solver import EstimateOptions, EstimateResult, FrameStatus
from estimator.solver.repair import anchor_frames, flagged_segments
from estimator.solver.sequence import make_tracker, nominal_step
from tests.helpers import two_rows_of_four


def _errors(result: EstimateResult, truth: Poses) -> NDArray[np.float64]:
    idx = [truth.fingers.index(f) for f in result.fingers]
    error: NDArray[np.float64] = np.abs(result.poses().angles - truth.angles[:, idx])
    return error[:, :, [0, 1, 3]]


def test_single_frame_solve_recovers_state(example_rig: Rig) -> None:
    geom = geometry(example_rig, ["index"])
    model = compiled_model(geom)
    truth = np.radians([35.0, 50.0, 8.0])
    y = model.predict(truth[None, :])[0]
    x, code, _ = model.solve_frame(y, np.ones(y.size, dtype=np.uint8), np.radians([20.0, 30.0, 0.0]))
    assert code == 0
    np.testing.assert_allclose(np.degrees(x), np.degrees(truth), atol=1e-4)


@pytest.mark.parametrize("prior", ["none", "filter", "smoother"])
def test_one_finger_noise_free_below_005_degrees(example_rig: Rig, prior: str) -> None:
    sim = simulate(example_rig, make_motion("thesis", 50.0, 30.0), SimulationOptions())
    result = estimate_recording(example_rig, sim.recording, EstimateOptions(prior=prior),  # type: ignore[arg-type]
                                ["index"])
    assert np.mean(_errors(result, sim.truth)) < 0.05
    assert result.estimated_fraction == 1.0


def test_four_fingers_four_sensors_noise_free_below_one_degree(example_rig: Rig) -> None:
    sim = simulate(example_rig, make_motion("individual", 50.0, 12.0), SimulationOptions())
    result = estimate_recording(example_rig, sim.recording, EstimateOptions())
    assert np.mean(_errors(result, sim.truth)) < 1.0


def test_saturated_and_missing_axes_are_left_out(example_rig: Rig) -> None:
    sim = simulate(example_rig, make_motion("thesis", 50.0, 12.0),
                   SimulationOptions(dropout=0.05, seed=3))
    rec = sim.recording
    # a sensor that saturates: readings beyond the range are clipped, not trusted
    limited = [s if s.id != "s0" else type(s)(s.id, s.position, s.rotation, 60.0)
               for s in example_rig.sensors]
    rig = type(example_rig)(example_rig.hand, example_rig.fingers, tuple(limited),
                            example_rig.magnet, example_rig.magnets_on)
    raw = rec.raw.copy()
    raw[:, 0] = np.clip(raw[:, 0], -60.0, 60.0)
    clipped = Recording(rec.t, raw, rec.sensor_ids)
    result = estimate_recording(rig, clipped, EstimateOptions(), ["index"])
    assert np.mean(_errors(result, sim.truth)) < 0.1
    # the same data with the clipped values taken at face value is visibly worse
    naive = estimate_recording(example_rig, clipped, EstimateOptions(), ["index"])
    assert np.mean(_errors(naive, sim.truth)) > 3 * np.mean(_errors(result, sim.truth))


def test_dead_sensor_and_empty_frames(example_rig: Rig) -> None:
    sim = simulate(example_rig, make_motion("thesis", 50.0, 10.0), SimulationOptions())
    raw = sim.recording.raw.copy()
    raw[:, 3] = np.nan          # a sensor that died
    raw[100:105] = np.nan       # five frames with no reading at all
    rec = Recording(sim.recording.t, raw, sim.recording.sensor_ids)
    result = estimate_recording(example_rig, rec, EstimateOptions(), ["index"])
    assert np.all(result.status[100:105] == FrameStatus.FAILED)
    assert np.all(np.isnan(result.poses().angles[100:105]))
    keep = np.ones(rec.n_frames, dtype=bool)
    keep[100:105] = False
    assert np.mean(_errors(result, sim.truth)[keep]) < 0.1


def test_bounded_status_on_the_open_hand(example_rig: Rig) -> None:
    sim = simulate(example_rig, make_motion("gesture", 50.0, 6.0), SimulationOptions())
    result = estimate_recording(example_rig, sim.recording, EstimateOptions(prior="none"),
                                ["index"])
    # uncalibrated (no fit), the thesis' bounds: θ = 0 sits on the lower bound
    assert result.status[0] == FrameStatus.BOUNDED
    angles = result.poses().angles
    assert np.nanmin(angles[:, 0, 0]) >= 0.0 and np.nanmax(angles[:, 0, 0]) <= 90.0


@pytest.mark.parametrize("method", ["slsqp", "bfgs"])
def test_thesis_methods_solve_one_finger(example_rig: Rig, method: str) -> None:
    sim = simulate(example_rig, make_motion("thesis", 5.0, 20.0), SimulationOptions())
    result = estimate_recording(example_rig, sim.recording,
                                EstimateOptions(method=method), ["index"])  # type: ignore[arg-type]
    assert np.median(_errors(result, sim.truth)) < 0.5


@pytest.mark.accuracy
def test_motion_prior_meets_two_degrees_on_noisy_eight_sensors(example_rig: Rig) -> None:
    """Issue 2's target: 4 fingers, 8 sensors, 0.5 µT noise, exact rig — mean ≤ 2° with the
    prior, where per-frame solves are about 4° off; the segment repair is what gets there."""
    rig = two_rows_of_four(example_rig)
    e_none, e_plain, e_smooth = [], [], []
    for seed in range(3):
        sim = simulate(rig, make_motion("individual", 50.0, 22.0),
                       SimulationOptions(noise_ut=0.5, seed=seed))
        per_frame = estimate_recording(rig, sim.recording, EstimateOptions(prior="none"))
        plain = estimate_recording(rig, sim.recording, EstimateOptions(repair=False))
        smoothed = estimate_recording(rig, sim.recording, EstimateOptions())
        e_none.append(np.mean(_errors(per_frame, sim.truth)))
        e_plain.append(np.mean(_errors(plain, sim.truth)))
        e_smooth.append(np.mean(_errors(smoothed, sim.truth)))
    assert max(e_smooth) <= 2.0
    assert np.mean(e_smooth) < 0.5 * np.mean(e_none)
    assert np.mean(e_smooth) < np.mean(e_plain)


def test_flagged_segments_find_a_windowed_excess() -> None:
    rng = np.random.default_rng(0)
    dof = np.full(600, 24.0)
    chi2 = rng.chisquare(24, 600)
    assert flagged_segments(chi2, dof, 25, 4.0) == []
    chi2[200:260] *= 1.3  # 30 % too much residual over 60 frames: invisible frame by frame
    segments = flagged_segments(chi2, dof, 25, 4.0)
    assert len(segments) == 1
    a, b = segments[0]
    assert 180 <= a <= 220 and 240 <= b <= 285


def test_a_segment_is_searched_at_its_worst_fit_and_at_its_strongest_field() -> None:
    """A fist's worst fit comes on the way in; its strongest field is deep in it. Both are
    searched, once when they coincide, and only the worst without `strongest`."""
    chi2 = np.zeros(100)
    signal = np.zeros(100)
    chi2[[30, 55]] = [40.0, 90.0]  # outside [40, 80) does not count
    signal[[45, 70, 90]] = [5.0, 9.0, 99.0]
    assert anchor_frames(chi2, signal, 40, 80, 5) == [55, 70]
    assert anchor_frames(chi2, signal, 40, 80, 5, strongest=False) == [55]
    assert anchor_frames(chi2, signal, 40, 80, 15) == [55]  # 15 frames apart: the same place


@pytest.mark.accuracy
def test_searching_the_strongest_field_finds_branches_the_worst_fit_misses(example_rig: Rig
                                                                          ) -> None:
    """Four fingers on four sensors, exact rig, 0.5 µT noise, sessions with fists: the repair
    searching each stretch at its strongest-field frame too reads four gloves better on
    average (about 1.97° → 1.62°) than searching at the worst-fitting frame alone."""
    alone: list[float] = []
    both: list[float] = []
    for seed in range(4):
        sim = simulate(example_rig, make_motion("session", 50.0, 25.0),
                       SimulationOptions(noise_ut=0.5, seed=seed))
        for strongest, out in ((False, alone), (True, both)):
            result = estimate_recording(example_rig, sim.recording,
                                        EstimateOptions(repair_strongest=strongest))
            out.append(float(np.mean(_errors(result, sim.truth))))
    assert np.mean(both) < np.mean(alone) - 0.2
    assert max(both) < 2.5


@pytest.mark.accuracy
def test_abduction_prior_removes_four_by_four_branches(example_rig: Rig) -> None:
    """4 magnets, 4 sensors, 0.5 µT noise, exact rig: without the ab/adduction prior the
    tracker follows branches where a neighbour's ab/adduction stands in for one finger's
    flexion (about 5°); with it the error drops well below."""
    sim = simulate(example_rig, make_motion("session", 50.0, 25.0),
                   SimulationOptions(noise_ut=0.5, seed=1))
    without = estimate_recording(example_rig, sim.recording, EstimateOptions(abd_prior_deg=None))
    with_prior = estimate_recording(example_rig, sim.recording, EstimateOptions())
    e_without, e_with = np.mean(_errors(without, sim.truth)), np.mean(_errors(with_prior, sim.truth))
    assert e_with < 3.5
    assert e_with < 0.7 * e_without


def test_abduction_prior_barely_shifts_a_measured_angle(example_rig: Rig) -> None:
    """One finger held at 12° ab/adduction, 0.5 µT noise: the 15° prior moves it < 0.3°."""
    rig = replace(example_rig, magnets_on=("index",))
    motion = make_motion("thesis", 50.0, 10.0)
    motion.states[:, :, 2] = np.radians(12.0)
    sim = simulate(rig, motion, SimulationOptions(noise_ut=0.5, seed=2))
    result = estimate_recording(rig, sim.recording, EstimateOptions())
    bias = np.mean(np.degrees(result.states[:, 0, 2])) - 12.0
    assert abs(bias) < 0.3


def test_repair_on_threads_gives_the_single_thread_result(example_rig: Rig,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """The candidates run side by side on copies of the tracker; combined in order, the
    estimate is the one a single thread gives, bit for bit, and the repair did change it."""
    rig = two_rows_of_four(example_rig)
    sim = simulate(rig, make_motion("individual", 50.0, 22.0),
                   SimulationOptions(noise_ut=0.5, seed=1))
    results = []
    for workers in (1, 3):
        monkeypatch.setattr(threads, "WORKERS", workers)
        results.append(estimate_recording(rig, sim.recording, EstimateOptions()).states)
    plain = estimate_recording(rig, sim.recording, EstimateOptions(repair=False)).states
    assert np.array_equal(results[0], results[1], equal_nan=True)
    assert np.nanmax(np.abs(results[0] - plain)) > np.radians(5.0)


def test_a_tracker_copy_tracks_as_the_original(example_rig: Rig) -> None:
    rig = two_rows_of_four(example_rig)
    sim = simulate(rig, make_motion("individual", 50.0, 4.0), SimulationOptions(noise_ut=0.5))
    geom = geometry(rig)
    model = compiled_model(geom)
    rec = sim.recording
    y = np.ascontiguousarray(rec.raw.reshape(rec.n_frames, -1))
    mask = np.ones_like(y, dtype=np.uint8)
    tracker = make_tracker(model, EstimateOptions(noise_ut=0.5), nominal_step(rec.t))
    tracker.run(y[:50], mask[:50], rec.t[:50], False, 50)  # carried state to copy
    twin = tracker.copy()
    first = tracker.run(y[50:], mask[50:], rec.t[50:], True, rec.n_frames - 50)
    second = twin.run(y[50:], mask[50:], rec.t[50:], True, rec.n_frames - 50)
    for a, b in zip(first, second, strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert twin.reseed_cooldown == tracker.reseed_cooldown > 0


def test_reseed_starts_that_cannot_win_are_given_up_without_changing_the_estimate(
        example_rig: Rig) -> None:
    """Four fingers on eight sensors. An offset of 30 µT left in every reading fails every
    frame's χ² test and no start explains it (re-seeds in vain); then the fingers jump from
    open to a fist between two frames, where a re-seed must be taken. Giving up the starts
    that cannot be taken any more (Tracker.abandon_iter) leaves both as they were."""
    rig = two_rows_of_four(example_rig)
    geom = geometry(rig)
    fist = np.tile(np.radians([80.0, 95.0, 0.0]), (4, 1))
    states = np.concatenate([np.zeros((20, 4, 3)), np.repeat(fist[None], 20, axis=0)])
    clean = predict_readings(geom, states).reshape(40, -1)
    t = np.arange(40) / 50.0
    mask = np.ones(clean.shape, dtype=np.uint8)
    outcomes = []
    never = EstimateOptions(prior="filter", noise_ut=0.5, abandon_iter=-1)
    for options in (never, replace(never, abandon_iter=EstimateOptions.abandon_iter)):
        runs = []
        for y in (clean + 30.0, clean):  # 30 µT left in every reading; the jump alone
            tracker = make_tracker(compiled_model(geom), options, 0.02)
            assert tracker.abandon_iter == options.abandon_iter
            tracker.reseed_cooldown = 0
            out = tracker.run(np.ascontiguousarray(y), mask, t, False, 40)
            runs.append((out[0], out[4], tracker.n_multistarts, tracker.n_abandoned))
        outcomes.append(runs)
    for (s_all, r_all, tries, gave_up), (s_cut, r_cut, tries_cut, _) in zip(*outcomes,
                                                                             strict=True):
        assert tries == tries_cut > 1 and gave_up == 0
        np.testing.assert_array_equal(r_all, r_cut)
        np.testing.assert_allclose(s_all, s_cut, atol=1e-9)
    assert outcomes[1][0][3] > 0  # starts were given up where the re-seeds were in vain
    jump = outcomes[1][1]
    assert jump[1][20] == 1 and not np.any(jump[1][21:])  # the fist found at once
    assert np.max(np.abs(jump[0][25:] - fist.ravel())) < np.radians(1.0)
    with pytest.raises(InputError, match="abandon_iter"):
        replace(never, abandon_iter=0).validate()
