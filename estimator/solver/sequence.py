"""Estimate a whole sequence of frames: the compiled tracker in blocks, or the thesis' methods."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.solver.noise import estimate_noise
from estimator.solver.options import EstimateOptions
from estimator.solver.repair import RepairSettings, repair
from estimator.solver.result import EstimateResult, FrameStatus
from estimator.solver.rows import READING, readings_only, residuals
from estimator.solver.thesis import solve_thesis
from estimator.timing import stage

FloatArray = NDArray[np.float64]
Progress = Callable[[int], None]


def nominal_step(t: FloatArray) -> float:
    """The typical frame interval (s); 1/50 s when there is only one frame."""
    return float(np.median(np.diff(t))) if t.shape[0] > 1 else 0.02


def make_tracker(model: _core.Model, options: EstimateOptions, dt: float) -> _core.Tracker:
    """A compiled tracker configured from the options (angles in rad)."""
    assert options.noise_ut is not None, "estimate_sequence resolves the noise level"
    tracker = _core.Tracker(
        model, 0 if options.prior == "none" else 1, options.noise_ut, options.accel_psd,
        np.radians(options.init_sigma_deg), np.radians(options.init_rate_sigma_dps),
        options.reseed_chi, options.reseed_gain, dt, options.max_iter, options.seeds(),
        np.radians(options.max_sigma_deg), np.radians(options.max_rate_sigma_dps))
    tracker.reseed_floor_ut = options.reseed_floor_ut
    tracker.abandon_iter = options.abandon_iter
    tracker.reseed_cooldown = round(options.cooldown_s(model.n_out, 3 * model.n_fingers) / dt)
    sd, yield_, wide = options.pose_prior(model.n_fingers)
    tracker.set_pose_prior(np.zeros(sd.size), sd, yield_, wide)
    return tracker


def estimate_sequence(model: _core.Model, fingers: list[str], t: FloatArray, y: FloatArray,
                      mask: NDArray[np.uint8], options: EstimateOptions,
                      progress: Progress | None = None) -> EstimateResult:
    """Estimate the finger states of every frame.

    model: the compiled model of the K fingers and N sensors; t (F,) s;
    y (F, 3N) calibrated readings with the background removed (µT, sensor axes);
    mask (F, 3N) what each row is (estimator.solver.rows): 1 where a reading is usable, 2 or 3
    where a clipped axis says the field is at least or at most y there, else 0.
    """
    options = options.validate()
    n_frames, k = t.shape[0], model.n_fingers
    y = np.ascontiguousarray(np.where(mask.astype(bool), y, 0.0), dtype=float)
    mask = np.ascontiguousarray(mask, dtype=np.uint8)
    t = np.ascontiguousarray(t, dtype=float)
    if options.noise_ut is None:
        options = replace(options, noise_ut=estimate_noise(y, mask == READING))
    if options.method != "lm":  # the thesis' methods know readings only
        mask = readings_only(mask)
        states, status, cost = solve_thesis(model, y, mask, options, progress)
        reseeded = np.zeros(n_frames, dtype=bool)
    else:
        states, status, cost, reseeded = _track(model, t, y, mask, options, progress)
    n_valid = np.sum(mask == READING, axis=1)
    residual = np.sqrt(cost / np.maximum(n_valid, 1))
    failed = status == FrameStatus.FAILED
    states = states.reshape(n_frames, k, 3)
    states[failed] = np.nan
    residual[failed] = np.nan
    return EstimateResult(t, list(fingers), states, status, residual, reseeded)


def _track(model: _core.Model, t: FloatArray, y: FloatArray, mask: NDArray[np.uint8],
           options: EstimateOptions, progress: Progress | None
           ) -> tuple[FloatArray, NDArray[np.int8], FloatArray, NDArray[np.bool_]]:
    """The compiled tracker over blocks; the smoother looks ahead past each block's end."""
    n_frames = t.shape[0]
    tracker = make_tracker(model, options, nominal_step(t))
    smooth = options.prior == "smoother"
    parts: list[tuple[FloatArray, NDArray[np.int8], FloatArray, NDArray[np.int8]]] = []
    start = 0
    with stage("tracking"):
        while start < n_frames:
            end = min(n_frames, start + options.block)
            stop = min(n_frames, end + options.lookahead) if smooth else end
            states, status, cost, _, reseeded = tracker.run(
                y[start:stop], mask[start:stop], t[start:stop], smooth, end - start)
            n = end - start
            parts.append((states[:n], status[:n], cost[:n], reseeded[:n]))
            if progress is not None:
                progress(n)
            start = end
    states_all = np.concatenate([p[0] for p in parts])
    if smooth and options.repair:
        with stage("repair"):
            states_all, _ = repair(model, tracker, t, y, mask, states_all, options.seeds(),
                                   RepairSettings(strongest=options.repair_strongest),
                                   options.pose_prior(model.n_fingers))
    if smooth:
        # the smoothed states changed: recompute their residuals
        predicted = model.predict(np.ascontiguousarray(states_all))
        cost_all = np.sum(residuals(y, predicted, mask) ** 2, axis=1)
    else:
        cost_all = np.concatenate([p[2] for p in parts])
    return (states_all, np.concatenate([p[1] for p in parts]), cost_all,
            np.concatenate([p[3] for p in parts]).astype(bool))
