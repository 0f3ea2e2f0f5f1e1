"""Rig self-calibration: a bundle adjustment over the fitting gesture's frames.

Unknowns: the finger states of every used frame, and the rig corrections — a common gain
(effective remanence × sensor gain), the uniform background field in the hand frame (the same
vector at every sensor of the rigid bracket), each finger's MCP joint centre, bone lengths and
the magnet's mounting offset across the distal bone (lateral, dorsal; the offset along the bone
is the distal length).
The caliper values are priors (σ given below); PIP/DIP and ab/adduction have priors at 0
because the gesture keeps them straight. From one frame this is hopeless (the thesis found so);
over hundreds of frames with the priors it is well posed, and the posterior standard
deviations say which corrections the gesture identified.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix, lil_matrix

from estimator.model import FieldModel, Geometry, field_at_sensors

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Priors:
    """Prior standard deviations: gain (relative), lengths (m), angles (rad).

    Caliper values are off by up to ±3 mm, yet the defaults hold them at 0.3 mm and the
    magnet's offset at 1 mm: the gesture (MCP only, PIP straight) cannot tell the bones
    apart, and with realistic priors the free directions soaked up small model errors. Over
    sample-real1 and five simulated gloves (bench/pipeline.py) σ = 2 mm / 3 mm gave 3.4° and
    2.7° mean error, these values 1.35° and 1.7° (README, "Calibration")."""

    gain: float = 0.05
    mcp_m: float = 0.0003
    bone_m: float = 0.0003
    magnet_m: float = 0.001
    pip_rad: float = np.radians(8.0)
    abd_rad: float = np.radians(5.0)


@dataclass(frozen=True)
class RigCorrection:
    """gain: multiplies the magnets' field; background_h (3,) µT: uniform field in the hand
    frame; mcp_delta, bone_delta, offset_delta (K, 3) m: added to the caliper values and to the
    magnets' mounting offsets."""

    gain: float
    background_h: FloatArray
    mcp_delta: FloatArray
    bone_delta: FloatArray
    offset_delta: FloatArray

    def apply(self, geom: Geometry) -> Geometry:
        return replace(geom, mcp=geom.mcp + self.mcp_delta, bones=geom.bones + self.bone_delta,
                       magnet_offset=geom.magnet_offset + self.offset_delta,
                       remanence=geom.remanence * self.gain)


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

    def identified(self, ratio: float = 0.5) -> list[str]:
        """Parameters whose posterior sd is below `ratio` of the prior's (or that had none)."""
        return [name for name, (_, sd, prior) in self.parameters.items()
                if not np.isfinite(prior) or sd < ratio * prior]


def self_calibrate(geom: Geometry, readings: FloatArray, usable: NDArray[np.bool_],
                   initial_states: FloatArray, initial_background_h: FloatArray,
                   noise_ut: float, priors: Priors = Priors(),
                   model: FieldModel = "cylinder") -> SelfCalibration:
    """Bundle adjustment. readings (F, N, 3) µT in sensor axes (iron-calibrated), usable
    (F, N, 3); initial_states (F, K, 3) rad; initial_background_h (3,) µT."""
    n_frames, k = initial_states.shape[0], geom.n_fingers
    n_glob = 4 + 8 * k
    rot = geom.sensor_rotations  # (N, 3, 3)
    mask = usable.astype(bool)
    y = np.where(mask, readings, 0.0)
    lower = np.concatenate([np.full(n_glob, -np.inf), np.tile(geom.lower.ravel(), n_frames)])
    upper = np.concatenate([np.full(n_glob, np.inf), np.tile(geom.upper.ravel(), n_frames)])
    x0 = np.concatenate([[0.0], initial_background_h, np.zeros(8 * k),
                         np.clip(initial_states, geom.lower, geom.upper).ravel()])
    x0 = np.clip(x0, lower + 1e-9, upper - 1e-9)

    def unpack(x: FloatArray) -> tuple[RigCorrection, FloatArray]:
        offset = np.zeros((k, 3))
        offset[:, 1:] = x[4 + 6 * k:n_glob].reshape(k, 2)
        corr = RigCorrection(1.0 + x[0], x[1:4], x[4:4 + 3 * k].reshape(k, 3),
                             x[4 + 3 * k:4 + 6 * k].reshape(k, 3), offset)
        return corr, x[n_glob:].reshape(n_frames, k, 3)

    def residuals(x: FloatArray) -> FloatArray:
        corr, states = unpack(x)
        field = field_at_sensors(corr.apply(geom), states, model) + corr.background_h
        predicted = np.einsum("nji,fnj->fni", rot, field)
        data = np.where(mask, y - predicted, 0.0).ravel() / noise_ut
        prior = np.concatenate([[x[0] / priors.gain],
                                corr.mcp_delta.ravel() / priors.mcp_m,
                                corr.bone_delta.ravel() / priors.bone_m,
                                corr.offset_delta[:, 1:].ravel() / priors.magnet_m,
                                states[:, :, 1].ravel() / priors.pip_rad,
                                states[:, :, 2].ravel() / priors.abd_rad])
        return np.concatenate([data, prior])

    n_data = n_frames * geom.n_sensors * 3
    n_res = n_data + 1 + 8 * k + 2 * n_frames * k
    sparsity = lil_matrix((n_res, n_glob + 3 * k * n_frames), dtype=int)
    per_frame = geom.n_sensors * 3
    for f in range(n_frames):
        rows = slice(f * per_frame, (f + 1) * per_frame)
        sparsity[rows, :n_glob] = 1
        sparsity[rows, n_glob + 3 * k * f:n_glob + 3 * k * (f + 1)] = 1
    row = n_data
    for j in range(1 + 8 * k):
        sparsity[row + j, 0 if j == 0 else 4 + (j - 1)] = 1
    row += 1 + 8 * k
    for joint in (1, 2):
        for f in range(n_frames):
            for finger in range(k):
                sparsity[row, n_glob + 3 * k * f + 3 * finger + joint] = 1
                row += 1
    fit = least_squares(residuals, x0, jac_sparsity=sparsity, bounds=(lower, upper),
                        x_scale="jac", max_nfev=200)
    corr, states = unpack(fit.x)
    data = fit.fun[:n_data] * noise_ut
    residual = float(np.sqrt(np.sum(data ** 2) / max(int(mask.sum()), 1)))
    parameters = _posterior(fit.jac, n_glob, k, geom, fit.x, priors)
    return SelfCalibration(corr, states, residual, parameters, int(fit.status), str(fit.message))


def _posterior(jac: Any, n_glob: int, k: int, geom: Geometry, x: FloatArray,
               priors: Priors) -> dict[str, tuple[float, float, float]]:
    """Marginal posterior sd of the global parameters (Gauss–Newton covariance; its block of
    the globals is their marginal, the per-frame states integrated out)."""
    j = csr_matrix(jac)  # sparse, as least_squares returns it with jac_sparsity
    info = (j.T @ j).toarray()
    try:
        cov = np.linalg.pinv(info)[:n_glob, :n_glob]
    except np.linalg.LinAlgError:
        cov = np.full((n_glob, n_glob), np.nan)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    out: dict[str, tuple[float, float, float]] = {"gain": (1.0 + x[0], sd[0], priors.gain)}
    for i, axis in enumerate("xyz"):
        out[f"background_{axis}_uT"] = (x[1 + i], sd[1 + i], np.inf)
    for f, name in enumerate(geom.fingers):
        for i, axis in enumerate("xyz"):
            p = 4 + 3 * f + i
            out[f"{name}_mcp_{axis}_mm"] = (1e3 * x[p], 1e3 * sd[p], 1e3 * priors.mcp_m)
        for i, bone in enumerate(("proximal", "middle", "distal")):
            p = 4 + 3 * k + 3 * f + i
            out[f"{name}_{bone}_mm"] = (1e3 * x[p], 1e3 * sd[p], 1e3 * priors.bone_m)
        for i, side in enumerate(("lateral", "dorsal")):
            p = 4 + 6 * k + 2 * f + i
            out[f"{name}_magnet_{side}_mm"] = (1e3 * x[p], 1e3 * sd[p], 1e3 * priors.magnet_m)
    return out
