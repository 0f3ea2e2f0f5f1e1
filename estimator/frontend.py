"""The estimation front end, shared by the offline and the live path: from raw readings, a rig
and its calibrations to what the solver compares with its model.

`front_end` prepares it once for a choice of fingers and sensors: the fit's corrected rig
(estimator.calibration.gesture.apply_fit_to_rig), the geometry (without a fit, within the
thesis' bounds), the compiled model, the per-frame corrections (saturation mask, iron, the
field of the magnet-wearing fingers that are not estimated), the thesis' scale factors, the
background mode and the noise level. `FrontEnd.readings` then turns raw readings, a whole
recording (estimator.pipeline) or one frame (estimator.streaming), into the solver's input:
the same computation on both paths, so a live frame gets what the offline path gets.

Background modes (resolve_background): 'imu' removes the fit's world field turned into the
hand frame by each frame's quaternion (a frame without one gets the rest background);
'estimated' (offline only: it needs the whole recording) removes the fit's rest background and
estimates the rest of the uniform field along with the poses (estimator.uniform); 'static'
removes the fit's rest background; 'none' removes nothing, which is what every mode but
'estimated' does without a fit, and is reported as such on both paths.

Noise level (known_noise): the options' noise_ut; else, where the recording is at hand
(offline), each solve estimates σ from its own readings (estimator.solver.noise); else (live)
the fit's 'noise_uT' (its gesture's readings: same glove, same sensors); else the live
estimator estimates it from its first frames. The recording's own readings come before the
fit's: offline with the fit's σ, sample-real4x8 went 1.95° → 2.01°; live from its first frames
instead of the fit's σ, 2.29° → 2.52°.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from estimator import _core
from estimator.calibration.gesture import FitCalibration, apply_fit_to_rig
from estimator.calibration.iron import IronCalibration, apply_iron
from estimator.errors import InputError
from estimator.io.recording import Recording
from estimator.model import Geometry, compiled_model, geometry, predict_readings, thesis_bounded
from estimator.rig import Rig
from estimator.solver.options import EstimateOptions
from estimator.solver.rows import READING, UNUSED, row_kinds
from estimator.uniform import overdetermined

FloatArray = NDArray[np.float64]
#: the modes in use; each path is asked for one of its choices ('none' comes out of either
#: without a fit)
BackgroundMode = Literal["auto", "imu", "estimated", "static", "none"]
BackgroundChoice = Literal["auto", "imu", "estimated", "static"]
LiveBackground = Literal["auto", "imu", "static", "none"]
BACKGROUND_MODES: tuple[BackgroundChoice, ...] = ("auto", "imu", "estimated", "static")
LIVE_BACKGROUNDS: tuple[LiveBackground, ...] = ("auto", "imu", "static", "none")
NO_FIT = "no fit: no background removed"


@dataclass(frozen=True)
class Measurements:
    """Calibrated readings y (F, N, 3) µT in sensor axes, and which are usable (F, N, 3);
    y is 0 where not usable. clipped (F, N, 3): +1 or −1 where an axis is not usable because
    it saturated: the field there is at least (or at most) `bound` (F, N, 3) µT; else 0."""

    y: FloatArray
    usable: NDArray[np.bool_]
    clipped: NDArray[np.int8] | None = None
    bound: FloatArray | None = None

    def for_solver(self) -> tuple[FloatArray, NDArray[np.uint8]]:
        """y and the solver's mask (F, 3N) with the clipped axes as bounds
        (estimator.solver.rows)."""
        n = self.y.shape[0]
        if self.clipped is None or self.bound is None:
            return self.y.reshape(n, -1), self.usable.reshape(n, -1).astype(np.uint8)
        y = np.where(self.clipped != 0, self.bound, self.y)
        return y.reshape(n, -1), row_kinds(self.usable, self.clipped).reshape(n, -1)


def range_limits(rig: Rig, sensor_ids: Sequence[str]) -> FloatArray:
    """Each named sensor's range_uT (N,), inf where the rig gives none."""
    ranges = [rig.sensors[rig.sensor_index(s)].range_ut for s in sensor_ids]
    return np.array([np.inf if r is None else r for r in ranges], dtype=float)


def usable_raw(raw: FloatArray, limits: FloatArray) -> NDArray[np.bool_]:
    """Present and not saturated: raw (F, N, 3) µT, limits (N,) µT → (F, N, 3)."""
    ok: NDArray[np.bool_] = np.isfinite(raw) & (np.abs(np.nan_to_num(raw, nan=0.0))
                                                < limits[:, None])
    return ok


def clipped_raw(raw: FloatArray, limits: FloatArray) -> NDArray[np.int8]:
    """+1 or −1 where a raw axis (F, N, 3) is at or past its sensor's range (N,) µT: the field
    there is at least (at most) the reading; else 0."""
    value = np.nan_to_num(raw, nan=0.0)
    over = np.isfinite(raw) & (np.abs(value) >= limits[:, None])
    return (np.sign(value) * over).astype(np.int8)


def usable_readings(rig: Rig, rec: Recording, sensor_ids: list[str]) -> NDArray[np.bool_]:
    """Present and not saturated (|value| below the sensor's range_uT)."""
    idx = [rec.sensor_ids.index(s) for s in sensor_ids]
    return usable_raw(rec.raw[:, idx], range_limits(rig, sensor_ids))


@dataclass(frozen=True)
class Corrections:
    """The per-frame steps from raw readings to what the solver compares with its model,
    prepared once for a geometry: saturation limits (N,) µT, the iron calibration, and the
    field (N, 3) µT in sensor axes of the magnet-wearing fingers that are not estimated (held
    open)."""

    sensor_ids: list[str]
    limits: FloatArray
    iron: IronCalibration | None
    others: FloatArray | None

    def apply(self, raw: FloatArray, background: FloatArray | None = None) -> Measurements:
        """Raw readings (F, N, 3) µT of `sensor_ids`, NaN = none → calibrated readings minus
        the background (F, N, 3) or (N, 3) µT when given, minus the other fingers' field."""
        usable = usable_raw(raw, self.limits)
        clipped = clipped_raw(raw, self.limits)
        if self.iron is not None:
            y, usable, clipped = apply_iron(raw, usable, self.sensor_ids, self.iron, clipped)
        else:
            y = np.where(usable | (clipped != 0), raw, 0.0)
        if background is not None:
            y = y - background
        if self.others is not None:
            y = y - self.others
        return Measurements(np.where(usable, y, 0.0), usable, clipped,
                            np.where(clipped != 0, y, 0.0))


def corrections(rig: Rig, geom: Geometry, iron: IronCalibration | None = None,
                model: str = "cylinder") -> Corrections:
    """The Corrections of the geometry's sensors on this rig."""
    sensors = list(geom.sensor_ids)
    others = [f for f in rig.magnets_on if f not in geom.fingers]
    field = None
    if others:
        fixed = geometry(rig, others, sensors)
        field = predict_readings(fixed, np.zeros((len(others), 3)),
                                 "dipole" if model == "dipole" else "cylinder")
    return Corrections(sensors, range_limits(rig, sensors), iron, field)


def measurements(rig: Rig, rec: Recording, geom: Geometry,
                 iron: IronCalibration | None = None, model: str = "cylinder",
                 background: FloatArray | None = None) -> Measurements:
    """What the solver compares with its model: calibrated readings, minus the background
    field (F, N, 3) µT in sensor axes when given, minus the field of magnet-wearing fingers
    that are not estimated (held at the open-hand pose)."""
    idx = [rec.sensor_ids.index(s) for s in geom.sensor_ids]
    return corrections(rig, geom, iron, model).apply(rec.raw[:, idx], background)


def sensor_scale(fit: FitCalibration | None, geom: Geometry) -> FloatArray | None:
    """The thesis' per-sensor, per-axis factors (3N,) of a fit that has them, else None."""
    if fit is None or not fit.sensor_scale:
        return None
    return np.concatenate([fit.sensor_scale.get(s, np.ones(3)) for s in geom.sensor_ids])


def scaled_for_solver(meas: Measurements, scale: FloatArray | None
                      ) -> tuple[FloatArray, FloatArray, NDArray[np.uint8]]:
    """y (F, 3N), y with the clipped axes' bounds and the solver's mask (Measurements.
    for_solver), times the thesis' per-axis factors (3N,) when given (a clipped axis whose
    factor is not positive is left out)."""
    n = meas.y.shape[0]
    y = meas.y.reshape(n, -1)
    solver_y, kinds = meas.for_solver()
    if scale is not None:
        y, solver_y = y * scale, solver_y * scale
        kinds = np.where((kinds > READING) & (scale <= 0), UNUSED, kinds).astype(np.uint8)
    return y, solver_y, kinds


def fit_background(geom: Geometry, fit: FitCalibration, n_frames: int,
                   quaternions: FloatArray | None = None) -> FloatArray:
    """The fit's background (F, N, 3) µT in sensor axes: with quaternions (F, 4) qw, qx, qy, qz
    and a fit that has the world field, that field turned into the hand frame per frame (a
    frame whose quaternion is NaN gets the rest field); else the static (rest) background. A
    sensor's static background beyond the uniform field (a rest-anchored fit) is kept as a
    constant offset in its axes under the IMU too."""
    static = np.array([fit.sensor_background_ut[sid] for sid in geom.sensor_ids])
    if quaternions is None or fit.earth_field_world_ut is None:
        return np.broadcast_to(static, (n_frames, *static.shape)).copy()
    good = np.all(np.isfinite(quaternions), axis=1)
    field_h = np.tile(fit.background_h_ut, (n_frames, 1))
    # B_H = R(q)ᵀ B_W: the inverse rotation of the world field
    field_h[good] = Rotation.from_quat(quaternions[good][:, [1, 2, 3, 0]]).inv().apply(
        fit.earth_field_world_ut)
    uniform = np.einsum("nji,j->ni", geom.sensor_rotations, fit.background_h_ut)
    out: FloatArray = np.einsum("nji,fj->fni", geom.sensor_rotations, field_h) + (static - uniform)
    return out


def resolve_background(mode: str, geom: Geometry, fit: FitCalibration | None, *,
                       quaternions: bool, live: bool) -> tuple[BackgroundMode, str]:
    """The background mode to use and why, on the offline path (quaternions: whether the
    recording has them) or the live one (quaternions come, or not, with each frame); InputError
    when an explicit choice cannot work. 'auto' is 'imu' when the fit has the world field (and
    offline, the recording quaternions); else, offline, 'estimated' when the readings stay
    overdetermined with the field unknown too; else 'static' with a fit and 'none' without."""
    allowed: tuple[BackgroundMode, ...] = LIVE_BACKGROUNDS if live else BACKGROUND_MODES
    argument = "background" if live else "--background"
    if mode not in allowed:
        raise InputError(argument, f"unknown background mode '{mode}' ({', '.join(allowed)})")
    has_world = fit is not None and fit.earth_field_world_ut is not None
    counts = (f"{3 * geom.n_sensors} readings for {3 * geom.n_fingers} angles "
              f"+ 3 field components")
    if mode == "imu" and not (has_world and quaternions):
        raise InputError(argument, "'imu' needs " + ("" if live else "quaternions in the "
                         "recording and ") + "a fit made from a gesture with IMU quaternions "
                         "(key earth_field_world_uT)")
    if mode == "estimated" and not overdetermined(geom):
        raise InputError(argument, f"the uniform field cannot be estimated: {counts} "
                         "is not overdetermined; use more sensors, fewer fingers, or an IMU")
    if fit is None and mode in ("static", "none"):
        return "none", NO_FIT
    if mode != "auto":
        return allowed[allowed.index(mode)], "chosen"
    if has_world and quaternions:
        return "imu", ("the fit has the world field: each frame's quaternion turns it into the "
                       "hand frame (a frame without one gets the rest background)" if live
                       else "the recording and the fit have IMU quaternions")
    if not live and overdetermined(geom):
        return "estimated", f"no IMU; {counts} stays overdetermined"
    if fit is None:
        return "none", NO_FIT if live else f"no IMU and {counts} is not overdetermined; {NO_FIT}"
    return "static", ("the fit's rest background (its gesture had no quaternions): right only "
                      "while the hand does not turn" if live else
                      f"no IMU and {counts} is not overdetermined: the fit's rest background "
                      "is used, right only while the hand does not turn")


def known_noise(options: EstimateOptions, fit: FitCalibration | None, *, live: bool
                ) -> tuple[float | None, str]:
    """σ (µT) known before the readings are solved, and where it comes from (the module's
    docstring gives the order): the options' ('options'); None offline (each solve estimates
    it from its readings: 'estimated from the readings'); live, the fit's ('fit'), else None
    ('provisional': the live estimator estimates it from its first frames)."""
    if options.noise_ut is not None:
        return options.noise_ut, "options"
    if not live:
        return None, "estimated from the readings"
    from_fit = fit.extra.get("noise_uT") if fit is not None else None
    if isinstance(from_fit, int | float) and math.isfinite(from_fit) and from_fit > 0:
        return float(from_fit), "fit"
    return None, "provisional"


@dataclass(frozen=True)
class SolverInput:
    """What the solver gets for frames (F,): the measurements, y (F, 3N) µT (scaled, 0 where
    not usable), y with the clipped axes' bounds and the solver's row kinds (F, 3N)
    (scaled_for_solver), and the usable readings (F, 3N)."""

    measurements: Measurements
    y: FloatArray
    solver_y: FloatArray
    kinds: NDArray[np.uint8]
    mask: NDArray[np.bool_]


@dataclass(frozen=True)
class FrontEnd:
    """Everything between raw readings and the solver, for one choice of fingers and sensors
    (front_end): the fit's corrected rig and the geometry and compiled model on it, the
    corrections, the thesis' scale factors (3N,) or None, the fit, the fit's rest background
    (N, 3) µT or None, the background mode and why, and the noise level known beforehand (None:
    estimated from the readings) and its source."""

    rig: Rig
    geometry: Geometry
    model: _core.Model
    corrections: Corrections
    scale: FloatArray | None
    fit: FitCalibration | None
    rest: FloatArray | None
    background: BackgroundMode
    message: str
    noise_ut: float | None
    noise_source: str

    def background_of(self, n_frames: int, quaternions: FloatArray | None = None
                      ) -> FloatArray | None:
        """The background (F, N, 3) or (N, 3) µT to remove from frames with these quaternions
        (F, 4) (or none): under 'imu' the fit's turned world field, under 'none' or without a
        fit nothing, else the fit's rest background."""
        if self.fit is None or self.background == "none":
            return None
        if self.background == "imu" and quaternions is not None:
            return fit_background(self.geometry, self.fit, n_frames, quaternions)
        return self.rest

    def readings(self, raw: FloatArray, quaternions: FloatArray | None = None) -> SolverInput:
        """The solver's input from raw readings (F, N, 3) µT of the geometry's sensors, NaN =
        none, and the frames' quaternions (F, 4) when there are any."""
        n = raw.shape[0]
        meas = self.corrections.apply(raw, self.background_of(n, quaternions))
        y, solver_y, kinds = scaled_for_solver(meas, self.scale)
        return SolverInput(meas, y, solver_y, kinds, meas.usable.reshape(n, -1))

    def recording(self, rec: Recording) -> SolverInput:
        """The solver's input from a recording (its quaternions, where it has them)."""
        idx = [rec.sensor_ids.index(s) for s in self.geometry.sensor_ids]
        return self.readings(rec.raw[:, idx], rec.quaternions)


def front_end(rig: Rig, options: EstimateOptions, fingers: list[str] | None = None,
              sensors: list[str] | None = None, iron: IronCalibration | None = None,
              fit: FitCalibration | None = None, background: str = "auto", *,
              quaternions: bool, live: bool) -> FrontEnd:
    """The front end of these fingers (default: all magnet-wearing) and sensors (default: all)
    on the rig, with its calibrations, for the offline path or the live one (resolve_background,
    known_noise). Without a fit the geometry keeps the thesis' bounds: uncalibrated (no gain,
    no background, caliper rig), the model misfits and the solver runs to the bounds, and
    hyperextension is measured on a fitted rig only (an uncalibrated simulated glove read its
    PIP at −25°)."""
    if fit is not None:
        rig = apply_fit_to_rig(rig, fit)
    geom = geometry(rig, fingers, sensors)
    if fit is None:
        geom = thesis_bounded(geom)
    mode, message = resolve_background(background, geom, fit, quaternions=quaternions, live=live)
    rest = None
    if fit is not None and mode != "none":
        missing = [s for s in geom.sensor_ids if s not in fit.sensor_background_ut]
        if missing:
            raise InputError("fit", f"no background for sensor '{missing[0]}'")
        rest = fit_background(geom, fit, 1)[0]
    noise, source = known_noise(options, fit, live=live)
    return FrontEnd(rig, geom, compiled_model(geom, options.model),
                    corrections(rig, geom, iron, options.model), sensor_scale(fit, geom), fit,
                    rest, mode, message, noise, source)
