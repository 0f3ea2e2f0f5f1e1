"""From a fitting-gesture recording to a fit calibration (background, gain, hand dimensions)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from estimator.calibration.gesture import FitCalibration, fingers_of, segment_gesture, triple
from estimator.calibration.glide import glide_frames
from estimator.calibration.iron import IronCalibration
from estimator.calibration.live_rig import live_fit
from estimator.calibration.selfcal import (
    Priors,
    SelfCalibration,
    default_priors,
    self_calibrate,
)
from estimator.errors import InputError
from estimator.frontend import Measurements, measurements
from estimator.io.recording import Recording
from estimator.model import (
    Geometry,
    compiled_model,
    geometry,
    predict_readings,
    thesis_bounded,
    uniform_basis,
)
from estimator.observability import observability
from estimator.rig import Rig
from estimator.solver import EstimateOptions, estimate_sequence
from estimator.solver.noise import estimate_noise
from estimator.solver.options import CALIBRATION_ABANDON_ITER

FloatArray = NDArray[np.float64]
MIN_FLEXION_DEG = 50.0
MAX_FRAMES = 250  # gesture frames used by the bundle adjustment
#: the fit with a tendon glide is kept while its RMS residual stays within this many times the
#: noise (chosen on bench/pipeline.py --glide seeds 10, 11: 1/4 seed 10 at 2.5× improved
#: 1.72° → 1.15°, seed 11 at 3.4× worsened 2.82° → 7.0°)
GLIDE_MAX_RESIDUAL = 3.0
#: a magnet tilt fitted on the glide (one finger) is kept from this size on (degrees): the fit
#: finds smaller ones on magnets that are not tilted (bench/pipeline.py --glide, seeds 0–9:
#: at 3° 1/4-still 1.60°, 1/4-harder 2.14°, sample-real1 0.96°; at 4° 1.55°, 2.18°, 0.69°; at
#: 5° 1.46°, 2.80°, 0.69°)
MIN_TILT_DEG = 4.0

#: four fingers on four sensors, the second rig of the median (estimator.consensus): the glide's
#: fit with the MCP centres' prior widened from σ 0.3 mm to this (m). Alone it reads
#: bench/pipeline.py's 4/4-still seeds 0–9 at 4.54° (the glide's own rig 4.33°), but it goes
#: astray on other gloves and at other moments; the median of the three rigs reads 3.55°
ALTERNATIVE_MCP_M = 0.0015


FIT_METHODS = ("selfcal", "thesis")


def calibrate_fit(rig: Rig, rec: Recording, iron: IronCalibration | None,
                  priors: Priors | None = None, method: str = "selfcal",
                  glide: Recording | None = None) -> FitCalibration:
    """Fit calibration of the rig's magnet-wearing fingers from a fitting gesture: the rig
    self-calibration, or the thesis' per-sensor, per-axis scale factors on the caliper rig.
    A tendon-glide recording adds its held curled poses to the self-calibration, with the
    exercise's nominal poses as loose priors (±GLIDE_SD_DEG)."""
    if method not in FIT_METHODS:
        raise InputError("--method", f"unknown fit method '{method}' (selfcal or thesis)")
    every = geometry(rig)
    all_meas = measurements(rig, rec, every, iron)
    alive = np.flatnonzero(np.any(all_meas.usable, axis=(0, 2)))
    live = [every.sensor_ids[n] for n in alive]
    if len(live) < every.n_fingers:
        raise InputError(rec.source, f"only {len(live)} sensors gave readings "
                         f"({', '.join(live) or 'none'}); at least {every.n_fingers} are needed")
    geom = geometry(rig, sensors=live)  # a dead sensor is left out
    meas = Measurements(all_meas.y[:, alive], all_meas.usable[:, alive])
    n = rec.n_frames
    segments = segment_gesture(rec.t, meas.y, meas.usable, rec.source)
    bends = [f for a, b in segments.bends for f in range(a, b)]
    if np.mean(~meas.usable[bends]) > 0.3:
        raise InputError(rec.source, "more than 30 % of the readings during the bends are "
                         "saturated or missing; move the bracket or use weaker magnets")
    a, b = segments.rest
    rest = np.nanmean(np.where(meas.usable[a:b], meas.y[a:b], np.nan), axis=0)  # (N, 3)
    open_readings = predict_readings(geom, np.zeros((geom.n_fingers, 3)))
    per_sensor_bg = rest - open_readings
    background_h = np.mean(np.einsum("nij,nj->ni", geom.sensor_rotations, per_sensor_bg), axis=0)
    # first guess of the gesture's poses with the caliper rig and the rest background
    y = (meas.y - per_sensor_bg).reshape(n, -1)
    mask = meas.usable.reshape(n, -1).astype(np.uint8)
    noise = estimate_noise(y, mask.astype(bool))
    # the gesture does not go past straight: its first guess keeps the thesis' bounds (with the
    # wide ones, 4/8-harder seed 0's middle finger read 39° instead of about 90°), and the
    # one-finger 15° ab/ad Gaussian for every finger: on the caliper rig the neighbours' tight
    # core pushes the misfit into the flexions (sample-real4x8 offline 2.10° → 3.21°); the
    # repair searches only the worst-fitting frames (at the strongest too: 4/4 bench 3.55° → 3.83°)
    guess = estimate_sequence(compiled_model(thesis_bounded(geom)), list(geom.fingers), rec.t,
                              np.ascontiguousarray(y), np.ascontiguousarray(mask),
                              EstimateOptions(neighbour_abd_deg=None, repair_strongest=False,
                                              abandon_iter=CALIBRATION_ABANDON_ITER))
    peak = np.degrees(np.nanmax(guess.states[:, :, 0], axis=0))
    weak = [f for f, p in zip(geom.fingers, peak, strict=True) if not p >= MIN_FLEXION_DEG]
    if weak:
        raise InputError(rec.source, f"not enough flexion of {', '.join(weak)} (MCP reached "
                         f"{np.nanmin(peak):.0f}°, about 90° is needed)")
    segments_extra: dict[str, object] = {
        "rest": [round(float(rec.t[a]), 3), round(float(rec.t[b - 1]), 3)],
        "bends": [[round(float(rec.t[s]), 3), round(float(rec.t[e - 1]), 3)]
                  for s, e in segments.bends]}
    dead = [sid for sid in every.sensor_ids if sid not in live]
    common: dict[str, object] = {"noise_uT": round(noise, 4), "segments": segments_extra}
    if dead:
        common["missing_sensors"] = dead
    if method == "thesis":
        scales = _thesis_scales(geom, y.reshape(meas.y.shape), meas.usable, guess.states)
        sensor_bg = _uniform_backgrounds(every, background_h)
        sensor_bg.update({sid: per_sensor_bg[i] for i, sid in enumerate(geom.sensor_ids)})
        return FitCalibration(1.0, background_h, sensor_bg, {},
                              _world_field(rec, segments.rest, background_h), common, "thesis",
                              scales)
    used = np.unique(np.linspace(0, n - 1, min(n, MAX_FRAMES)).astype(int))
    chosen = priors or default_priors(geom.n_fingers, glide is not None)
    glide_used: Recording | None = None  # the glide, once its poses are kept in the fit
    readings, usable, states = meas.y[used], meas.usable[used], np.nan_to_num(guess.states[used])
    means = widths = None
    if glide is not None:
        held = glide_frames(rig, glide, every, alive, iron, noise, chosen)
        widths = np.concatenate([np.broadcast_to(
            np.array([chosen.mcp_rad, chosen.pip_rad, chosen.abd_rad]), states.shape),
            held.widths])
        readings = np.concatenate([readings, held.readings])
        usable = np.concatenate([usable, held.usable])
        means = np.concatenate([np.zeros_like(states), held.states])
        states = np.concatenate([states, held.states])
    groups = None if glide is None else {"gesture": slice(0, used.size),
                                         "glide": slice(used.size, None)}

    def bundle(with_priors: Priors) -> SelfCalibration:
        return self_calibrate(geom, readings, usable, states, background_h, noise, with_priors,
                              state_mean=means, state_sd=widths, groups=groups)

    def gesture_alone() -> SelfCalibration:
        return self_calibrate(geom, meas.y[used], meas.usable[used],
                              np.nan_to_num(guess.states[used]), background_h, noise,
                              priors or default_priors(geom.n_fingers))

    cal = bundle(chosen)
    if chosen.tilt_rad > 0:
        largest = float(np.degrees(np.max(np.abs(cal.correction.tilt_delta))))
        kept = largest >= MIN_TILT_DEG
        common["magnet_tilt"] = {"fitted": kept, "largest_deg": round(largest, 2),
                                 "min_deg": MIN_TILT_DEG}
        if not kept:  # a tilt this small is what the rig's other errors mimic: hold it
            chosen = replace(chosen, tilt_rad=0.0)
            cal = bundle(chosen)
    if glide is not None and cal.residual_ut > GLIDE_MAX_RESIDUAL * noise:
        # the curled poses do not fit the corrected rig (the model misses something there, or
        # the fit found a wrong corner): keep what the gesture alone says, and say so
        common["glide"] = {**held.summary, "used": False,
                           "reason": f"residual {cal.residual_ut:.2f} µT with the glide, more "
                                     f"than {GLIDE_MAX_RESIDUAL:g}× the noise ({noise:.2f} µT)"}
        common.pop("magnet_tilt", None)  # what the glide's fit said of the tilt goes with it
        cal = gesture_alone()
    elif glide is not None:
        common["glide"] = {**held.summary, "used": True}
        glide_used = glide
    if not _fits_gesture(cal, noise):
        raise InputError(rec.source, f"the gesture does not fit the rig (residual "
                         f"{cal.residual_ut:.2f} µT against noise {noise:.2f} µT): wrong "
                         f"fingers moved, or the PIP joints bent")
    if geom.n_fingers > 1:  # which lone flexes the sensors barely tell from a neighbour's
        common["observability"] = observability(cal.correction.apply(geom), noise).to_dict()
    extra = {**common, "residual_uT": round(cal.residual_ut, 4),
             "identifiability": {k: {"value": round(float(v), 4), "sd": round(float(s), 4),
                                     "prior_sd": None if not np.isfinite(p) else round(float(p), 4),
                                     **{f"sd_{group}_alone": _rounded(sds[k])
                                        for group, sds in cal.group_sd.items()}}
                                 for k, (v, s, p) in cal.parameters.items()},
             }
    anchor = _Anchor(geom, every, rest, rec, segments.rest)
    fit = anchor.fit(cal, extra)
    if glide_used is None:
        return fit
    fit = replace(fit, live=live_fit(rig, fit, glide_used, live, iron))
    if not square(geom):
        return fit
    # as many readings as angles: rigs that the recordings cannot tell apart each have wrong
    # branches of their own, and the estimate takes the median of their poses (estimator.consensus)
    others = {f"the tendon glide, MCP centres ±{1e3 * ALTERNATIVE_MCP_M:g} mm":
              bundle(replace(chosen, mcp_m=max(chosen.mcp_m, ALTERNATIVE_MCP_M))),
              "the gesture alone": gesture_alone()}
    return replace(fit, alternatives=tuple(
        replace(anchor.fit(c, {"alternative_source": why, "residual_uT": round(c.residual_ut, 4)}),
                background_h_ut=fit.background_h_ut, earth_field_world_ut=fit.earth_field_world_ut)
        for why, c in others.items() if _fits_gesture(c, noise)))


def _fits_gesture(cal: SelfCalibration, noise: float) -> bool:
    """Whether a self-calibration's residual (µT) is one a good gesture leaves at this noise."""
    return cal.residual_ut <= 5.0 * noise + 1.0


def square(geom: Geometry) -> bool:
    """Several fingers and no more readings per frame than angles (three of each per sensor
    and per finger): four fingers on four sensors."""
    return geom.n_fingers > 1 and geom.n_sensors <= geom.n_fingers


@dataclass(frozen=True)
class _Anchor:
    """What turns a self-calibration of the gesture's rig into a fit calibration."""

    geom: Geometry
    every: Geometry  # all of the rig's sensors, dead ones too
    rest: FloatArray  # (N, 3) µT: each live sensor's mean reading while the hand rests
    rec: Recording
    rest_span: tuple[int, int]

    def fit(self, cal: SelfCalibration, extra: dict[str, Any]) -> FitCalibration:
        geom = self.geom
        fixed = cal.correction.apply(geom)
        sensor_bg = _uniform_backgrounds(self.every, cal.correction.background_h)
        anchoring = "rest" if geom.n_fingers > 1 else "uniform"
        if anchoring == "rest":
            # several magnets: anchor the open hand, whose model error adds up over the
            # fingers, with each sensor's own rest reading (bench/pipeline.py 4/8: 6.8° → 4.1°)
            open_fit = predict_readings(fixed, np.zeros((geom.n_fingers, 3)))
            sensor_bg.update({sid: self.rest[i] - open_fit[i]
                              for i, sid in enumerate(geom.sensor_ids)})
        world = _world_field(self.rec, self.rest_span, cal.correction.background_h)
        positions = {sid: triple(fixed.sensor_positions[i])
                     for i, sid in enumerate(geom.sensor_ids)
                     if np.any(cal.correction.sensor_delta[i] != 0)}
        return FitCalibration(cal.correction.gain, cal.correction.background_h, sensor_bg,
                              fingers_of(fixed), world, extra, sensor_positions=positions,
                              sensor_background=anchoring)


def _uniform_backgrounds(geom: Geometry, background_h: FloatArray) -> dict[str, FloatArray]:
    """A uniform field (3,) µT in the hand frame as each sensor reads it."""
    readings = (uniform_basis(geom) @ background_h).reshape(geom.n_sensors, 3)
    return {sid: readings[i] for i, sid in enumerate(geom.sensor_ids)}


def _world_field(rec: Recording, rest: tuple[int, int],
                 background_h: FloatArray) -> FloatArray | None:
    """The background in the world frame (µT) from the rest phase's quaternions, if any."""
    a, b = rest
    if rec.quaternions is None or not np.all(np.isfinite(rec.quaternions[a:b])):
        return None
    q = rec.quaternions[a:b]
    world: FloatArray = Rotation.from_quat(q[:, [1, 2, 3, 0]]).apply(background_h).mean(axis=0)
    return world


def _thesis_scales(geom: Geometry, y: FloatArray, usable: NDArray[np.bool_],
                   states: FloatArray) -> dict[str, FloatArray]:
    """The thesis' correction: per sensor and axis, the factor that best maps the gesture's
    background-free readings (F, N, 3) onto the caliper model's prediction for MCP flexion
    with straight fingers (the estimated MCP angles, PIP and ab/adduction at 0)."""
    gesture = np.zeros_like(np.nan_to_num(states))
    gesture[:, :, 0] = np.nan_to_num(states[:, :, 0])
    predicted = predict_readings(geom, gesture)
    ok = usable & np.all(np.isfinite(states), axis=(1, 2))[:, None, None]
    num = np.sum(np.where(ok, y * predicted, 0.0), axis=0)
    den = np.sum(np.where(ok, y * y, 0.0), axis=0)
    scale = np.where(den > 0, num / np.where(den > 0, den, 1.0), 1.0)
    return {sid: np.clip(scale[i], 0.2, 5.0) for i, sid in enumerate(geom.sensor_ids)}


def _rounded(value: float) -> float | None:
    return round(float(value), 4) if np.isfinite(value) else None
