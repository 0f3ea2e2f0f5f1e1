"""Live estimation: one frame in, one pose out, with the offline pipeline's pieces.

`StreamingEstimator` applies per frame what `estimator.pipeline.estimate_recording` applies to
a whole recording: sensor selection and the saturation mask, the iron calibration, the fit's
corrected rig and (thesis fits) scale factors, the background field, the field of
magnet-wearing fingers that are not estimated; then one step of the compiled causal filter
(prior 'filter': motion prior, ab/adduction pose prior, re-seeding from fresh starts when the
χ² test suspects a wrong basin), and the look-back (estimator.solver.lookback): when the last
0.3 s fit badly, other branches are tracked over them and a clearly better one is taken, the
repair's causal half. With `look_back=False`, fed the frames of a recording, it gives what
`estimate_sequence` gives with prior 'filter' on the same calibrated readings (the tracker's
state carries over between calls), to rounding: a (1, 3) and an (F, 3) matrix product in the
iron calibration round differently by 1e-14 µT, which the solver's stopping tests can carry
to a few hundredths of a degree. One deliberate difference: after a re-seed attempt that
found nothing, RESEED_COOLDOWN_S make no other attempt (latency; see there).

What it cannot do live: the RTS smoother and the repair's look ahead ('smoother' runs as
'filter'), the
background field estimated along with the poses over a recording ('estimated'), and the rig
refinement on the recording; those stay with the offline re-estimate.

Background modes: 'imu' turns the fit's world field into the hand frame with each frame's
quaternion (a frame without one gets the fit's rest background); 'static' removes the fit's
rest background; 'none' removes nothing; 'auto' is 'imu' when the fit has a world field, else
'static' with a fit, else 'none'.

Noise σ, in this order: the `noise_ut` argument; the options' noise_ut; the fit's 'noise_uT'
(the gesture's readings: same glove, same sensors); else estimated from the calibrated
readings of the first NOISE_FRAMES frames (estimator.solver.noise, as the offline path
estimates it from the whole recording). Until MIN_NOISE_FRAMES frames are in, the filter
weighs readings with PROVISIONAL_NOISE_UT; then with the estimate so far, fixed once
NOISE_FRAMES frames are in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.calibration.gesture import FitCalibration, apply_fit_to_rig, background_readings
from estimator.calibration.iron import IronCalibration
from estimator.errors import InputError
from estimator.io.recording import Recording
from estimator.kinematics import full_angles
from estimator.model import Geometry, compiled_model, geometry, thesis_bounded
from estimator.pipeline import corrections, scaled_for_solver, sensor_scale
from estimator.rig import Rig
from estimator.solver.lookback import LookBack
from estimator.solver.noise import estimate_noise
from estimator.solver.options import EstimateOptions
from estimator.solver.result import FrameStatus
from estimator.solver.rows import residuals
from estimator.solver.sequence import make_tracker
from estimator.threads import serial

FloatArray = NDArray[np.float64]
LiveBackground = Literal["auto", "imu", "static", "none"]
LIVE_BACKGROUNDS: tuple[LiveBackground, ...] = ("auto", "imu", "static", "none")
#: Frames whose readings give the noise level when neither the caller nor the fit gives it
#: (1 s at 50 Hz), the fewest that give a provisional estimate, and the σ (µT) used before.
NOISE_FRAMES = 50
MIN_NOISE_FRAMES = 10
PROVISIONAL_NOISE_UT = 1.0
DEFAULT_STEP_S = 0.02  # the frame interval assumed until two frames have come in
#: After a re-seed attempt that found no better basin, this long without another (in frames
#: at the recording's rate: 25 at 50 Hz, 50 at 100 Hz; RESEED_COOLDOWN_FRAMES until the
#: second frame shows the rate). Such a failed attempt says the residual is model error,
#: not a wrong basin; with four fingers an attempt costs 36 solves (~30 ms), and without the
#: pause a stretch of poses the model fits less well (a fist) makes most frames that slow
#: (bench/live.py 4/8: p95 32 ms → 1 ms). A wrong basin entered during the pause is left up
#: to this much later.
RESEED_COOLDOWN_S = 0.5
RESEED_COOLDOWN_FRAMES = 25
_STATUS = {int(s): s.name.lower() for s in FrameStatus}


@dataclass(frozen=True)
class LivePose:
    """One estimated frame: t (s, as fed); angles_deg (K, 4) θ_MCP, θ_PIP, θ_DIP, φ_MCP in
    degrees of `fingers`, NaN when failed; status 'converged' | 'bounded' | 'failed';
    residual_ut: RMS residual per used reading (µT), NaN when failed; reseeded: solved from
    fresh starts (first frame, or a wrong basin was suspected)."""

    t: float
    fingers: list[str]
    angles_deg: FloatArray
    status: str
    residual_ut: float
    reseeded: bool


class StreamingEstimator:
    """Frame-by-frame estimation of the chosen fingers (default: all magnet-wearing) from the
    rig's sensors that the device reports. `sensor_ids` is the device's order of the rows of
    `raw`; a rig sensor the device lacks is not used, a device sensor the rig lacks is an
    error. Attributes: fingers (rig order), background and message (the mode used and why),
    noise_ut and noise_source (the σ the filter uses now, and where it came from), lookback
    (its window and counters; None with look_back=False)."""

    def __init__(self, rig: Rig, sensor_ids: list[str], options: EstimateOptions | None = None,
                 *, iron: IronCalibration | None = None, fit: FitCalibration | None = None,
                 fingers: list[str] | None = None, background: LiveBackground = "auto",
                 noise_ut: float | None = None,
                 reseed_cooldown: int | None = None, look_back: bool = True) -> None:
        self._options = _live_options(options)
        used = _used_sensors(rig, sensor_ids)
        self._device_ids = list(sensor_ids)
        self._index = np.array([sensor_ids.index(s) for s in used], dtype=np.intp)
        if fit is not None:
            fit = fit.for_live()  # the glide-refined rig where the fit has one
            rig = apply_fit_to_rig(rig, fit)
        # uncalibrated, the thesis' bounds (pipeline.estimate_recording says why)
        self._geom = geometry(rig, fingers, used) if fit is not None \
            else thesis_bounded(geometry(rig, fingers, used))
        self.fingers: list[str] = list(self._geom.fingers)
        self.background, self.message = _resolve_background(background, fit)
        self._fit = fit
        if fit is not None and self.background != "none":
            missing = [s for s in used if s not in fit.sensor_background_ut]
            if missing:
                raise InputError("fit", f"no background for sensor '{missing[0]}'")
        self._static = None if fit is None or self.background != "static" else \
            self._background_of(None)[0]
        self._corrections = corrections(rig, self._geom, iron, self._options.model)
        self._scale = sensor_scale(fit, self._geom)
        self._model = compiled_model(self._geom, self._options.model)
        self.noise_ut, self.noise_source = _given_noise(noise_ut, self._options, fit)
        self._noise_fixed = self.noise_source != "provisional"
        self._noise_y: list[FloatArray] = []
        self._noise_mask: list[NDArray[np.bool_]] = []
        self._t_last: float | None = None
        if reseed_cooldown is not None and not (isinstance(reseed_cooldown, int)
                                                and reseed_cooldown >= 0):
            raise InputError("reseed_cooldown", f"must be a whole number of frames ≥ 0, not "
                             f"{reseed_cooldown!r}")
        self._cooldown_from_rate = reseed_cooldown is None  # RESEED_COOLDOWN_S once seen
        self._cooldown = RESEED_COOLDOWN_FRAMES if reseed_cooldown is None else reseed_cooldown
        self._tracker = self._new_tracker()
        self.lookback = LookBack(self._model, self._options.seeds(),
                                 self._options.pose_prior(self._model.n_fingers)) \
            if look_back else None

    def _new_tracker(self) -> _core.Tracker:
        tracker = make_tracker(self._model, replace(self._options, noise_ut=self.noise_ut),
                               DEFAULT_STEP_S)
        tracker.reseed_cooldown = self._cooldown
        return tracker

    def reset(self) -> None:
        """Forget the filter's state (after a device drop): the next frame re-initialises
        from fresh starts. A noise level already fixed is kept."""
        self._tracker = self._new_tracker()
        if self.lookback is not None:
            self.lookback.clear()
        self._t_last = None
        if not self._noise_fixed:  # fourth differences must not span the gap
            self._noise_y.clear()
            self._noise_mask.clear()

    def feed(self, t: float, raw: FloatArray, quaternion: FloatArray | None = None) -> LivePose:
        """Estimate one frame: t (s, not decreasing); raw (N, 3) µT in sensor axes, rows in
        `sensor_ids` order, NaN = no reading; quaternion (4,) qw, qx, qy, qz of the hand in the
        world, or None (NaN: none)."""
        t, raw, quaternion = self._validate(t, raw, quaternion)
        meas = self._corrections.apply(raw[self._index][None], self._frame_background(quaternion))
        y, solver_y, kinds = scaled_for_solver(meas, self._scale)
        mask = meas.usable.reshape(1, -1)
        if not self._noise_fixed:
            self._update_noise(y[0], mask[0])
        if self._t_last is not None and t > self._t_last:
            self._tracker.nominal_dt = t - self._t_last
            if self._cooldown_from_rate:
                self._cooldown_from_rate = False
                self._cooldown = max(1, round(RESEED_COOLDOWN_S / (t - self._t_last)))
                self._tracker.reseed_cooldown = self._cooldown
        self._t_last = t
        states, status, cost, n_valid, reseeded = self._tracker.run(
            np.ascontiguousarray(solver_y), kinds, np.array([t]), False, 1)
        name = _STATUS[int(status[0])]
        failed = name == "failed"
        state, swapped = states[0], False
        residual = math.sqrt(float(cost[0]) / max(int(n_valid[0]), 1))
        if self.lookback is not None and failed:
            self.lookback.clear()  # the window must not span the gap
        elif self.lookback is not None:
            looked = self.lookback.after_frame(serial, self._tracker, t, solver_y[0], kinds[0],
                                               state)
            swapped = looked is not state
            if swapped:  # a better branch (from fresh starts, like a re-seed): its residual
                predicted = self._model.predict(np.ascontiguousarray(looked[None]))
                residual = math.sqrt(float(np.sum(residuals(solver_y, predicted, kinds) ** 2))
                                     / max(int(n_valid[0]), 1))
                state = looked
        angles = np.degrees(full_angles(state.reshape(-1, 3)))
        return LivePose(t, list(self.fingers), np.full_like(angles, np.nan) if failed else angles,
                        name, math.nan if failed else residual, bool(reseeded[0]) or swapped)

    def _validate(self, t: float, raw: FloatArray, quaternion: FloatArray | None
                  ) -> tuple[float, FloatArray, FloatArray | None]:
        """The frame as floats; InputError naming the argument that is wrong."""
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise InputError("t", f"time must be a number, not {t!r}") from None
        if not math.isfinite(t):
            raise InputError("t", f"time must be finite, not {t}")
        if self._t_last is not None and t < self._t_last:
            raise InputError("t", f"time {t} s goes back from {self._t_last} s (call reset() "
                             "after a device restart)")
        values = np.asarray(raw, dtype=float)
        n = len(self._device_ids)
        if values.shape != (n, 3):
            raise InputError("raw", f"readings must have shape ({n}, 3) for sensors "
                             f"{', '.join(self._device_ids)}, not {values.shape}")
        if quaternion is None:
            return t, values, None
        q = np.asarray(quaternion, dtype=float)
        if q.shape != (4,):
            raise InputError("quaternion", f"must have shape (4,) (qw, qx, qy, qz), not {q.shape}")
        if not np.all(np.isfinite(q)):
            return t, values, None
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > 0.01:
            raise InputError("quaternion", f"norm {norm:.4f} is not 1")
        return t, values, q / norm

    def _frame_background(self, quaternion: FloatArray | None) -> FloatArray | None:
        """The background (1, N, 3) or (N, 3) µT in sensor axes to remove from this frame."""
        if self.background == "imu":
            return self._background_of(quaternion)
        return self._static

    def _background_of(self, quaternion: FloatArray | None) -> FloatArray:
        """estimator.calibration.gesture.background_readings of one frame (1, N, 3) µT."""
        assert self._fit is not None
        n = self._geom.n_sensors
        frame = Recording(np.zeros(1), np.zeros((1, n, 3)), list(self._geom.sensor_ids),
                          None if quaternion is None else quaternion[None])
        return background_readings(self._geom, frame, self._fit, use_imu=quaternion is not None)

    def _update_noise(self, y: FloatArray, mask: NDArray[np.bool_]) -> None:
        """Re-estimate σ from the frames so far; fixed once NOISE_FRAMES frames are in."""
        self._noise_y.append(y)
        self._noise_mask.append(mask)
        count = len(self._noise_y)
        if count < MIN_NOISE_FRAMES:
            return
        self.noise_ut = estimate_noise(np.array(self._noise_y), np.array(self._noise_mask))
        self._tracker.noise_ut = self.noise_ut
        if count >= NOISE_FRAMES:
            self._noise_fixed = True
            self.noise_source = f"estimated from the first {count} frames"
            self._noise_y.clear()
            self._noise_mask.clear()
        else:
            self.noise_source = f"provisional, from {count} frames"

    @property
    def geometry(self) -> Geometry:
        """The geometry being estimated: the fingers, the used sensors in rig order, and
        with a fit its corrected dimensions."""
        return self._geom


def _live_options(options: EstimateOptions | None) -> EstimateOptions:
    """The options checked for live use: method 'lm'; 'smoother' runs as its causal part."""
    opts = (options or EstimateOptions(prior="filter")).validate()
    if opts.method != "lm":
        raise InputError("options", f"live estimation needs method 'lm', not '{opts.method}' "
                         "(the thesis' methods are for offline comparison)")
    return replace(opts, prior="filter") if opts.prior == "smoother" else opts


def _used_sensors(rig: Rig, sensor_ids: list[str]) -> list[str]:
    """The rig's sensors that the device reports, in rig order; InputError on an unknown or
    repeated id, or when none is left."""
    known = rig.sensor_ids
    seen: set[str] = set()
    for sid in sensor_ids:
        if sid not in known:
            raise InputError("sensor_ids", f"unknown sensor id '{sid}' (rig has "
                             f"{', '.join(known)})")
        if sid in seen:
            raise InputError("sensor_ids", f"sensor id '{sid}' is given twice")
        seen.add(sid)
    used = [s for s in known if s in seen]
    if not used:
        raise InputError("sensor_ids", "no sensor to estimate from")
    return used


def _resolve_background(mode: str, fit: FitCalibration | None) -> tuple[str, str]:
    """The background mode to use and why; InputError when an explicit choice cannot work."""
    if mode not in LIVE_BACKGROUNDS:
        raise InputError("background", f"unknown background mode '{mode}' "
                         f"({', '.join(LIVE_BACKGROUNDS)})")
    has_world = fit is not None and fit.earth_field_world_ut is not None
    if mode == "imu" and not has_world:
        raise InputError("background", "'imu' needs a fit made from a gesture with IMU "
                         "quaternions (key earth_field_world_uT)")
    if fit is None and mode in ("auto", "static"):
        return "none", "no fit: no background removed"
    if mode == "auto" and has_world:
        return "imu", ("the fit has the world field: each frame's quaternion turns it into the "
                       "hand frame (a frame without one gets the rest background)")
    if mode == "auto":
        return "static", ("the fit's rest background (its gesture had no quaternions): right "
                          "only while the hand does not turn")
    return mode, "chosen"


def _given_noise(noise_ut: float | None, options: EstimateOptions,
                 fit: FitCalibration | None) -> tuple[float, str]:
    """σ (µT) and its source: the argument, the options, the fit, or provisional."""
    if noise_ut is not None:
        if not (isinstance(noise_ut, int | float) and math.isfinite(noise_ut) and noise_ut > 0):
            raise InputError("noise_ut", f"must be a positive number of µT, not {noise_ut!r}")
        return float(noise_ut), "given"
    if options.noise_ut is not None:
        return options.noise_ut, "options"
    from_fit = fit.extra.get("noise_uT") if fit is not None else None
    if isinstance(from_fit, int | float) and math.isfinite(from_fit) and from_fit > 0:
        return float(from_fit), "fit"
    return PROVISIONAL_NOISE_UT, "provisional"
