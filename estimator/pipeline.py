"""From a recording to poses: the front end shared with the live path (estimator.frontend:
fingers and sensors, masks, calibrations, background, noise level), then the offline solve:
the estimated background field where it applies, the smoother, the rig refined on the
recording, the consensus of a fit's alternative rigs and the misfit judgement.

The entry point shared by the command line and the server.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.calibration import refine as rig_refinement
from estimator.calibration.gesture import FitCalibration
from estimator.calibration.iron import IronCalibration
from estimator.consensus import consensus
from estimator.disturbance import disturbed_frames, widened
from estimator.frontend import BackgroundChoice, BackgroundMode, front_end
from estimator.io.recording import Recording
from estimator.misfit import Misfit, magnet_field_rms, misfit
from estimator.model import Geometry, compiled_model, thesis_bounded, uniform_basis
from estimator.rig import Rig
from estimator.solver import EstimateOptions, EstimateResult, estimate_sequence
from estimator.solver.noise import estimate_noise
from estimator.solver.result import UNJUDGED, FrameStatus
from estimator.solver.sequence import Progress
from estimator.timing import stage
from estimator.uncertainty import (
    OFFLINE,
    SdInputs,
    frames_sd,
    open_hand,
    priors,
    rigs_spread,
    sd_inputs,
)
from estimator.uniform import complement, fit_field, smooth_field

FloatArray = NDArray[np.float64]
#: In 'auto' without an IMU, the estimated field replaces the rest background only when the
#: rest background leaves this many times the residual (a turned hand: ten times or more).
TURNING_RESIDUAL_RATIO = 2.0
#: frames solved to bound what an estimated field could leave (_field_floor)
FLOOR_FRAMES = 200


def estimate_recording(rig: Rig, rec: Recording, options: EstimateOptions,
                       fingers: list[str] | None = None, sensors: list[str] | None = None,
                       iron: IronCalibration | None = None, fit: FitCalibration | None = None,
                       progress: Progress | None = None,
                       background: BackgroundChoice = "auto",
                       refine: bool = True) -> EstimateResult:
    """Poses of the chosen fingers (default all magnet-wearing) from the chosen sensors; with a
    fit, on the fitted rig. Readings become the solver's input through the front end shared
    with the live path (estimator.frontend: corrections, background, noise level); the
    uniform background field is handled as `background` says (estimator.frontend.
    resolve_background, estimator.uniform); the result's `background` and `message` tell
    which and why. With
    `refine`, where it applies (estimator.calibration.refine), the rig is refined on this
    recording and the result's `refined` says so. A fit with alternative rigs (four fingers
    on four sensors) is estimated on each, and the poses are their median
    (estimator.consensus). Each judged frame's angles get their sd (estimator.uncertainty)."""
    result, judged, inputs = estimate_with_inputs(rig, rec, options, fingers, sensors, iron,
                                                  fit, progress, background, refine)
    result.sd_deg = frames_sd(judged, inputs, OFFLINE, len(result.fingers))
    return result


def estimate_with_inputs(rig: Rig, rec: Recording, options: EstimateOptions,
                         fingers: list[str] | None = None, sensors: list[str] | None = None,
                         iron: IronCalibration | None = None, fit: FitCalibration | None = None,
                         progress: Progress | None = None,
                         background: BackgroundChoice = "auto", refine: bool = True
                         ) -> tuple[EstimateResult, NDArray[np.bool_], SdInputs]:
    """estimate_recording without the sd: the result, its judged frames (F,) (solved, status
    not in UNJUDGED) and what their sd is made from (estimator.uncertainty.SdInputs), so that
    bench/uncertainty.py can choose the constants on the same solves."""
    options = options.validate()
    fits = [fit] if fit is None else [fit, *fit.alternatives]
    share = _share(progress, len(fits))
    runs = [_estimate_on(rig, rec, options, fingers, sensors, iron,
                         f if f is None else replace(f, alternatives=()), share, background, refine)
            for f in fits]
    result, model, y, mask, geom = runs[0]
    if len(runs) > 1:
        result = consensus([r[0] for r in runs], model, y, mask)
    _judge_fit(result, model, y, mask, options)
    states = np.where(np.isin(result.status, list(UNJUDGED))[:, None, None], np.nan,
                      result.states)
    judged, inputs = sd_inputs(
        model, states, mask, options.noise_ut or estimate_noise(y, mask), result.residual_ut,
        priors(model, options), uniform_basis(geom) if result.background == "estimated" else None,
        rigs_spread([r[0].states for r in runs]),
        open_hand(model) if fit is not None and fit.sensor_background == "rest" else None)
    return result, judged, inputs


def _estimate_on(rig: Rig, rec: Recording, options: EstimateOptions, fingers: list[str] | None,
                 sensors: list[str] | None, iron: IronCalibration | None,
                 fit: FitCalibration | None, progress: Progress | None,
                 background: BackgroundChoice, refine: bool
                 ) -> tuple[EstimateResult, _core.Model, FloatArray, NDArray[np.bool_], Geometry]:
    """estimate_recording on one rig, before its misfit judgement: the result, and the model,
    calibrated readings (F, 3N) and usable mask (F, 3N) it is judged on, and its geometry."""
    front = front_end(rig, options, fingers, sensors, iron, fit, background,
                      quaternions=rec.quaternions is not None, live=False)
    geom, model, mode, reason = front.geometry, front.model, front.background, front.message
    options = replace(options, noise_ut=front.noise_ut)
    with stage("calibrations applied"):
        readings = front.recording(rec)
    n = rec.n_frames
    y, solver_y, kinds, mask = readings.y, readings.solver_y, readings.kinds, readings.mask
    compare = background == "auto"
    refining = refine and rig_refinement.applies(geom, fit)
    passes = (3 if compare else 2) if mode == "estimated" else 1
    share = _share(progress, passes + (rig_refinement.ROUNDS if refining else 0))
    if mode == "estimated":
        result, mode, reason = _with_estimated_field(geom, model, rec.t, y, mask, options,
                                                     share, compare, reason, fit,
                                                     (solver_y, kinds))
    else:
        result = estimate_sequence(model, list(geom.fingers), rec.t, solver_y, kinds, options,
                                   share)
    refined = ""
    if refining and mode != "estimated":  # an estimated field was fitted with the old rig
        done = rig_refinement.refine_rig(geom, rec.t, y, mask, result, options, share,
                                         (solver_y, kinds),
                                         exclude=_disturbed(result, model, y, mask, options)[0])
        result, refined = done.result, done.message
    elif refining and share is not None:
        share(rig_refinement.ROUNDS * n)  # the skipped rounds' share
    result.background = mode
    result.message = reason
    result.refined = refined
    return result, model, y, mask, geom


def _disturbed(result: EstimateResult, model: _core.Model, y: FloatArray,
               mask: NDArray[np.bool_], options: EstimateOptions
               ) -> tuple[NDArray[np.bool_], FloatArray, float]:
    """(F,) the solved frames estimator.disturbance flags in `result`; the magnets' RMS field
    per reading at its poses (F,) µT (NaN where not solved); the noise σ (µT)."""
    n = result.n_frames
    noise = options.noise_ut or estimate_noise(y, mask)
    field = magnet_field_rms(model, result.states.reshape(n, -1), mask)
    solved = result.status != FrameStatus.FAILED
    field[~solved] = np.nan
    return disturbed_frames(result.t, result.residual_ut, noise, field) & solved, field, noise


def _judge_fit(result: EstimateResult, model: _core.Model, y: FloatArray,
               mask: NDArray[np.bool_], options: EstimateOptions) -> None:
    """Set the result's disturbed frames (status DISTURBED: estimator.disturbance, the live
    detector's steps over the whole series, widened by the smoother's reach), then its misfit
    frames among the others (status MISFIT) and the culprit (estimator.misfit). A disturbance
    is a stretch the calibration is not to blame for: its frames do not count towards the
    misfit judgement."""
    n = result.n_frames
    disturbed, field, noise = _disturbed(result, model, y, mask, options)
    solved = result.status != FrameStatus.FAILED
    disturbed = widened(result.t, disturbed) & solved  # the smoother's reach around it
    judged = ~disturbed
    found = misfit(result.residual_ut[judged], noise, field[judged]) if judged.any() \
        else Misfit(np.zeros(0, dtype=bool), "", 0.0)
    frames = np.zeros(n, dtype=bool)
    frames[judged] = found.frames
    frames &= solved
    result.status[disturbed] = FrameStatus.DISTURBED
    result.status[frames] = FrameStatus.MISFIT
    result.misfit = frames
    result.misfit_culprit = found.culprit


def _with_estimated_field(geom: Geometry, model: _core.Model, t: FloatArray, y: FloatArray,
                          mask: NDArray[np.bool_], options: EstimateOptions,
                          progress: Progress | None, compare: bool, reason: str,
                          fit: FitCalibration | None,
                          with_bounds: tuple[FloatArray, NDArray[np.uint8]] | None = None
                          ) -> tuple[EstimateResult, BackgroundMode, str]:
    """Estimate with the uniform field estimated; with `compare`, keep the static background
    (the fit's: 'static'; without a fit nothing is removed: 'none') unless it leaves
    TURNING_RESIDUAL_RATIO times the residual. A still hand's rest background is known better
    than a field estimated along with the poses, which also soaks up calibration errors. The
    static pass runs first: when its residual is already below that ratio times what noise
    alone leaves with the field estimated, or times what a field fitted to each frame leaves on
    a sample of frames (_field_floor), the other two passes cannot win and are skipped.
    with_bounds: y and the solver's mask with the clipped axes as bounds
    (estimator.frontend.Measurements.for_solver) for the static pass; the estimated field's
    passes use readings only."""
    fingers = list(geom.fingers)
    kept = "the fit's rest background" if fit else "no background removed"
    kept_mode: BackgroundMode = "static" if fit else "none"  # the mode of the static pass
    static = None
    r_static = np.inf
    if compare:
        sigma = options.noise_ut or estimate_noise(y, mask)  # what the static pass would find
        static_y, kinds = with_bounds or (y, mask.astype(np.uint8))
        static = estimate_sequence(model, fingers, t, static_y, kinds,
                                   replace(options, noise_ut=sigma), progress)
        r_static = float(np.nanmean(static.residual_ut))
        m, p = 3 * geom.n_sensors, 3 * geom.n_fingers
        floor = sigma * np.sqrt((m - p - 3) / m)
        if r_static <= TURNING_RESIDUAL_RATIO * floor:
            if progress is not None:
                progress(2 * len(t))  # the skipped passes' share
            return static, kept_mode, (f"no IMU; the hand kept still: {kept} leaves "
                                      f"{r_static:.2f} µT, near the noise ({sigma:.2f} µT)")
        r_best = _field_floor(geom, y, mask, static, options)
        if r_static <= TURNING_RESIDUAL_RATIO * r_best:
            if progress is not None:
                progress(2 * len(t))  # the skipped passes' share
            return static, kept_mode, (f"no IMU; the hand kept still: {kept} explains the "
                                      f"readings as well as an estimated field could "
                                      f"({r_static:.2f} against at least {r_best:.2f} µT)")
    # a uniform field estimated along with the poses and hyperextension near straight are
    # hardly told apart: the estimated-field passes keep the thesis' bounds (test_uniform's
    # turning hand: 2.4°; 3.1° with the wide bounds and any prior below straight, σ 1–4°)
    geom = thesis_bounded(geom)
    model = compiled_model(geom, options.model)
    field = _estimated_field(geom, model, t, y, mask, options, progress)
    removed = np.ascontiguousarray(y - field @ uniform_basis(geom).T)
    if static is None:
        estimated = estimate_sequence(model, fingers, t, removed, mask.astype(np.uint8), options,
                                      progress)
        return estimated, "estimated", reason
    # compared unrepaired (a turning hand leaves 10–20× the residual, a still one about 1×, and
    # the repair moves a mean residual by a few per cent); repaired only if it is kept
    plain = replace(options, repair=False)
    estimated = estimate_sequence(model, fingers, t, removed, mask.astype(np.uint8), plain)
    r_est = float(np.nanmean(estimated.residual_ut))
    if r_static > TURNING_RESIDUAL_RATIO * r_est:
        if options.repair:
            estimated = estimate_sequence(model, fingers, t, removed, mask.astype(np.uint8),
                                          options, progress)
        elif progress is not None:
            progress(len(t))
        return estimated, "estimated", (f"{reason}; the field turned (residual {r_est:.2f} µT "
                                        f"against {r_static:.2f} µT with the rest background)")
    if progress is not None:
        progress(len(t))  # the kept static pass stands for the last one
    return static, kept_mode, (f"no IMU; the hand kept still: {kept} explains the readings as "
                              f"well as an estimated field ({r_static:.2f} against "
                              f"{r_est:.2f} µT)")


def _field_floor(geom: Geometry, y: FloatArray, mask: NDArray[np.bool_], static: EstimateResult,
                 options: EstimateOptions) -> float:
    """About the least mean residual per reading (µT) an estimated field can leave: on up to
    FLOOR_FRAMES frames spread over the recording, each solved alone with its field projected
    out, from the static pass's states. Without the motion prior and with a field of its own
    per frame, a frame fits at least as well as the estimated pass can make it (inf when no
    frame has every reading)."""
    q = complement(geom)
    projected = compiled_model(geom, options.model)
    projected.set_projection(q)
    flat = static.states.reshape(len(static.t), -1)
    usable = np.all(mask, axis=1) & np.all(np.isfinite(flat), axis=1)
    frames = np.flatnonzero(usable)
    if frames.size == 0:
        return float("inf")
    frames = frames[np.unique(np.linspace(0, frames.size - 1, min(frames.size, FLOOR_FRAMES))
                              .astype(int))]
    ones = np.ones(q.shape[0], dtype=np.uint8)
    left = []
    for i in frames:
        _, _, cost = projected.solve_frame(np.ascontiguousarray(q @ y[i]), ones,
                                           np.ascontiguousarray(flat[i]), 1.0, options.max_iter)
        left.append(np.sqrt(cost / q.shape[1]))
    return float(np.mean(left))


def _estimated_field(geom: Geometry, model: _core.Model, t: FloatArray, y: FloatArray,
                     mask: NDArray[np.bool_], options: EstimateOptions,
                     progress: Progress | None) -> FloatArray:
    """The slowly varying uniform field (F, 3) µT, hand frame, beyond what was already removed:
    a first pass with the field projected out, the field fitted to its residuals and smoothed
    (estimator.uniform)."""
    q = complement(geom)
    projected = compiled_model(geom, options.model)
    projected.set_projection(q)
    complete = np.all(mask, axis=1)  # a projected reading needs every reading of the frame
    first = estimate_sequence(projected, list(geom.fingers), t, y @ q.T,
                              np.repeat(complete[:, None], q.shape[0], axis=1).astype(np.uint8),
                              options, progress)
    solved = np.all(np.isfinite(first.states), axis=(1, 2))
    states = np.where(solved[:, None, None], first.states, 0.0).reshape(len(t), -1)
    residual = np.where(mask, y - model.predict(np.ascontiguousarray(states)), 0.0)
    basis = uniform_basis(geom)
    field, ok = fit_field(basis, residual, mask)
    return smooth_field(t, field, ok & solved)


def _share(progress: Progress | None, passes: int) -> Progress | None:
    """A progress callback for one of `passes` passes over the frames."""
    if progress is None or passes == 1:
        return progress
    carried = [0]

    def report(n: int) -> None:
        carried[0] += n
        progress(carried[0] // passes)
        carried[0] %= passes
    return report
