"""Each estimated angle's standard uncertainty (degrees), calibration included.

The solver weighs every reading with the sensor noise σ, but on a calibrated glove the noise is
the smallest part of the error: the fitted rig (gain, joint centres, bone lengths, magnet
offsets, sensor positions) is only as good as the calibration recordings made it, and the
field model misses what the hand does beyond it (a DIP that is not 2/3 of the PIP, a tilted
magnet). Such errors move the predicted field by roughly a fixed share of its size (a 2 % gain
error by 2 %; a joint centre δr off, at distance r, by about 3 δr / r), so each reading is given
an error variance

    v_m = s² σ² + (relative · |b_n|)² + absolute²,

with |b_n| the magnets' predicted field magnitude at row m's sensor, and s² the residual's
inflation of the noise (χ² per degree of freedom, at least 1: a frame the model fits worse
than the noise carries more error than the noise). The states' covariance is then the
Gauss–Newton posterior under those variances with the priors the solver uses (the ab/adduction
prior at its wide σ, and a flat prior over each angle's bounds so that a state the readings do
not see is not given more certainty than its range):

    C = (Jᵀ V⁻¹ J + P)⁻¹,        J = ∂ readings / ∂ state at the solution,

and, where the uniform background field is estimated with the poses, J carries its three
columns too and C is their marginal over the states (the field soaks up part of what the
readings say). Offline, with a fit that has alternative rigs, the poses are the median of
several rigs' estimates (estimator.consensus); how far they disagree is what the recordings
could not decide, and their spread is added: sd² = diag C + (spread_scale · spread)² + floor².
DIP is 2/3 of PIP, so its sd is 2/3 of PIP's.

The constants (UncertaintyModel) were chosen on some of the shared gloves and simulated ones
and checked on others (bench/uncertainty.py; docs/notes/2026-12-24-uncertainty.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.kinematics import LOWER_BOUNDS, UPPER_BOUNDS
from estimator.solver.options import EstimateOptions

FloatArray = NDArray[np.float64]
#: σ (rad) of the flat prior over each angle's bounds: a uniform spread over the widest range
#: (kinematics' bounds) has this standard deviation; it only matters where the readings say
#: (almost) nothing of a state, and keeps C finite there
RANGE_SD = (UPPER_BOUNDS - LOWER_BOUNDS) / np.sqrt(12.0)
#: DIP = 2/3 PIP (docs/conventions.md): its sd is this share of PIP's
DIP_SHARE = 2.0 / 3.0


@dataclass(frozen=True)
class UncertaintyModel:
    """The error model's constants. relative: the share of the magnets' field (at each sensor)
    the calibrated model may be off by; absolute_ut: an error (µT) every reading may carry
    beyond the noise; inflate: scale the noise by the residual's χ² per degree of freedom
    (at least 1); spread_scale: the factor on the alternative rigs' spread (their standard
    deviation per angle); floor_deg: an sd below which no angle is given; motion_deg: σ of a
    Gaussian prior on every state standing for what the motion model carries from the
    neighbouring frames (a single frame of four fingers alone can leave one finger's flexion
    and a neighbour's nearly indistinguishable: at 0.5 µT noise the Gauss–Newton sd of a
    frame alone is tens of degrees on the example rig, while the smoothed track is within a
    few); inf: none."""

    relative: float
    absolute_ut: float
    floor_deg: float
    spread_scale: float = 1.0
    inflate: bool = True
    motion_deg: float = np.inf


#: offline (smoother, rig refined on the recording, median of rigs), chosen with
#: `bench/uncertainty.py --variant glide --choose` on the chosen-on gloves (real4x8-1…4,
#: real4-1, clinic4x8-1 and simulated 4/8, 4/4, 1/4): the least median sd (6.3°) among the
#: candidates whose pooled ±2 sd coverage is 95–97 %. The calibration term is 2 % of each
#: sensor's magnet field (a gain or joint-centre error of that size); 0.5 µT on every reading
#: (what the iron calibration and quantisation leave; 0–1 µT changed the median sd by 0.05°);
#: the smoother's motion prior as 8° per angle; the median's rigs' spread as it is (a factor of
#: 2 changed nothing measurable: 4/4 gloves are few of the frames); a 2° floor
OFFLINE = UncertaintyModel(relative=0.02, absolute_ut=0.5, floor_deg=2.0, spread_scale=1.0,
                           motion_deg=8.0)
#: live (causal filter, one rig, no look ahead): its errors are larger, and a filter carries
#: less from neighbouring frames than a smoother: chosen the same way, the motion prior 16°
#: (median sd 9.4°)
LIVE = UncertaintyModel(relative=0.02, absolute_ut=0.5, floor_deg=2.0, spread_scale=1.0,
                        motion_deg=16.0)
#: the pure noise-propagation model (no calibration term, no inflation, no floor): the
#: Gauss–Newton covariance of the noise alone, for tests and comparison
NOISE_ONLY = UncertaintyModel(relative=0.0, absolute_ut=0.0, floor_deg=0.0, inflate=False)


def prior_sd(options: EstimateOptions, n_fingers: int) -> FloatArray:
    """σ (3K,) rad of the priors the covariance takes for each state: the flat prior over the
    bounds (RANGE_SD), and for ab/adduction the solver's pose prior (with several fingers its
    tight core: the estimates stay within its yield on almost every frame)."""
    sd, _, _ = options.pose_prior(n_fingers)
    out: FloatArray = np.minimum(np.tile(RANGE_SD, n_fingers), sd)
    return out


def state_covariance(jac: FloatArray, usable: NDArray[np.bool_], field_ut: FloatArray,
                     noise_ut: FloatArray | float, residual_ut: FloatArray, prior: FloatArray,
                     model: UncertaintyModel, nuisance: FloatArray | None = None) -> FloatArray:
    """The states' covariance (F, P, P) rad² per frame.

    jac (F, M, P): ∂ reading / ∂ state (µT/rad) at each frame's solution, M = 3N rows in
    sensor order (x, y, z per sensor), P = 3K states (θ_MCP, θ_PIP, φ_MCP per finger);
    usable (F, M): the rows the solver used as readings; field_ut (F, M): the magnets'
    predicted readings (µT); noise_ut (F,) or scalar: σ the solver weighed with (µT);
    residual_ut (F,): RMS residual per used reading (µT), NaN taken as no inflation; prior
    (P,) rad: σ of each state's prior (inf: none); nuisance (M, Q) or None: readings per unit
    of further unknowns solved along with the states (the uniform field,
    estimator.model.uniform_basis), whose uncertainty is marginalised out.
    """
    f, m, p = jac.shape
    sigma = np.broadcast_to(np.asarray(noise_ut, dtype=float), (f,))
    magnitude = np.linalg.norm(field_ut.reshape(f, m // 3, 3), axis=2)  # (F, N)
    magnitude = np.repeat(magnitude, 3, axis=1)
    q = 0 if nuisance is None else nuisance.shape[1]
    n_used = usable.sum(axis=1)
    scale = np.ones(f)
    if model.inflate:
        dof = n_used - p - q
        chi2 = n_used * np.nan_to_num(residual_ut, nan=0.0) ** 2 / sigma ** 2
        scale = np.where(dof > 0, np.maximum(1.0, chi2 / np.maximum(dof, 1)), 1.0)
    variance = ((scale * sigma ** 2)[:, None] + (model.relative * magnitude) ** 2
                + model.absolute_ut ** 2)
    weight = np.where(usable, 1.0 / variance, 0.0)  # (F, M)
    full = jac if nuisance is None else np.concatenate(
        [jac, np.broadcast_to(nuisance, (f, m, q))], axis=2)
    info = np.einsum("fmi,fm,fmj->fij", full, weight, full)
    motion = np.radians(model.motion_deg)
    precision = np.concatenate([np.where(np.isfinite(prior), 1.0 / prior ** 2, 0.0)
                                + (1.0 / motion ** 2 if np.isfinite(motion) else 0.0),
                                np.full(q, 1e-12)])  # a nuisance no reading sees is held
    info[:, np.arange(p + q), np.arange(p + q)] += precision
    cov: FloatArray = np.linalg.inv(info)[:, :p, :p]
    return cov


def angle_sd(cov: FloatArray, model: UncertaintyModel,
             spread: FloatArray | None = None) -> FloatArray:
    """Each angle's sd (F, K, 4) degrees in the pose file's order (θ_MCP, θ_PIP, θ_DIP, φ_MCP)
    from the states' covariance (F, 3K, 3K) rad², the alternative rigs' spread (F, K, 3) rad
    per state (None: one rig) and the model's floor."""
    f, p, _ = cov.shape
    variance = np.degrees(np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0))) ** 2
    variance = variance.reshape(f, p // 3, 3)
    if spread is not None:
        variance = variance + (model.spread_scale * np.degrees(np.nan_to_num(spread))) ** 2
    sd = np.sqrt(variance + model.floor_deg ** 2)
    return np.stack([sd[..., 0], sd[..., 1], DIP_SHARE * sd[..., 1], sd[..., 2]], axis=-1)


def rigs_spread(states: Sequence[FloatArray]) -> FloatArray | None:
    """The standard deviation (F, K, 3) rad over several rigs' estimates (each (F, K, 3),
    NaN where one failed) of each state, 0 where fewer than two have it; None for one rig."""
    if len(states) < 2:
        return None
    stacked = np.stack(states)
    finite = np.isfinite(stacked)
    have = finite.sum(axis=0)
    values = np.where(finite, stacked, 0.0)
    mean = values.sum(axis=0) / np.maximum(have, 1)
    squares = np.sum(np.where(finite, (values - mean) ** 2, 0.0), axis=0)
    out: FloatArray = np.where(have >= 2, np.sqrt(squares / np.maximum(have - 1, 1)), 0.0)
    return out


@dataclass(frozen=True)
class SdInputs:
    """What the sd of F solved frames is made from (state_covariance's arguments, spread
    (F, K, 3) rad or None), kept apart from the constants so that bench/uncertainty.py can
    try others on the same solves."""

    jac: FloatArray
    usable: NDArray[np.bool_]
    field_ut: FloatArray
    noise_ut: FloatArray
    residual_ut: FloatArray
    prior: FloatArray
    nuisance: FloatArray | None = None
    spread: FloatArray | None = None

    def sd(self, constants: UncertaintyModel) -> FloatArray:
        """(F, K, 4) degrees, pose file order."""
        cov = state_covariance(self.jac, self.usable, self.field_ut, self.noise_ut,
                               self.residual_ut, self.prior, constants, self.nuisance)
        return angle_sd(cov, constants, self.spread)


def sd_inputs(model: _core.Model, states: FloatArray, usable: NDArray[np.bool_],
              noise_ut: float, residual_ut: FloatArray, options: EstimateOptions,
              nuisance: FloatArray | None = None,
              spread: FloatArray | None = None) -> tuple[NDArray[np.bool_], SdInputs]:
    """The solved frames (F,) of states (F, K, 3) rad (NaN where failed) and their SdInputs:
    the model's Jacobian and predicted readings there, usable (F, 3N) the rows read, noise σ
    (µT), residual_ut (F,) µT, the options' priors (prior_sd), nuisance and spread as
    SdInputs has them."""
    n, k, _ = states.shape
    flat = states.reshape(n, -1)
    solved = np.all(np.isfinite(flat), axis=1)
    x = np.ascontiguousarray(flat[solved])
    return solved, SdInputs(model.jacobians(x), usable[solved], model.predict(x),
                            np.full(x.shape[0], float(noise_ut)), residual_ut[solved],
                            prior_sd(options, k), nuisance,
                            None if spread is None else spread[solved])


def frames_sd(solved: NDArray[np.bool_], inputs: SdInputs, constants: UncertaintyModel,
              n_fingers: int) -> FloatArray:
    """sd (F, K, 4) degrees of every frame, NaN rows where not solved."""
    out = np.full((solved.shape[0], n_fingers, 4), np.nan)
    if np.any(solved):
        out[solved] = inputs.sd(constants)
    return out
