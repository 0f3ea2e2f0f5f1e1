"""The streaming estimator: frame by frame like the offline filter, against the simulator's
truth, device order, missing and saturated readings, failed frames, reset, bad input."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import pytest
from numpy.typing import NDArray

from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.calibration.iron import IronCalibration
from estimator.calibration.iron_fit import fit_iron
from estimator.errors import InputError
from estimator.frontend import usable_readings
from estimator.io.recording import Recording
from estimator.model import compiled_model, geometry, uniform_basis
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import Simulation, SimulationOptions, make_motion, simulate
from estimator.simulate.simulator import draw_glove
from estimator.solver import EstimateOptions, FrameStatus
from estimator.solver.sequence import make_tracker
from estimator.streaming import NOISE_FRAMES, RESEED_COOLDOWN_S, LivePose, StreamingEstimator
from tests.helpers import two_rows_of_four

FloatArray = NDArray[np.float64]
#: issue 3's glove: noise, quantisation, iron, earth field, caliper errors, an off-axis magnet
GLOVE = SimulationOptions(noise_ut=0.5, quantisation_ut=0.16, hard_iron_ut=40.0, soft_iron=0.03,
                          earth_field_ut=48.0, caliper_error_mm=3.0, sensor_error_mm=0.5,
                          magnet_offset_mm=3.0, remanence_scale=0.96, imu=True, seed=0)
FILTER = EstimateOptions(prior="filter", noise_ut=0.5)


@dataclass(frozen=True)
class Glove:
    true_rig: Rig
    rig: Rig  # as measured by a caliper
    iron: IronCalibration
    fit: FitCalibration
    test: Simulation


@pytest.fixture(scope="module")
def glove(example_rig: Rig) -> Glove:
    """One finger, four sensors, calibrated as a user would: figure-eight → iron, fitting
    gesture → fit, then a turning hand's test motion with IMU quaternions."""
    rig = replace(example_rig, magnets_on=("index",))
    figure8 = simulate(rig, make_motion("figure8", 50.0, 20.0),
                       replace(GLOVE, orientation="figure8")).recording
    measured = draw_glove(rig, GLOVE).measured_rig
    iron, _ = fit_iron(figure8.raw, usable_readings(measured, figure8, figure8.sensor_ids),
                       figure8.sensor_ids, "ellipsoid", "figure8")
    gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), GLOVE).recording
    fit = calibrate_fit(measured, gesture, iron)
    test = simulate(rig, make_motion("random", 50.0, 12.0), replace(GLOVE, orientation="turning"))
    return Glove(rig, measured, iron, fit, test)


def feed_all(est: StreamingEstimator, rec: Recording, order: list[int] | None = None
             ) -> list[LivePose]:
    """Every frame of the recording, sensors in `order` (indices into rec.sensor_ids)."""
    idx = list(range(len(rec.sensor_ids))) if order is None else order
    q = rec.quaternions
    return [est.feed(float(rec.t[f]), rec.raw[f, idx], None if q is None else q[f])
            for f in range(rec.n_frames)]


def angles(poses: list[LivePose]) -> FloatArray:
    return np.array([p.angles_deg for p in poses])


def mean_error(poses: list[LivePose], sim: Simulation) -> float:
    return float(np.nanmean(np.abs(angles(poses) - sim.truth.angles)[:, :, [0, 1, 3]]))


@pytest.mark.parametrize("background", ["imu", "static"])
def test_frames_fed_one_by_one_give_the_offline_filter(glove: Glove,
                                                       background: Literal["imu", "static"]
                                                       ) -> None:
    rec = glove.test.recording
    est = StreamingEstimator(glove.rig, rec.sensor_ids, FILTER, iron=glove.iron, fit=glove.fit,
                             background=background, look_back=False)
    assert est.background == background
    live = feed_all(est, rec)
    # the live estimator pauses re-seeding longer after a fruitless attempt (latency); with the
    # same pause the batch filter is the same computation (they parted at a re-seed otherwise)
    same = replace(FILTER, reseed_cooldown_s=RESEED_COOLDOWN_S)
    batch = estimate_recording(glove.rig, rec, same, iron=glove.iron, fit=glove.fit,
                               background=background, refine=False)
    assert batch.background == background
    # the same computation; only the rounding of a (1, 3) against an (F, 3) matrix product
    # in the iron calibration differs (1e-14 µT), which the filter's iterations can carry to
    # a few 1e-3 ° at a sensitive frame (seen: 0.002° at one frame of 600)
    np.testing.assert_allclose(angles(live), batch.poses().angles, atol=1e-2)
    # the offline estimate marks frames the model does not fit (here, with the static background
    # of a turning hand, many) MISFIT; a live frame keeps docs/api.md's converged or bounded
    for pose, status in zip(live, batch.status, strict=True):
        if status == FrameStatus.MISFIT:
            assert pose.status in ("converged", "bounded")
        else:
            assert pose.status == FrameStatus(status).name.lower()
    np.testing.assert_allclose([p.residual_ut for p in live], batch.residual_ut, rtol=1e-4)
    assert [p.reseeded for p in live] == list(batch.reseeded)
    assert [p.t for p in live] == list(rec.t)


def test_live_error_is_small_and_the_imu_removes_the_turning_earth_field(glove: Glove) -> None:
    rec = glove.test.recording
    imu = StreamingEstimator(glove.rig, rec.sensor_ids, iron=glove.iron, fit=glove.fit)
    assert imu.background == "imu"  # auto: the fit has the world field
    assert imu.noise_source == "fit" and imu.noise_ut == pytest.approx(0.5, rel=0.2)
    poses = feed_all(imu, rec)
    assert all(p.status != "failed" for p in poses)
    assert mean_error(poses, glove.test) < 2.5  # the offline smoother: 1.3°
    # the rest background alone is far off while the hand turns by ±35°
    static = StreamingEstimator(glove.rig, rec.sensor_ids, iron=glove.iron, fit=glove.fit,
                                background="static")
    assert mean_error(feed_all(static, rec), glove.test) > 2 * mean_error(poses, glove.test)


def test_four_fingers_eight_sensors_in_the_devices_order(example_rig: Rig) -> None:
    """Four magnets, two rows of four sensors, true iron and a fit built from the simulated
    earth field (no caliper errors): the device lists its sensors in another order."""
    rig = two_rows_of_four(example_rig)
    opts = SimulationOptions(noise_ut=0.5, hard_iron_ut=40.0, soft_iron=0.03, earth_field_ut=48.0,
                             imu=True, seed=2)
    sim = simulate(rig, make_motion("individual", 50.0, 8.0), opts)
    rec, q = sim.recording, sim.recording.quaternions
    assert q is not None
    geom = geometry(rig)
    rest_h = _to_hand(q[0], sim.earth_field_world_ut)
    per_sensor = (uniform_basis(geom) @ rest_h).reshape(-1, 3)
    fit = FitCalibration(1.0, rest_h, {s: per_sensor[i] for i, s in enumerate(geom.sensor_ids)},
                         {}, sim.earth_field_world_ut, {})
    order = [5, 0, 7, 2, 4, 1, 6, 3]
    device = [rec.sensor_ids[i] for i in order]
    est = StreamingEstimator(rig, device, FILTER, iron=sim.iron, fit=fit)
    assert est.fingers == ["index", "middle", "ring", "pinky"]
    assert list(est.geometry.sensor_ids) == rig.sensor_ids  # estimated in rig order
    poses = feed_all(est, rec, order)
    assert mean_error(poses, sim) < 3.0
    in_rig_order = feed_all(StreamingEstimator(rig, rec.sensor_ids, FILTER, iron=sim.iron,
                                               fit=fit), rec)
    np.testing.assert_array_equal(angles(poses), angles(in_rig_order))
    # a device without one of the rig's sensors: the others are used
    fewer = StreamingEstimator(rig, device[1:], FILTER, iron=sim.iron, fit=fit)
    assert len(fewer.geometry.sensor_ids) == 7 and device[0] not in fewer.geometry.sensor_ids
    assert fewer.feed(0.0, rec.raw[0, order[1:]], q[0]).status != "failed"


def _to_hand(q: FloatArray, world: FloatArray) -> FloatArray:
    """R(q)ᵀ w for a unit quaternion (qw, qx, qy, qz), written out (Rodrigues)."""
    w, v = q[0], q[1:]
    # R(q)ᵀ w = R(q*) w with q* = (w, −v)
    t = 2.0 * np.cross(-v, world)
    out: FloatArray = world + w * t + np.cross(-v, t)
    return out


def test_missing_and_saturated_readings_are_left_out(glove: Glove) -> None:
    sim = simulate(glove.true_rig, make_motion("random", 50.0, 6.0),
                   replace(GLOVE, orientation="turning", dropout=0.05))
    rec = sim.recording
    est = StreamingEstimator(glove.rig, rec.sensor_ids, FILTER, iron=glove.iron, fit=glove.fit)
    live = feed_all(est, rec)
    batch = estimate_recording(glove.rig, rec, FILTER, iron=glove.iron, fit=glove.fit,
                               background="imu", refine=False)
    np.testing.assert_allclose(angles(live), batch.poses().angles, atol=1e-3)
    assert np.mean([p.status != "failed" for p in live]) >= 0.99
    assert mean_error(live, sim) < 3.0
    # an axis at its range_uT is no reading but a bound (test_saturation): clipped where the
    # field is far weaker, it draws the magnets nearer than the sensor's absence does
    limit = glove.rig.sensors[1].range_ut
    assert limit is not None
    frame = rec.raw[100].copy()
    frame[1] = np.nan
    saturated = rec.raw[100].copy()
    saturated[1, 0] = limit
    results = []
    for raw in (frame, saturated):
        est.reset()
        results.append(est.feed(2.0, raw, rec.quaternions[100] if rec.quaternions is not None
                                else None))
    assert all(p.status != "failed" for p in results)
    flexion = [float(np.sum(p.angles_deg[:, :2])) for p in results]
    assert flexion[1] > flexion[0] + 20.0


def test_a_frame_without_readings_fails_and_the_next_recovers(glove: Glove) -> None:
    rec, q = glove.test.recording, glove.test.recording.quaternions
    assert q is not None
    est = StreamingEstimator(glove.rig, rec.sensor_ids, FILTER, iron=glove.iron, fit=glove.fit)
    first = est.feed(0.0, np.full((4, 3), np.nan), q[0])
    assert first.status == "failed" and np.all(np.isnan(first.angles_deg))
    assert np.isnan(first.residual_ut) and first.angles_deg.shape == (1, 4)
    poses = [est.feed(float(rec.t[f]), rec.raw[f], q[f]) for f in range(1, 60)]
    assert all(p.status != "failed" for p in poses)
    gap = est.feed(float(rec.t[60]), np.full((4, 3), np.nan), q[60])
    assert gap.status == "failed" and np.isnan(gap.residual_ut)
    after = est.feed(float(rec.t[61]), rec.raw[61], q[61])
    assert after.status in ("converged", "bounded") and np.all(np.isfinite(after.angles_deg))
    true = glove.test.truth.angles[61][:, [0, 1, 3]]
    assert np.max(np.abs(after.angles_deg[:, [0, 1, 3]] - true)) < 5.0
    # without iron (no mixing of axes): three readings start a finger (three unknowns)...
    plain = StreamingEstimator(glove.rig, rec.sensor_ids, FILTER)
    lone = np.full((4, 3), np.nan)
    lone[0] = rec.raw[0, 0]
    assert plain.feed(0.0, lone).status != "failed"
    plain.reset()
    lone[0, 2] = np.nan  # ...two do not
    assert plain.feed(0.0, lone).status == "failed"


def test_reset_starts_afresh(glove: Glove) -> None:
    rec = glove.test.recording
    q = rec.quaternions
    assert q is not None
    est = StreamingEstimator(glove.rig, rec.sensor_ids, FILTER, iron=glove.iron, fit=glove.fit)
    for f in range(50):
        est.feed(float(rec.t[f]), rec.raw[f], q[f])
    with pytest.raises(InputError, match="goes back"):
        est.feed(0.0, rec.raw[0], q[0])
    est.reset()
    after = est.feed(0.0, rec.raw[300], q[300])  # a device restart: its clock starts again
    fresh = StreamingEstimator(glove.rig, rec.sensor_ids, FILTER, iron=glove.iron,
                               fit=glove.fit).feed(0.0, rec.raw[300], q[300])
    assert after.reseeded and fresh.reseeded
    np.testing.assert_array_equal(after.angles_deg, fresh.angles_deg)


def test_noise_comes_from_the_argument_the_fit_or_the_first_frames(glove: Glove) -> None:
    rec = glove.test.recording
    given = StreamingEstimator(glove.rig, rec.sensor_ids, noise_ut=0.8)
    assert (given.noise_ut, given.noise_source) == (0.8, "given")
    assert StreamingEstimator(glove.rig, rec.sensor_ids, fit=glove.fit).noise_source == "fit"
    est = StreamingEstimator(glove.rig, rec.sensor_ids, iron=glove.iron)
    assert est.noise_source == "provisional" and est.background == "none"
    feed_all(est, Recording(rec.t[:NOISE_FRAMES], rec.raw[:NOISE_FRAMES], rec.sensor_ids))
    assert est.noise_source == f"estimated from the first {NOISE_FRAMES} frames"
    assert est.noise_ut == pytest.approx(GLOVE.noise_ut, rel=0.25)  # the simulated σ
    fixed = est.noise_ut
    est.reset()
    est.feed(100.0, rec.raw[NOISE_FRAMES])
    assert est.noise_ut == fixed


def test_background_modes(glove: Glove) -> None:
    ids = glove.test.recording.sensor_ids
    no_world = replace(glove.fit, earth_field_world_ut=None)
    assert StreamingEstimator(glove.rig, ids, fit=no_world).background == "static"
    assert StreamingEstimator(glove.rig, ids).background == "none"
    with pytest.raises(InputError, match="'imu' needs"):
        StreamingEstimator(glove.rig, ids, fit=no_world, background="imu")
    with pytest.raises(InputError, match="unknown background mode 'estimated'"):
        StreamingEstimator(glove.rig, ids, fit=glove.fit, background="estimated")  # type: ignore[arg-type]


def test_bad_input_is_named(glove: Glove) -> None:
    ids = glove.test.recording.sensor_ids
    with pytest.raises(InputError, match="sensor_ids: unknown sensor id 'x9'"):
        StreamingEstimator(glove.rig, [*ids, "x9"])
    with pytest.raises(InputError, match="'s1' is given twice"):
        StreamingEstimator(glove.rig, ["s1", "s1"])
    with pytest.raises(InputError, match="method 'lm'"):
        StreamingEstimator(glove.rig, ids, EstimateOptions(method="slsqp"))
    with pytest.raises(InputError, match="noise_ut"):
        StreamingEstimator(glove.rig, ids, noise_ut=-1.0)
    with pytest.raises(InputError, match="finger 'thumb' wears no magnet"):
        StreamingEstimator(glove.rig, ids, fingers=["thumb"])
    est = StreamingEstimator(glove.rig, ids, FILTER)
    with pytest.raises(InputError, match=r"raw: readings must have shape \(4, 3\)"):
        est.feed(0.0, np.zeros((3, 3)))
    with pytest.raises(InputError, match="quaternion"):
        est.feed(0.0, np.zeros((4, 3)), np.zeros(3))
    with pytest.raises(InputError, match="quaternion: norm"):
        est.feed(0.0, np.zeros((4, 3)), np.array([2.0, 0.0, 0.0, 0.0]))
    with pytest.raises(InputError, match="t: time must be finite"):
        est.feed(float("nan"), np.zeros((4, 3)))


def test_a_reseed_cooldown_skips_attempts_after_one_found_nothing(example_rig: Rig) -> None:
    """The earth field left in the readings: every frame fails the χ² test, and no start
    explains it better, so every frame re-seeds in vain; with a cooldown of 5 only every
    sixth does, and the estimates stay the same."""
    rig = replace(example_rig, magnets_on=("index",))
    rec = simulate(rig, make_motion("still", 50.0, 1.2), SimulationOptions(
        noise_ut=0.5, earth_field_ut=48.0, seed=1)).recording
    n = rec.n_frames
    y = np.ascontiguousarray(rec.raw.reshape(n, -1))
    mask = np.ones(y.shape, dtype=np.uint8)
    counts, states = [], []
    for cooldown in (0, 5):
        tracker = make_tracker(compiled_model(geometry(rig)), FILTER, 0.02)
        tracker.reseed_cooldown = cooldown
        out = [tracker.run(y[f:f + 1], mask[f:f + 1], rec.t[f:f + 1], False, 1) for f in range(n)]
        assert not any(o[4][0] for o in out[1:])  # no re-seed was taken
        counts.append(tracker.n_multistarts)
        states.append(np.array([o[0][0] for o in out]))
    assert counts == [n, 1 + -(-(n - 1) // 6)]  # the first frame's start, then the attempts
    np.testing.assert_array_equal(states[0], states[1])
