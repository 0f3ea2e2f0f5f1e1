"""The rig the live view runs on: the fit's, refined on the tendon glide as on a session.

Offline, every recording refines the rig on its own frames before its final estimate
(estimator.calibration.refine): with two or more fingers bent the fit's rig leaves the model
error that credits one finger's flexion to another. The live filter cannot wait for the
recording, but the tendon glide is there before the first live frame, and it shows the curled
poses: the same refinement on the glide (the fit's rig, its tracked poses held near σ 3°)
gives the live filter most of what the recording's refinement gives the offline one.

Chosen on bench/live.py's gloves (sample-real4x8, 4/8-still seeds 0, 1, 3, 4, 4/8-clinical
seeds 0, 1): live 2.94° → 2.54° mean (sample-real4x8 3.59° → 2.67°, its two-finger phase
11.9° → 2.0°; the clinical gloves, already near 2°, 0.1° worse). The offline pipeline keeps the
fit's own rig: started from the glide's, the recording's refinement was no better
(1.77° → 1.88° on the same gloves).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from estimator.calibration import refine
from estimator.calibration.gesture import FitCalibration, fingers_of, triple
from estimator.calibration.iron import IronCalibration
from estimator.frontend import front_end
from estimator.io.recording import Recording
from estimator.model import predict_readings
from estimator.rig import Rig
from estimator.solver import EstimateOptions, estimate_sequence
from estimator.solver.options import CALIBRATION_ABANDON_ITER

#: the glide's estimates only seed the bundle: no repair (it costs more than it changes there)
OPTIONS = EstimateOptions(repair=False, abandon_iter=CALIBRATION_ABANDON_ITER)


def live_fit(rig: Rig, fit: FitCalibration, glide: Recording, sensors: list[str],
             iron: IronCalibration | None) -> FitCalibration | None:
    """The fit with its rig refined on the glide (gain, hand dimensions, sensor positions and
    each sensor's rest-anchored background), for the live estimator; None where the
    refinement does not apply (one finger, fewer than two sensors per finger, a thesis fit)
    or the glide leaves too few estimated frames."""
    # the estimation front end on the fit's rig, the hand held still: its rest background
    front = front_end(rig, OPTIONS, sensors=sensors, iron=iron, fit=fit, background="static",
                      quaternions=False, live=False)
    geom = front.geometry
    if not refine.applies(geom, fit):
        return None
    readings = front.recording(glide)
    first = estimate_sequence(front.model, list(geom.fingers), glide.t, readings.solver_y,
                              readings.kinds, OPTIONS)
    done = refine.refine_rig(geom, glide.t, readings.y, readings.mask, first, OPTIONS,
                             with_bounds=(readings.solver_y, readings.kinds))
    better = done.geometry
    if better is None:
        return None
    k = geom.n_fingers
    # rest-anchored: each sensor's rest reading minus the model's open hand, now the refined one
    moved = (predict_readings(better, np.zeros((k, 3)), OPTIONS.model)
             - predict_readings(geom, np.zeros((k, 3)), OPTIONS.model)).reshape(-1, 3)
    backgrounds = dict(fit.sensor_background_ut)
    for i, sid in enumerate(geom.sensor_ids):
        backgrounds[sid] = fit.sensor_background_ut[sid] - moved[i]
    positions = {sid: triple(better.sensor_positions[i]) for i, sid in enumerate(geom.sensor_ids)}
    gain = fit.gain * float(np.mean(np.asarray(better.remanence) / np.asarray(geom.remanence)))
    return replace(fit, gain=gain, fingers=fingers_of(better), sensor_background_ut=backgrounds,
                   sensor_positions=positions, live=None,
                   extra={**fit.extra, "live_source": f"rig refined on the tendon glide "
                          f"{glide.source}: {done.message}"})

