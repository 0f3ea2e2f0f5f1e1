"""Rig refinement on the recording being estimated.

The fitting gesture bends only the knuckles, so it cannot split a finger's length between its
bones, and those splits decide the field of a curled finger: in a fist the magnets pass 3–4 cm
from the sensors, where a millimetre is several µT. A recording with PIP flexion carries that
information. With several magnets and at least twice as many readings as unknowns, the states
the tracker found are a good start (median error about 1°), so a bundle adjustment over a
subset of the recording's frames — the states held near the tracker's (σ 3°), the rig around
the fit (its priors) — refines the rig, and the recording is estimated again; twice.

The readings are taken relative to each sensor's rest reading (the fit's rest-anchored
background), so the model is compared as the change from the open hand and the background
follows the refined rig instead of being fixed by the old one.
bench/pipeline.py, 4 fingers / 8 sensors, seeds 0–5: 2.71° → 2.11° mean.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from estimator.calibration.gesture import FitCalibration
from estimator.calibration.selfcal import default_priors, self_calibrate
from estimator.model import Geometry, compiled_model, predict_readings
from estimator.solver import EstimateOptions, EstimateResult, estimate_sequence
from estimator.solver.noise import estimate_noise
from estimator.solver.sequence import Progress
from estimator.timing import stage

FloatArray = NDArray[np.float64]
ROUNDS = 2
FRAMES = 300  # frames per bundle adjustment, evenly spread over the recording
MIN_FRAMES = 50  # estimated frames below which a recording carries too little to refine on
STATE_SD_DEG = 3.0


@dataclass(frozen=True)
class Refined:
    """The last estimate, a line for the user (empty when the rig was not refined) and the
    refined geometry (None when it was not)."""

    result: EstimateResult
    message: str
    geometry: Geometry | None = None


def applies(geom: Geometry, fit: FitCalibration | None) -> bool:
    """Several magnets, a self-calibrated rest-anchored fit, and readings ≥ 2 × unknowns."""
    return (fit is not None and fit.method == "selfcal" and fit.sensor_background == "rest"
            and geom.n_fingers > 1 and geom.n_sensors >= 2 * geom.n_fingers)


def refine_rig(geom: Geometry, t: FloatArray, y: FloatArray, mask: NDArray[np.bool_],
               first: EstimateResult, options: EstimateOptions,
               progress: Progress | None = None,
               with_bounds: tuple[FloatArray, NDArray[np.uint8]] | None = None,
               exclude: NDArray[np.bool_] | None = None) -> Refined:
    """Refine the rig on this recording and estimate it again, ROUNDS times.

    y (F, 3N) µT with the fit's rest-anchored background removed, mask (F, 3N); first: the
    estimate on the fitted rig; with_bounds: y and the solver's mask with the clipped axes as
    bounds (frontend.Measurements.for_solver) for the estimates (the bundle uses readings
    only); exclude (F,) or None: frames the bundle must not learn from (a magnetic
    disturbance: a rig bent to explain steel is wrong everywhere else). Each round reports
    one pass over the frames to `progress`. With fewer than MIN_FRAMES estimated frames the
    first estimate is kept (message empty)."""
    n, k = t.shape[0], geom.n_fingers
    estimated = np.all(np.isfinite(first.states), axis=(1, 2))
    if exclude is not None:
        estimated &= ~exclude
    if int(np.sum(estimated)) < MIN_FRAMES:
        if progress is not None:
            progress(ROUNDS * n)
        return Refined(first, "")
    shape = (n, geom.n_sensors, 3)
    usable = mask.reshape(shape)
    solver_y, kinds = with_bounds or (y, mask.astype(np.uint8))
    rest = predict_readings(geom, np.zeros((k, 3)), options.model).reshape(1, -1)
    relative = y.reshape(shape) - rest.reshape(1, -1, 3)  # change from rest
    solver_relative = solver_y - rest
    noise = options.noise_ut or estimate_noise(y, mask)
    sd = np.radians(STATE_SD_DEG)
    priors = replace(default_priors(k), mcp_rad=sd, pip_rad=sd, abd_rad=sd)
    candidates = np.arange(n) if exclude is None else np.flatnonzero(~exclude)
    used = candidates[np.unique(np.linspace(0, len(candidates) - 1,
                                            min(len(candidates), FRAMES)).astype(int))]
    result, residuals = first, [float(np.nanmean(first.residual_ut))]
    for done in range(1, ROUNDS + 1):
        solved = np.all(np.isfinite(result.states[used]), axis=(1, 2))
        frames = used[solved]
        states = result.states[frames]
        with stage("rig refinement (bundle)"):
            cal = self_calibrate(geom, relative[frames], usable[frames], states, np.zeros(3),
                                 noise, priors, options.model, state_mean=states, anchored=True,
                                 bounds=(geom.lower, geom.upper))
        geom = cal.correction.apply(geom)
        readings = solver_relative + predict_readings(geom, np.zeros((k, 3)),
                                                      options.model).reshape(1, -1)
        # an estimate before the last only seeds the next bundle: repaired only in the last
        last = options if done == ROUNDS else replace(options, repair=False)
        result = estimate_sequence(compiled_model(geom, options.model), list(geom.fingers), t,
                                   np.ascontiguousarray(np.where(kinds > 0, readings, 0.0)),
                                   kinds, last, progress)
        residuals.append(float(np.nanmean(result.residual_ut)))
    steps = " → ".join(f"{r:.2f}" for r in residuals)
    return Refined(result, f"rig refined on this recording ({ROUNDS} rounds; "
                           f"mean residual {steps} µT)", geom)
