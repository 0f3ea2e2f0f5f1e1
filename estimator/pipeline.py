"""From a recording to poses: select fingers and sensors, mask, calibrate, solve.

The entry point shared by the command line and the server.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimator.calibration.gesture import FitCalibration, apply_fit_to_rig, background_readings
from estimator.calibration.iron import IronCalibration, apply_iron
from estimator.io.recording import Recording
from estimator.model import Geometry, compiled_model, geometry, predict_readings
from estimator.rig import Rig
from estimator.solver import EstimateOptions, EstimateResult, estimate_sequence
from estimator.solver.sequence import Progress

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Measurements:
    """Calibrated readings y (F, N, 3) µT in sensor axes, and which are usable (F, N, 3)."""

    y: FloatArray
    usable: NDArray[np.bool_]


def usable_readings(rig: Rig, rec: Recording, sensor_ids: list[str]) -> NDArray[np.bool_]:
    """Present and not saturated (|value| below the sensor's range_uT)."""
    idx = [rec.sensor_ids.index(s) for s in sensor_ids]
    raw = rec.raw[:, idx]
    ok = np.isfinite(raw)
    for n, sid in enumerate(sensor_ids):
        limit = rig.sensors[rig.sensor_index(sid)].range_ut
        if limit is not None:
            ok[:, n] &= np.abs(np.nan_to_num(raw[:, n], nan=0.0)) < limit
    return ok


def measurements(rig: Rig, rec: Recording, geom: Geometry,
                 iron: IronCalibration | None = None, model: str = "cylinder",
                 background: FloatArray | None = None) -> Measurements:
    """What the solver compares with its model: calibrated readings, minus the background
    field (F, N, 3) µT in sensor axes when given, minus the field of magnet-wearing fingers
    that are not estimated (held at the open-hand pose)."""
    sensors = list(geom.sensor_ids)
    idx = [rec.sensor_ids.index(s) for s in sensors]
    raw = rec.raw[:, idx]
    usable = usable_readings(rig, rec, sensors)
    if iron is not None:
        y, usable = apply_iron(raw, usable, sensors, iron)
    else:
        y = np.where(usable, raw, 0.0)
    if background is not None:
        y = y - background
    others = [f for f in rig.magnets_on if f not in geom.fingers]
    if others:
        fixed = geometry(rig, others, sensors)
        y = y - predict_readings(fixed, np.zeros((len(others), 3)),
                                 "dipole" if model == "dipole" else "cylinder")
    return Measurements(y, usable)


def estimate_recording(rig: Rig, rec: Recording, options: EstimateOptions,
                       fingers: list[str] | None = None, sensors: list[str] | None = None,
                       iron: IronCalibration | None = None, fit: FitCalibration | None = None,
                       progress: Progress | None = None) -> EstimateResult:
    """Poses of the chosen fingers (default all magnet-wearing) from the chosen sensors; with a
    fit, on the fitted rig with its background removed (IMU-turned when there are quaternions)."""
    options = options.validate()
    background = None
    if fit is not None:
        rig = apply_fit_to_rig(rig, fit)
    geom = geometry(rig, fingers, sensors)
    if fit is not None:
        background = background_readings(geom, rec, fit)
    meas = measurements(rig, rec, geom, iron, options.model, background)
    model = compiled_model(geom, options.model)
    n = rec.n_frames
    return estimate_sequence(model, list(geom.fingers), rec.t, meas.y.reshape(n, -1),
                             meas.usable.reshape(n, -1).astype(np.uint8), options, progress)
