"""Each angle's sd (estimator.uncertainty): the covariance against closed forms and Monte-Carlo
solves, the sd's shape offline and live, and its coverage of the truth on simulated and shared
gloves (accuracy tier)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from bench.pipeline import make_takes, scenario
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.iron_fit import iron_from_figure8
from estimator.io import read_poses, read_recording
from estimator.model import compiled_model, geometry, predict_readings
from estimator.pipeline import estimate_recording
from estimator.rig import Rig, load_rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.solver import EstimateOptions, FrameStatus
from estimator.streaming import StreamingEstimator
from estimator.uncertainty import (
    NOISE_ONLY,
    UncertaintyModel,
    angle_sd,
    rigs_spread,
    state_covariance,
)
from tests.helpers import FOUR, two_rows_of_four

FloatArray = NDArray[np.float64]
NO_PRIOR = np.full(1, np.inf)


def one_state(a: FloatArray, noise: float, prior: FloatArray = NO_PRIOR,
              model: UncertaintyModel = NOISE_ONLY, field: FloatArray | None = None,
              nuisance: FloatArray | None = None) -> float:
    """Variance (rad²) of one state read by rows a (M,) through state_covariance."""
    m = a.size
    return float(state_covariance(a.reshape(1, m, 1), np.ones((1, m), dtype=bool),
                                  np.zeros((1, m)) if field is None else field[None],
                                  noise, np.full(1, np.nan), prior, model, nuisance)[0, 0, 0])


def test_a_linear_model_has_the_least_squares_variance() -> None:
    a = np.array([3.0, -1.0, 2.0, 0.5, 4.0, 1.0])
    # y = a x + e, e ~ N(0, σ²): var x̂ = σ² / Σ a²
    assert one_state(a, 0.5) == pytest.approx(0.25 / np.sum(a ** 2), rel=1e-12)
    # with a Gaussian prior of σ0: 1 / (Σ a² / σ² + 1 / σ0²)
    assert one_state(a, 0.5, np.array([0.1])) == pytest.approx(
        1.0 / (np.sum(a ** 2) / 0.25 + 100.0), rel=1e-12)
    # an unknown offset b common to every row (y = a x + b): var x̂ = σ² / Σ (a − ā)²
    assert one_state(a, 0.5, nuisance=np.ones((a.size, 1))) == pytest.approx(
        0.25 / np.sum((a - a.mean()) ** 2), rel=1e-9)


def test_the_calibration_term_adds_a_share_of_each_sensors_field() -> None:
    a = np.array([3.0, -1.0, 2.0, 0.5, 4.0, 1.0])  # two sensors of three rows
    field = np.array([30.0, 40.0, 0.0, 0.0, 0.0, 10.0])  # |b| 50 and 10 µT
    model = UncertaintyModel(relative=0.02, absolute_ut=0.3, floor_deg=0.0, inflate=False)
    v = 0.25 + 0.09 + (0.02 * np.array([50.0] * 3 + [10.0] * 3)) ** 2
    assert one_state(a, 0.5, model=model, field=field) == pytest.approx(
        1.0 / np.sum(a ** 2 / v), rel=1e-12)


def test_anchored_at_the_open_hand_the_term_is_a_share_of_the_fields_change() -> None:
    a = np.array([3.0, -1.0, 2.0, 0.5, 4.0, 1.0])
    field = np.array([30.0, 40.0, 0.0, 0.0, 0.0, 10.0])
    open_ut = np.array([0.0, 40.0, 0.0, 0.0, 0.0, 4.0])  # changes of 30 and 6 µT
    model = UncertaintyModel(relative=0.02, absolute_ut=0.0, floor_deg=0.0, inflate=False)
    got = float(state_covariance(a.reshape(1, 6, 1), np.ones((1, 6), dtype=bool), field[None],
                                 0.5, np.full(1, np.nan), NO_PRIOR, model,
                                 open_ut=open_ut)[0, 0, 0])
    v = 0.25 + (0.02 * np.array([30.0] * 3 + [6.0] * 3)) ** 2
    assert got == pytest.approx(1.0 / np.sum(a ** 2 / v), rel=1e-12)
    unanchored = replace(model, anchored=False)  # the field itself: a larger variance
    assert float(state_covariance(a.reshape(1, 6, 1), np.ones((1, 6), dtype=bool), field[None],
                                  0.5, np.full(1, np.nan), NO_PRIOR, unanchored,
                                  open_ut=open_ut)[0, 0, 0]) > 1.01 * got


def test_the_prior_below_straight_counts_only_below_it() -> None:
    a = np.array([3.0, -1.0, 2.0])
    jac = np.tile(a.reshape(1, 3, 1), (2, 1, 1))
    states = np.array([[-0.1], [0.1]])  # one frame below straight, one above
    soft = (states, np.zeros(1), np.array([50.0]))
    cov = state_covariance(jac, np.ones((2, 3), dtype=bool), np.zeros((2, 3)), 0.5,
                           np.full(2, np.nan), NO_PRIOR, NOISE_ONLY, soft=soft)
    assert cov[:, 0, 0] == pytest.approx([1.0 / (np.sum(a ** 2) / 0.25 + 50.0),
                                          0.25 / np.sum(a ** 2)], rel=1e-12)


def test_a_misfit_inflates_the_noise_by_chi2_per_degree_of_freedom() -> None:
    jac = np.tile(np.eye(6)[:, :2], (3, 1, 1))  # 6 rows, 2 states, 4 degrees of freedom
    usable = np.ones((3, 6), dtype=bool)
    residual = np.array([0.5, 1.0, 0.2])  # RMS per reading, µT, at σ 0.5 µT
    model = replace(NOISE_ONLY, inflate=True)
    cov = state_covariance(jac, usable, np.zeros((3, 6)), 0.5, residual, np.full(2, np.inf),
                           model)
    chi2_per_dof = np.maximum(1.0, 6 * residual ** 2 / 0.25 / 4)  # 1.5, 6, 1 (not below 1)
    assert cov[:, 0, 0] == pytest.approx(0.25 * chi2_per_dof, rel=1e-12)


def test_the_noise_covariance_matches_the_spread_of_monte_carlo_solves(example_rig: Rig) -> None:
    """Four fingers on eight sensors, a bent hand: the solver's answers to 300 noisy readings
    spread as the Gauss–Newton covariance says (each state's sd within 15 %: with 300 draws an
    sd is known to about 4 %). A frame alone tells four fingers apart poorly (at 0.5 µT the sd
    is tens of degrees: the motion prior does the rest), so the draws are made at 0.005 µT,
    where the model is linear over their spread."""
    rig = replace(two_rows_of_four(example_rig), magnets_on=FOUR)
    geom = replace(geometry(rig), extension_sd=None)  # no prior below straight
    model = compiled_model(geom)
    truth = np.radians([[40, 30, 5], [55, 40, -3], [30, 60, 4], [20, 20, -6]], dtype=float)
    clean = predict_readings(geom, truth).ravel()
    rng = np.random.default_rng(3)
    sigma, x0 = 0.005, np.ascontiguousarray(truth.ravel())
    ones = np.ones(clean.size, dtype=np.uint8)
    solves = np.array([model.solve_frame(np.ascontiguousarray(clean + rng.normal(0, sigma,
                                                                                 clean.size)),
                                         ones, x0, sigma, 100)[0] for _ in range(300)])
    cov = state_covariance(model.jacobians(x0[None]), np.ones((1, clean.size), dtype=bool),
                           clean[None], sigma, np.full(1, np.nan), np.full(12, np.inf),
                           NOISE_ONLY)[0]
    ratio = solves.std(axis=0, ddof=1) / np.sqrt(np.diag(cov))
    assert np.all(np.abs(ratio - 1.0) < 0.15), ratio
    # the spread of one finger's PIP is far larger than its MCP's: the test can tell states apart
    assert np.sqrt(cov[1, 1]) > 1.5 * np.sqrt(cov[0, 0])


def test_angle_sd_in_degrees_dip_two_thirds_of_pip_floor_and_spread() -> None:
    cov = np.diag(np.radians([2.0, 3.0, 4.0]) ** 2)[None]
    model = UncertaintyModel(relative=0.0, absolute_ut=0.0, floor_deg=1.0, spread_scale=2.0)
    spread = np.radians([[[0.0, 1.0, 0.0]]])
    sd = angle_sd(cov, model, spread)
    expected_pip = np.sqrt(9.0 + 4.0 + 1.0)
    assert sd.shape == (1, 1, 4)
    assert sd[0, 0] == pytest.approx([np.sqrt(5.0), expected_pip, 2 / 3 * expected_pip,
                                      np.sqrt(17.0)], rel=1e-12)


def test_the_rigs_spread_is_their_standard_deviation() -> None:
    a = np.zeros((2, 1, 3))
    b = np.ones((2, 1, 3))
    c = np.full((2, 1, 3), 5.0)
    c[1] = np.nan  # frame 1: only two rigs have it
    spread = rigs_spread([a, b, c])
    assert spread is not None
    assert spread[0] == pytest.approx(np.std([0, 1, 5], ddof=1))
    assert spread[1] == pytest.approx(np.std([0, 1], ddof=1))
    assert rigs_spread([a]) is None


@pytest.fixture(scope="module")
def plain_glove(example_rig: Rig) -> tuple[Rig, object]:
    """One finger, four sensors, exact rig, noise only: a short random motion."""
    rig = replace(example_rig, magnets_on=("index",))
    sim = simulate(rig, make_motion("random", 50.0, 4.0), SimulationOptions(noise_ut=0.5, seed=1))
    return rig, sim


def test_offline_and_live_sd_are_filled_finite_and_nan_where_failed(
        plain_glove: tuple[Rig, object]) -> None:
    rig, sim = plain_glove
    rec = sim.recording  # type: ignore[attr-defined]
    raw = rec.raw.copy()
    raw[20] = np.nan  # one frame without a reading
    rec = replace(rec, raw=raw)
    result = estimate_recording(rig, rec, EstimateOptions())
    assert result.sd_deg is not None and result.sd_deg.shape == (rec.n_frames, 1, 4)
    failed = result.status == FrameStatus.FAILED
    assert failed[20] and np.all(np.isnan(result.sd_deg[failed]))
    good = result.sd_deg[~failed]
    assert np.all(np.isfinite(good)) and np.all(good > 0)
    assert good[..., 2] == pytest.approx(2 / 3 * good[..., 1])
    est = StreamingEstimator(rig, rec.sensor_ids)
    poses = [est.feed(float(rec.t[f]), rec.raw[f]) for f in range(40)]
    assert poses[20].status == "failed" and poses[20].sd_deg is None
    for pose in poses[:20] + poses[21:]:
        assert pose.sd_deg is not None and pose.sd_deg.shape == (1, 4)
        assert np.all(np.isfinite(pose.sd_deg)) and np.all(pose.sd_deg > 0)


# ---- coverage of the truth (accuracy tier) ---------------------------------------------------

COVERAGE = (0.88, 0.99)  # at ±2 sd over MCP, PIP and ab/adduction
MEDIAN_SD_DEG = 4.5  # over every angle of the judged frames, DIP included


def coverage(truth: FloatArray, angles: FloatArray, sd: FloatArray) -> float:
    """Share of the judged frames' angles (F, K, 4 degrees; sd NaN where not judged) whose
    error is within ±2 sd, over θ_MCP, θ_PIP, φ_MCP."""
    cols = [0, 1, 3]
    judged = np.all(np.isfinite(sd), axis=(1, 2))
    error = np.abs(angles[judged] - truth[judged])[..., cols]
    return float(np.mean(error <= 2.0 * sd[judged][..., cols]))


def live_coverage(rig: Rig, rec: object, truth: FloatArray, **kwargs: object
                  ) -> tuple[float, float]:
    """Coverage (coverage()) of the live estimator fed the recording, and its median sd (°)."""
    est = StreamingEstimator(rig, rec.sensor_ids, **kwargs)  # type: ignore[attr-defined, arg-type]
    angles, sds = [], []
    for f in range(rec.n_frames):  # type: ignore[attr-defined]
        pose = est.feed(float(rec.t[f]), rec.raw[f])  # type: ignore[attr-defined]
        angles.append(pose.angles_deg)
        sds.append(np.full((len(est.fingers), 4), np.nan) if pose.sd_deg is None
                   else pose.sd_deg)
    sd = np.array(sds)
    return coverage(truth, np.array(angles), sd), float(np.nanmedian(sd))


@pytest.mark.accuracy
@pytest.mark.parametrize("name", ["4/8-still"])
def test_the_sd_covers_the_truth_on_simulated_gloves(name: str) -> None:
    """bench/pipeline.py's glove (seed 7: not one the constants were chosen on), calibrated
    with the glide, offline and live. Not 1/4: one finger's sd is wider than it need be (its
    ±2 sd cover 100 % of a simulated glove's frames, median 5.6°;
    docs/notes/2026-12-24-uncertainty.md)."""
    takes = make_takes(scenario(name), 7, 30.0, glide=True)
    fit = takes.glide_fit or takes.fit
    rec, truth = takes.test.recording, takes.test.truth.angles
    result = estimate_recording(takes.measured_rig, rec, EstimateOptions(), iron=takes.iron,
                                fit=fit)
    assert result.sd_deg is not None
    offline = coverage(truth, result.poses().angles, result.sd_deg)
    live, live_sd = live_coverage(takes.measured_rig, rec, truth, iron=takes.iron, fit=fit)
    # this glove's errors are smaller than the shared gloves' the constants were chosen on, and
    # its ±2 sd cover all but a few frames (offline 99.96 %): held to the lower end, and to a
    # median sd no wider than the shared gloves' (3.4–4.0°), so that a uselessly wide sd fails
    assert offline >= COVERAGE[0] and live >= COVERAGE[0], (offline, live)
    judged = np.isfinite(result.sd_deg)
    assert float(np.median(result.sd_deg[judged])) <= MEDIAN_SD_DEG
    assert live_sd <= MEDIAN_SD_DEG, live_sd


@pytest.mark.accuracy
@pytest.mark.parametrize("name", ["real4x8-5", "real4-2"])
def test_the_sd_covers_the_truth_on_held_out_shared_gloves(shared_data: Path, name: str) -> None:
    """Two of the shared gloves the constants were not chosen on, calibrated as the command
    line does by default (the gesture, no glide), offline."""
    folder = shared_data / "gloves" / name
    rig = load_rig(folder / "rig.json")
    iron, _ = iron_from_figure8(read_recording(folder / "figure8.csv", rig), rig)
    fit = calibrate_fit(rig, read_recording(folder / "gesture.csv", rig), iron)
    result = estimate_recording(rig, read_recording(folder / "test.csv", rig), EstimateOptions(),
                                iron=iron, fit=fit)
    assert result.sd_deg is not None
    truth = read_poses(folder / "truth.csv").angles
    got = coverage(truth, result.poses().angles, result.sd_deg)
    assert COVERAGE[0] <= got <= COVERAGE[1], got
