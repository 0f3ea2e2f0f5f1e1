"""Rig self-calibration: a bundle adjustment over the fitting gesture's frames.

Unknowns: the finger states of every used frame, and the rig corrections — a common gain
(effective remanence × sensor gain), the uniform background field in the hand frame (the same
vector at every sensor of the rigid bracket), each finger's MCP joint centre, bone lengths,
the magnet's mounting offset across the distal bone (lateral, dorsal; the offset along the bone
is the distal length) and, where a prior allows it, the tilt of the magnet's axis on its ring.
The caliper values are priors (σ given below); PIP/DIP and ab/adduction have priors at 0
because the gesture keeps them straight. From one frame this is hopeless (the thesis found so);
over hundreds of frames with the priors it is well posed, and the posterior standard
deviations say which corrections the gesture identified.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.calibration.bundle import GaussianPriors, frame_information, solve_bundle
from estimator.kinematics import axis_tilt, tilted_axis
from estimator.model import (
    FieldModel,
    Geometry,
    compiled_model,
    magnet_axes,
    one_finger,
    thesis_bounded,
    uniform_basis,
)

FloatArray = NDArray[np.float64]
#: the step (m) of the finite differences over the rig corrections
DIFF_STEP_M = 1e-6
#: with a tendon glide, whose curled poses tell the bones apart: the priors on the bones and the
#: magnets' offsets (m). bench/pipeline.py --glide, 4/8 seeds 10, 11: bones 0.5 mm 1.83°,
#: 1.5 mm 1.86° (gesture only 2.27°); the wider one, nearer a caliper's real error, is kept
GLIDE_BONE_M = 0.0015
GLIDE_MAGNET_M = 0.002
GLIDE_TILT_RAD = float(np.radians(5.0))
#: one finger with a glide: the curled poses bring the magnet within 3–4 cm of the sensors,
#: where their positions (±0.5 mm on the bracket) and the MCP centre (±3 mm by caliper) decide
#: the field, and the glide pins them. bench/pipeline.py --glide, 30 s tests, seeds 0–9 (chosen
#: on): 1/4-still 2.74° → 1.55°, 1/4-harder 4.07° → 2.18°, sample-real1 0.82° → 0.69°
#: (see docs/notes/2026-12-22-calibration.md, "One finger with a glide")
ONE_FINGER_GLIDE = {"sensor_m": 0.0003, "mcp_m": 0.001, "tilt_rad": GLIDE_TILT_RAD}
#: the prior sd that holds a global at its prior (its Jacobian is not computed)
HELD = 1e-9


@dataclass(frozen=True)
class Priors:
    """Prior standard deviations: gain (relative), lengths (m), angles (rad).

    Caliper values are off by up to ±3 mm, yet the defaults hold them at 0.3 mm and the
    magnet's offset at 1 mm: the gesture (MCP only, PIP straight) cannot tell the bones
    apart, and with realistic priors the free directions soaked up small model errors. Over
    sample-real1 and five simulated gloves (bench/pipeline.py) σ = 2 mm / 3 mm gave 2.2° and
    3.0° mean error, these values 1.26° and 1.7° (see docs/notes/2026-12-22-calibration.md).

    The sensor positions (±0.5 mm off on the bracket) matter most with several magnets: on
    4 fingers / 8 sensors the true rig with the bracket's caliper positions gave 6.6° against
    1.2° with the true ones. `default_priors` frees them (σ 0.3 mm) only then: one magnet's
    gesture is a single path past the sensors, too little to place them (sample-real1 went
    1.26° → 1.67°)."""

    gain: float = 0.05
    mcp_m: float = 0.0003
    bone_m: float = 0.0003
    magnet_m: float = 0.001
    background_ut: float = np.inf  # µT, around the rest phase's estimate; none by default
    sensor_m: float = 0.0003  # 0: sensor positions held at the rig's values
    #: the magnet axis' tilt on its ring (rad, lateral and dorsal); 0: held at the rig's
    tilt_rad: float = 0.0
    mcp_rad: float = np.inf
    pip_rad: float = np.radians(8.0)
    abd_rad: float = np.radians(5.0)


def default_priors(n_fingers: int, glide: bool = False) -> Priors:
    """The defaults, with the sensor positions held at the rig's values for one finger's
    gesture; with a tendon glide, whose curled poses tell the bones apart, the bones and
    magnet offsets freer, and for one finger also its MCP centre, the sensor positions and the
    magnet's tilt (ONE_FINGER_GLIDE)."""
    priors = Priors() if n_fingers > 1 else replace(Priors(), sensor_m=0.0)
    if glide:
        priors = replace(priors, bone_m=GLIDE_BONE_M, magnet_m=GLIDE_MAGNET_M)
        if n_fingers == 1:
            priors = replace(priors, **ONE_FINGER_GLIDE)
    return priors


@dataclass(frozen=True)
class RigCorrection:
    """gain: multiplies the magnets' field; background_h (3,) µT: uniform field in the hand
    frame; mcp_delta, bone_delta, offset_delta (K, 3) m: added to the caliper values and to the
    magnets' mounting offsets; sensor_delta (N, 3) m: added to the sensor positions;
    tilt_delta (K, 2) rad: added to the magnets' tilts (lateral, dorsal)."""

    gain: float
    background_h: FloatArray
    mcp_delta: FloatArray
    bone_delta: FloatArray
    offset_delta: FloatArray
    sensor_delta: FloatArray
    tilt_delta: FloatArray

    def apply(self, geom: Geometry) -> Geometry:
        axis = geom.magnet_axis
        if np.any(self.tilt_delta):
            axis = tilted_axis(axis_tilt(magnet_axes(geom)) + self.tilt_delta)
        return replace(geom, mcp=geom.mcp + self.mcp_delta, bones=geom.bones + self.bone_delta,
                       magnet_offset=geom.magnet_offset + self.offset_delta,
                       sensor_positions=geom.sensor_positions + self.sensor_delta,
                       remanence=geom.remanence * self.gain, magnet_axis=axis)


@dataclass(frozen=True)
class SelfCalibration:
    """The correction, the gesture states (F, K, 3) rad of the used frames, the RMS residual
    (µT), and per global parameter (name → (estimate, posterior sd, prior sd)) in display units
    (gain: 1, background: µT, lengths: mm)."""

    correction: RigCorrection
    states: FloatArray
    residual_ut: float
    parameters: dict[str, tuple[float, float, float]]
    status: int
    message: str
    #: per group of frames (self_calibrate's `groups`): each global's posterior sd from those
    #: frames and the priors alone, display units — what that recording identified
    group_sd: dict[str, dict[str, float]] = field(default_factory=dict)



def self_calibrate(geom: Geometry, readings: FloatArray, usable: NDArray[np.bool_],
                   initial_states: FloatArray, initial_background_h: FloatArray,
                   noise_ut: float, priors: Priors = Priors(),
                   model: FieldModel = "cylinder",
                   state_mean: FloatArray | None = None,
                   anchored: bool = False,
                   state_sd: FloatArray | None = None,
                   groups: dict[str, slice] | None = None,
                   bounds: tuple[FloatArray, FloatArray] | None = None) -> SelfCalibration:
    """Bundle adjustment. readings (F, N, 3) µT in sensor axes (iron-calibrated), usable
    (F, N, 3); initial_states (F, K, 3) rad; initial_background_h (3,) µT; state_mean
    (F, K, 3) rad: where the states' priors are centred (None: 0); state_sd (F, K, 3) rad:
    their widths per frame (None: the priors' MCP, PIP and ab/adduction σ). anchored: the readings
    are changes from the open hand (rest readings subtracted), so the model's open-hand
    readings are subtracted too and the uniform background is held at 0. groups: name → the
    frames of one recording, for `group_sd`."""
    fit_sensors = priors.sensor_m > 0
    problem = _Problem(geom, readings, usable, noise_ut, model, fit_sensors, anchored,
                       priors.tilt_rad > 0)
    k = geom.n_fingers
    n_sensor = 3 * geom.n_sensors if fit_sensors else 0
    n_glob = 4 + 10 * k + n_sensor
    background_sd = 1e-6 if anchored else priors.background_ut
    global_sd = np.concatenate([[priors.gain], np.full(3, background_sd),
                                np.full(3 * k, priors.mcp_m),
                                np.full(3 * k, priors.bone_m), np.full(2 * k, priors.magnet_m),
                                np.full(2 * k, priors.tilt_rad if priors.tilt_rad > 0 else HELD),
                                np.full(n_sensor, priors.sensor_m)])
    widths = np.tile([priors.mcp_rad, priors.pip_rad, priors.abd_rad], k) if state_sd is None \
        else state_sd.reshape(state_sd.shape[0], -1)
    g0 = np.concatenate([[0.0], initial_background_h, np.zeros(n_glob - 4)])
    x0 = initial_states.reshape(initial_states.shape[0], -1)
    if bounds is None:
        within = thesis_bounded(geom)
        bounds = (within.lower, within.upper)
    lo, hi = bounds
    fit = solve_bundle(problem.residuals, problem.linearise, g0, x0, lo.ravel(),
                       hi.ravel(), GaussianPriors(g0.copy(), global_sd, widths,
                                                     None if state_mean is None else
                                                     state_mean.reshape(x0.shape)))
    corr = problem.correction(fit.globals)
    r = problem.residuals(fit.globals, fit.states) * noise_ut
    residual = float(np.sqrt(np.sum(r ** 2) / max(int(problem.mask.sum()), 1)))
    try:
        sd = np.sqrt(np.maximum(np.diag(np.linalg.inv(fit.information)), 0.0))
    except np.linalg.LinAlgError:
        sd = np.full(n_glob, np.nan)
    message = "converged" if fit.status == 0 else "iteration limit reached"
    report = _report(fit.globals, sd, global_sd, geom)
    group_sd: dict[str, dict[str, float]] = {}
    if groups:
        _, jg, jx = problem.linearise(fit.globals, fit.states)
        per_frame = frame_information(jg, jx, widths)
        for name, frames in groups.items():
            info = per_frame[frames].sum(axis=0) + np.diag(1.0 / global_sd ** 2)
            try:
                alone = np.sqrt(np.maximum(np.diag(np.linalg.inv(info)), 0.0))
            except np.linalg.LinAlgError:
                alone = np.full(n_glob, np.nan)
            shown = _report(fit.globals, alone, global_sd, geom)
            group_sd[name] = {key: value[1] for key, value in shown.items()}
    return SelfCalibration(corr, fit.states.reshape(initial_states.shape), residual,
                           report, fit.status, message, group_sd)


class _Problem:
    """Per-frame residuals (data over σ, masked) and their Jacobians on the compiled model.

    Globals: gain − 1, background (3), MCP deltas (3K), bone deltas (3K), magnet offsets
    across the bone (lateral, dorsal; 2K), magnet tilts (lateral, dorsal rad; 2K, held unless
    fit_tilt), with fit_sensors the sensor position deltas (3N).
    States: each frame's finger states (3K)."""

    def __init__(self, geom: Geometry, readings: FloatArray, usable: NDArray[np.bool_],
                 noise_ut: float, model: FieldModel, fit_sensors: bool,
                 anchored: bool = False, fit_tilt: bool = False) -> None:
        self.geom, self.model_kind, self.fit_sensors = geom, model, fit_sensors
        self.anchored, self.fit_tilt = anchored, fit_tilt
        n_frames, m = readings.shape[0], 3 * geom.n_sensors
        self.mask = usable.reshape(n_frames, m).astype(bool)
        self.weight = self.mask / noise_ut
        self.y = np.where(self.mask, readings.reshape(n_frames, m), 0.0)
        self.basis = uniform_basis(geom)  # (3N, 3)

    def correction(self, g: FloatArray) -> RigCorrection:
        k = self.geom.n_fingers
        offset = np.zeros((k, 3))
        offset[:, 1:] = g[4 + 6 * k:4 + 8 * k].reshape(k, 2)
        return RigCorrection(1.0 + g[0], g[1:4], g[4:4 + 3 * k].reshape(k, 3),
                             g[4 + 3 * k:4 + 6 * k].reshape(k, 3), offset,
                             g[4 + 10 * k:].reshape(-1, 3) if self.fit_sensors
                             else np.zeros((self.geom.n_sensors, 3)),
                             g[4 + 8 * k:4 + 10 * k].reshape(k, 2))

    def _model(self, g: FloatArray) -> _core.Model:
        return compiled_model(self.correction(g).apply(self.geom), self.model_kind)

    def _finger_globals(self, f: int) -> list[int]:
        """The globals that move finger f's magnet: its MCP (3), bones (3), magnet offset (2)
        and, when fitted, its magnet's tilt (2)."""
        k = self.geom.n_fingers
        tilt = [4 + 8 * k + 2 * f, 5 + 8 * k + 2 * f] if self.fit_tilt else []
        return [*range(4 + 3 * f, 7 + 3 * f), *range(4 + 3 * k + 3 * f, 7 + 3 * k + 3 * f),
                4 + 6 * k + 2 * f, 5 + 6 * k + 2 * f, *tilt]

    def _finger_columns(self, g: FloatArray, xs: FloatArray, f: int) -> FloatArray:
        """∂ magnets' readings / ∂ finger f's globals, (F, 3N, 8 or 10), by forward differences of
        that finger's share alone (the only one they move)."""
        xf = np.ascontiguousarray(xs[:, 3 * f:3 * f + 3])
        base = self._fields(self._finger_model(g, f), xf)
        index = self._finger_globals(f)
        out = np.empty((*base.shape, len(index)))
        for c, j in enumerate(index):
            step = np.zeros_like(g)
            step[j] = DIFF_STEP_M
            out[:, :, c] = -(self._fields(self._finger_model(g + step, f), xf) - base) / DIFF_STEP_M
        return out

    def _finger_model(self, g: FloatArray, f: int) -> _core.Model:
        return compiled_model(one_finger(self.correction(g).apply(self.geom), f), self.model_kind)

    def _data(self, magnets: FloatArray, g: FloatArray) -> FloatArray:
        out: FloatArray = (self.y - magnets - self.basis @ g[1:4]) * self.weight
        return out

    def _fields(self, model: _core.Model, xs: FloatArray) -> FloatArray:
        """The magnets' readings, relative to the open hand's when anchored."""
        out: FloatArray = model.predict(xs)
        if self.anchored:
            out -= model.predict(np.zeros((1, xs.shape[1])))
        return out

    def residuals(self, g: FloatArray, x: FloatArray) -> FloatArray:
        return self._data(self._fields(self._model(g), np.ascontiguousarray(x)), g)

    def linearise(self, g: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        model = self._model(g)
        xs = np.ascontiguousarray(x)
        magnets = self._fields(model, xs)
        r = self._data(magnets, g)
        jg = np.zeros((*r.shape, g.size))
        jg[:, :, 0] = -magnets / (1.0 + g[0])  # the field is linear in the gain
        jg[:, :, 1:4] = -self.basis
        k = self.geom.n_fingers
        for f in range(k):
            jg[:, :, self._finger_globals(f)] = self._finger_columns(g, xs, f)
        if self.fit_sensors:
            # a sensor's readings depend on its own position only: moving every sensor along
            # one axis at once gives all of their derivatives along it from one prediction
            first = 4 + 10 * k
            for axis in range(3):
                step = np.zeros_like(g)
                step[first + axis::3] = DIFF_STEP_M
                moved = -(self._fields(self._model(g + step), xs) - magnets) / DIFF_STEP_M
                for n in range(self.geom.n_sensors):
                    rows = slice(3 * n, 3 * n + 3)
                    jg[:, rows, first + 3 * n + axis] = moved[:, rows]
        jg *= self.weight[:, :, None]
        jx = -model.jacobians(xs)
        jx *= self.weight[:, :, None]
        return r, jg, jx


def _report(g: FloatArray, sd: FloatArray, prior: FloatArray,
            geom: Geometry) -> dict[str, tuple[float, float, float]]:
    """Every global as (estimate, posterior sd, prior sd) in display units (gain: 1,
    background: µT, lengths: mm)."""
    names = ["gain"] + [f"background_{a}_uT" for a in "xyz"]
    names += [f"{f}_mcp_{a}_mm" for f in geom.fingers for a in "xyz"]
    names += [f"{f}_{b}_mm" for f in geom.fingers for b in ("proximal", "middle", "distal")]
    names += [f"{f}_magnet_{side}_mm" for f in geom.fingers for side in ("lateral", "dorsal")]
    names += [f"{f}_magnet_tilt_{side}_deg" for f in geom.fingers
              for side in ("lateral", "dorsal")]
    if g.size > len(names):
        names += [f"{s}_position_{a}_mm" for s in geom.sensor_ids for a in "xyz"]
    k = geom.n_fingers
    scale = np.concatenate([[1.0, 1.0, 1.0, 1.0], np.full(8 * k, 1e3),
                            np.full(2 * k, np.degrees(1.0)), np.full(g.size - 4 - 10 * k, 1e3)])
    value = g + np.concatenate([[1.0], np.zeros(g.size - 1)])
    return {name: (float(value[i] * scale[i]), float(sd[i] * scale[i]), float(prior[i] * scale[i]))
            for i, name in enumerate(names) if prior[i] != HELD}
