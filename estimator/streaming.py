"""Live estimation: one frame in, one pose out, through the offline path's front end.

`StreamingEstimator` turns each frame into the solver's input with the front end that
`estimator.pipeline.estimate_recording` applies to a whole recording (estimator.frontend:
sensor selection and the saturation mask, the iron calibration, the fit's corrected rig and
(thesis fits) scale factors, the background field, the field of magnet-wearing fingers that
are not estimated); then one step of the compiled causal filter
(prior 'filter': motion prior, ab/adduction pose prior, re-seeding from fresh starts when the
χ² test suspects a wrong basin), and the look-back (estimator.solver.lookback): when the last
0.3 s fit badly, other branches are tracked over them and a clearly better one is taken, the
repair's causal half. With `look_back=False`, fed the frames of a recording, it gives what
`estimate_sequence` gives with prior 'filter' on the same calibrated readings (the tracker's
state carries over between calls), to rounding: a (1, 3) and an (F, 3) matrix product in the
iron calibration round differently by 1e-14 µT, which the solver's stopping tests can carry
to a few hundredths of a degree. One deliberate difference: after a re-seed attempt that
found nothing, RESEED_COOLDOWN_S make no other attempt (latency; see there). Another: during a
magnetic disturbance (estimator.disturbance: its frames are 'disturbed') the next frame is
solved from fresh starts every DISTURBED_RESEED_S, so that the filter finds the hand again
once the steel goes; the offline filter marks the same frames but does not re-seed.

What it cannot do live: the RTS smoother and the repair's look ahead ('smoother' runs as
'filter'), the background field estimated along with the poses over a recording
('estimated'), and the rig refinement on the recording; those stay with the offline
re-estimate. Where the fit has a rig refined on the tendon glide, the live estimator runs on
that one (FitCalibration.for_live, estimator.calibration.live_rig says why).

Background modes: as estimator.frontend.resolve_background gives them ('auto', 'imu',
'static', 'none'; 'none' without a fit).

Noise σ, in this order: the `noise_ut` argument; then as estimator.frontend.known_noise
gives it live (the options' noise_ut, the fit's 'noise_uT'); else estimated from the
calibrated readings of the first NOISE_FRAMES frames (estimator.solver.noise, as the offline
path estimates it from the whole recording). Until MIN_NOISE_FRAMES frames are in, the filter
weighs readings with PROVISIONAL_NOISE_UT; then with the estimate so far, fixed once
NOISE_FRAMES frames are in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.calibration.gesture import FitCalibration
from estimator.calibration.iron import IronCalibration
from estimator.disturbance import DisturbanceDetector, LiveMisfit
from estimator.errors import InputError
from estimator.frontend import BackgroundMode, LiveBackground, front_end
from estimator.kinematics import full_angles
from estimator.misfit import magnet_field_rms
from estimator.model import Geometry
from estimator.rig import Rig
from estimator.solver.lookback import LookBack
from estimator.solver.noise import estimate_noise
from estimator.solver.options import EstimateOptions
from estimator.solver.result import FrameStatus
from estimator.solver.rows import READING, residuals
from estimator.solver.sequence import make_tracker
from estimator.threads import serial
from estimator.uncertainty import LIVE, SdInputs, open_hand, priors, sd_inputs

FloatArray = NDArray[np.float64]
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
#: during a magnetic disturbance, a frame solved from fresh starts this often (s): the filter
#: has bent the fingers to explain the steel, and must find the hand again once it goes
DISTURBED_RESEED_S = 0.25
_STATUS = {int(s): s.name.lower() for s in FrameStatus}


@dataclass(frozen=True)
class LivePose:
    """One estimated frame: t (s, as fed); angles_deg (K, 4) θ_MCP, θ_PIP, θ_DIP, φ_MCP in
    degrees of `fingers`, NaN when failed; status 'converged' | 'bounded' | 'failed' |
    'disturbed'; residual_ut: RMS residual per used reading (µT), NaN when failed; reseeded:
    solved from fresh starts (first frame, or a wrong basin was suspected); sd_deg (K, 4):
    each angle's standard uncertainty in degrees (calibration included), None when not
    judged."""

    t: float
    fingers: list[str]
    angles_deg: FloatArray
    status: str
    residual_ut: float
    reseeded: bool
    sd_deg: FloatArray | None = None


class StreamingEstimator:
    """Frame-by-frame estimation of the chosen fingers (default: all magnet-wearing) from the
    rig's sensors that the device reports. `sensor_ids` is the device's order of the rows of
    `raw`; a rig sensor the device lacks is not used, a device sensor the rig lacks is an
    error. Attributes: fingers (rig order), background and message (the mode used and why),
    noise_ut and noise_source (the σ the filter uses now, and where it came from), lookback
    (its window and counters; None with look_back=False), disturbance (the magnetic
    disturbance detector: its `active`, and `started` / `ended` on the frame just fed) and
    misfit (the live misfit window: its `culprit`, '' while the calibration fits)."""

    def __init__(self, rig: Rig, sensor_ids: list[str], options: EstimateOptions | None = None,
                 *, iron: IronCalibration | None = None, fit: FitCalibration | None = None,
                 fingers: list[str] | None = None, background: LiveBackground = "auto",
                 noise_ut: float | None = None,
                 reseed_cooldown: int | None = None, look_back: bool = True) -> None:
        self._options = _live_options(options)
        used = _used_sensors(rig, sensor_ids)
        self._device_ids = list(sensor_ids)
        self._index = np.array([sensor_ids.index(s) for s in used], dtype=np.intp)
        self._front = front_end(rig, self._options, fingers, used, iron,
                                None if fit is None else fit.for_live(), background,
                                quaternions=True, live=True)
        self.fingers: list[str] = list(self._front.geometry.fingers)
        self.background: BackgroundMode = self._front.background
        self.message = self._front.message
        self._model = self._front.model
        self.noise_ut, self.noise_source = _given_noise(noise_ut, self._front.noise_ut,
                                                        self._front.noise_source)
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
        #: what the last frame's sd was made from (None when it failed): for choosing the
        #: constants on the same solves (bench/uncertainty.py)
        self.last_inputs: SdInputs | None = None
        fitted = self._front.fit
        self._sd_priors = priors(self._model, self._options)
        self._open_ut = open_hand(self._model) if fitted is not None \
            and fitted.sensor_background == "rest" else None
        self.lookback = LookBack(self._model, self._options.seeds(),
                                 self._options.pose_prior(self._model.n_fingers)) \
            if look_back else None
        self.disturbance = DisturbanceDetector()
        self.misfit = LiveMisfit()
        self._reseeded_at = -math.inf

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
        self.disturbance.reset()
        self.misfit.clear()
        self._t_last = None
        if not self._noise_fixed:  # fourth differences must not span the gap
            self._noise_y.clear()
            self._noise_mask.clear()

    def feed(self, t: float, raw: FloatArray, quaternion: FloatArray | None = None) -> LivePose:
        """Estimate one frame: t (s, not decreasing); raw (N, 3) µT in sensor axes, rows in
        `sensor_ids` order, NaN = no reading; quaternion (4,) qw, qx, qy, qz of the hand in the
        world, or None (NaN: none)."""
        t, raw, quaternion = self._validate(t, raw, quaternion)
        frame = self._front.readings(raw[self._index][None],
                                     None if quaternion is None else quaternion[None])
        solver_y, kinds = frame.solver_y, frame.kinds
        if not self._noise_fixed:
            self._update_noise(frame.y[0], frame.mask[0])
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
        name = self._judge_disturbance(t, name, residual, state, frame.mask[0])
        angles = np.degrees(full_angles(state.reshape(-1, 3)))
        sd = None
        self.last_inputs = None
        if not failed:
            _, self.last_inputs = sd_inputs(self._model, state.reshape(1, -1, 3),
                                            kinds == READING, self.noise_ut,
                                            np.array([residual]), self._sd_priors,
                                            open_ut=self._open_ut)
            sd = self.last_inputs.sd(LIVE)[0]
        return LivePose(t, list(self.fingers), np.full_like(angles, np.nan) if failed else angles,
                        name, math.nan if failed else residual, bool(reseeded[0]) or swapped, sd)

    def _judge_disturbance(self, t: float, status: str, residual: float, state: FloatArray,
                           usable: NDArray[np.bool_]) -> str:
        """The frame's status after the disturbance detector and the live misfit window
        (estimator.disturbance) have seen it: 'disturbed' while a disturbance lasts (a failed
        frame stays failed). At its onset and every DISTURBED_RESEED_S during it, the next
        frame is solved from fresh starts, so that when the steel goes the filter is not left
        in the basin that explained it."""
        failed = status == "failed"
        field = math.nan if failed else float(
            magnet_field_rms(self._model, state[None], usable[None])[0])
        r = math.nan if failed else residual
        disturbed = self.disturbance.update(t, r, self.noise_ut, field)
        self.misfit.update(t, r, self.noise_ut, field, disturbed)
        if self.disturbance.active and (self.disturbance.started
                                        or t - self._reseeded_at >= DISTURBED_RESEED_S):
            self._tracker.initialised = False
            if self.lookback is not None:
                self.lookback.clear()
            self._reseeded_at = t
        return "disturbed" if disturbed and not failed else status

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
        return self._front.geometry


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


def _given_noise(noise_ut: float | None, known: float | None, source: str
                 ) -> tuple[float, str]:
    """σ (µT) and its source: the argument, else the front end's (known_noise), else
    provisional."""
    if noise_ut is not None:
        if not (isinstance(noise_ut, int | float) and math.isfinite(noise_ut) and noise_ut > 0):
            raise InputError("noise_ut", f"must be a positive number of µT, not {noise_ut!r}")
        return float(noise_ut), "given"
    if known is not None:
        return known, source
    return PROVISIONAL_NOISE_UT, "provisional"
