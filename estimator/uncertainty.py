"""Each estimated angle's standard uncertainty (degrees), calibration included.

The solver weighs every reading with the sensor noise σ, but on a calibrated glove the noise is
the smallest part of the error: the fitted rig (gain, joint centres, bone lengths, magnet
offsets, sensor positions) is only as good as the calibration recordings made it, and the
field model misses what the hand does beyond it (a DIP that is not 2/3 of the PIP, a tilted
magnet). Such errors move the predicted field by roughly a fixed share of its size (a 2 % gain
error by 2 %; a joint centre δr off, at distance r, by about 3 δr / r), so each reading is given
an error variance

    v_m = s² σ² + (relative · |Δb_n|)² + absolute²,

with |Δb_n| the magnets' predicted field at row m's sensor (where the fit anchors the open hand
on each sensor's rest reading, its change from the open hand: the fitted model is exact
there), and s² the residual's inflation of the noise (χ² per degree of freedom, at least 1).
The states' covariance is then the Gauss–Newton posterior under those variances with the
priors the solver uses (the ab/adduction pose prior, the one-sided prior below straight where
a state is pushed against it, a flat prior over the bounds) and a Gaussian per angle standing
for what the motion model carries from the neighbouring frames:

    C = (Jᵀ V⁻¹ J + P)⁻¹,        J = ∂ readings / ∂ state at the solution,

and, where the uniform background field is estimated with the poses, J carries its three
columns too and C is their marginal over the states. Offline, with a fit that has alternative
rigs, the poses are the median of several rigs' estimates (estimator.consensus); how far they
disagree is what the recordings could not decide, and their spread is added:
sd² = diag C + (spread_scale · spread)² + floor². DIP is 2/3 of PIP, so its sd is 2/3 of PIP's.

The constants (OFFLINE, LIVE) were chosen on some of the shared gloves and simulated ones and
checked on the others (bench/uncertainty.py; docs/notes/2026-12-24-uncertainty.md, which also
says where the sd is too wide, at a fist, and too narrow, in mid-flexion).
"""

from __future__ import annotations

import math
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
    few); inf: none. anchored: where the fit anchors the open hand on each sensor's rest
    reading (several fingers), the calibration term is a share of the field's change from
    the open hand rather than of the field itself: the fitted model is exact there."""

    relative: float
    absolute_ut: float
    floor_deg: float
    spread_scale: float = 1.0
    inflate: bool = True
    motion_deg: float = np.inf
    anchored: bool = True


#: offline (smoother, rig refined on the recording, median of rigs), chosen with
#: `bench/uncertainty.py --variant glide --choose` on the chosen-on gloves (real4x8-1…4,
#: real4-1, clinic4x8-1, simulated 4/8, 4/4 and 1/4): among the candidates whose pooled ±2 sd
#: coverage is 95–97 %, the median sd is 3.50–3.55° for the first ten, and this one keeps the
#: worst glove best covered (89 %). The calibration term: 12 % of the change of each sensor's
#: magnet field from the open hand, where the fit anchors it (the gain, joint-centre and bone
#: errors a gesture leaves show where the fingers are bent); 0.5 µT on every reading (what the
#: iron calibration and quantisation leave; 0–1 µT moved the median sd by 0.02°); the
#: smoother's motion prior as 16° per angle; twice the median's rigs' spread; a 0.5° floor
OFFLINE = UncertaintyModel(relative=0.12, absolute_ut=0.5, floor_deg=0.5, spread_scale=2.0,
                           motion_deg=16.0, anchored=True)
#: live (causal filter, one rig, no look ahead), chosen the same way (median sd 3.95°, worst
#: chosen-on glove 89 %): a filter carries less from neighbouring frames (motion prior 64°),
#: and its errors follow the field itself rather than its change from the open hand (8 %)
LIVE = UncertaintyModel(relative=0.08, absolute_ut=0.5, floor_deg=0.5, spread_scale=1.0,
                        motion_deg=64.0, anchored=False)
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
                     model: UncertaintyModel, nuisance: FloatArray | None = None,
                     open_ut: FloatArray | None = None,
                     soft: tuple[FloatArray, FloatArray, FloatArray] | None = None
                     ) -> FloatArray:
    """The states' covariance (F, P, P) rad² per frame.

    jac (F, M, P): ∂ reading / ∂ state (µT/rad) at each frame's solution, M = 3N rows in
    sensor order (x, y, z per sensor), P = 3K states (θ_MCP, θ_PIP, φ_MCP per finger);
    usable (F, M): the rows the solver used as readings; field_ut (F, M): the magnets'
    predicted readings (µT); noise_ut (F,) or scalar: σ the solver weighed with (µT);
    residual_ut (F,): RMS residual per used reading (µT), NaN taken as no inflation; prior
    (P,) rad: σ of each state's prior (inf: none); nuisance (M, Q) or None: readings per unit
    of further unknowns solved along with the states (the uniform field,
    estimator.model.uniform_basis), whose uncertainty is marginalised out; open_ut (M,) or
    None: the magnets' readings at the open hand where the fit anchors them (the calibration
    term is then a share of field_ut − open_ut, with model.anchored); soft: (states (F, P)
    rad, lower (P,) rad, information (P,) 1/rad²) of the solver's one-sided prior below
    straight, whose curvature counts where a state is below its lower end.
    """
    f, m, p = jac.shape
    sigma2 = np.broadcast_to(np.asarray(noise_ut, dtype=float), (f,)) ** 2
    change = field_ut - open_ut if (open_ut is not None and model.anchored) else field_ut
    squares = change.reshape(f, m // 3, 3) ** 2
    magnitude2 = np.repeat(squares.sum(axis=2), 3, axis=1)  # (F, M): |b|² of each row's sensor
    q = 0 if nuisance is None else nuisance.shape[1]
    scale = np.ones(f)
    if model.inflate:
        n_used = usable.sum(axis=1)
        dof = n_used - p - q
        r = np.where(np.isnan(residual_ut), 0.0, residual_ut)
        chi2 = n_used * r * r / sigma2
        scale = np.where(dof > 0, np.maximum(1.0, chi2 / np.maximum(dof, 1)), 1.0)
    variance = ((scale * sigma2)[:, None] + model.relative ** 2 * magnitude2
                + model.absolute_ut ** 2)
    weight = np.where(usable, 1.0 / variance, 0.0)  # (F, M)
    full = jac if nuisance is None else np.concatenate(
        [jac, np.broadcast_to(nuisance, (f, m, q))], axis=2)
    info = np.matmul(full.transpose(0, 2, 1) * weight[:, None, :], full)  # Jᵀ V⁻¹ J
    motion = math.radians(model.motion_deg)
    precision = np.zeros(p + q)
    finite = np.isfinite(prior)
    precision[:p][finite] = 1.0 / prior[finite] ** 2
    precision[:p] += 1.0 / motion ** 2 if math.isfinite(motion) else 0.0
    precision[p:] = 1e-12  # a nuisance no reading sees is held
    diagonal = info.reshape(f, -1)[:, ::p + q + 1]  # a view of each frame's diagonal
    diagonal += precision
    if soft is not None:
        states, lower, information = soft
        diagonal[:, :p] += np.where(states < lower, information, 0.0)
    cov: FloatArray = np.linalg.inv(info)[:, :p, :p]
    return cov


def angle_sd(cov: FloatArray, model: UncertaintyModel,
             spread: FloatArray | None = None) -> FloatArray:
    """Each angle's sd (F, K, 4) degrees in the pose file's order (θ_MCP, θ_PIP, θ_DIP, φ_MCP)
    from the states' covariance (F, 3K, 3K) rad², the alternative rigs' spread (F, K, 3) rad
    per state (None: one rig) and the model's floor."""
    f, p, _ = cov.shape
    variance = np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0).reshape(f, p // 3, 3)
    variance = variance * np.degrees(1.0) ** 2
    if spread is not None:
        variance = variance + (model.spread_scale * np.degrees(np.nan_to_num(spread))) ** 2
    sd = np.sqrt(variance + model.floor_deg ** 2)
    out = np.empty((f, p // 3, 4))
    out[..., [0, 1, 3]] = sd
    out[..., 2] = DIP_SHARE * sd[..., 1]
    return out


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
    """What the sd of F solved frames is made from (state_covariance's arguments: states
    (F, P) rad, the soft prior's lower end and information (P,) or None, the open hand's
    readings (M,) or None; spread (F, K, 3) rad or None), kept apart from the constants so
    that bench/uncertainty.py can try others on the same solves."""

    jac: FloatArray
    usable: NDArray[np.bool_]
    field_ut: FloatArray
    noise_ut: FloatArray
    residual_ut: FloatArray
    prior: FloatArray
    states: FloatArray
    soft_lower: FloatArray | None = None
    soft_info: FloatArray | None = None
    open_ut: FloatArray | None = None
    nuisance: FloatArray | None = None
    spread: FloatArray | None = None

    def sd(self, constants: UncertaintyModel) -> FloatArray:
        """(F, K, 4) degrees, pose file order."""
        soft = None if self.soft_lower is None or self.soft_info is None else (
            self.states, self.soft_lower, self.soft_info)
        cov = state_covariance(self.jac, self.usable, self.field_ut, self.noise_ut,
                               self.residual_ut, self.prior, constants, self.nuisance,
                               self.open_ut, soft)
        return angle_sd(cov, constants, self.spread)


def open_hand(model: _core.Model) -> FloatArray:
    """The model's readings (3N,) µT at the open hand (every state 0)."""
    out: FloatArray = model.predict(np.zeros((1, 3 * model.n_fingers)))[0]
    return out


@dataclass(frozen=True)
class Priors:
    """What a model and options give every frame's SdInputs: prior_sd (P,) rad, and the
    one-sided prior's lower end (P,) rad and information (P,) 1/rad², None when it has none."""

    sd: FloatArray
    soft_lower: FloatArray | None
    soft_info: FloatArray | None


def priors(model: _core.Model, options: EstimateOptions) -> Priors:
    """The Priors of this model under these options (once per model: the live path)."""
    lower, information = model.soft_lower()
    has_soft = bool(np.any(information > 0))
    return Priors(prior_sd(options, model.n_fingers), lower if has_soft else None,
                  information if has_soft else None)


def sd_inputs(model: _core.Model, states: FloatArray, usable: NDArray[np.bool_],
              noise_ut: float, residual_ut: FloatArray, fixed: Priors,
              nuisance: FloatArray | None = None, spread: FloatArray | None = None,
              open_ut: FloatArray | None = None) -> tuple[NDArray[np.bool_], SdInputs]:
    """The solved frames (F,) of states (F, K, 3) rad (NaN where failed) and their SdInputs:
    the model's Jacobian and predicted readings there, usable (F, 3N) the rows read, noise σ
    (µT), residual_ut (F,) µT, the priors (priors(model, options)); nuisance, spread and
    open_ut (where the fit anchors the open hand: open_hand) as SdInputs has them."""
    n = states.shape[0]
    flat = states.reshape(n, -1)
    solved = np.all(np.isfinite(flat), axis=1)
    x = np.ascontiguousarray(flat[solved])
    return solved, SdInputs(model.jacobians(x), usable[solved], model.predict(x),
                            np.full(x.shape[0], float(noise_ut)), residual_ut[solved],
                            fixed.sd, x, fixed.soft_lower, fixed.soft_info, open_ut, nuisance,
                            None if spread is None else spread[solved])


def frames_sd(solved: NDArray[np.bool_], inputs: SdInputs, constants: UncertaintyModel,
              n_fingers: int) -> FloatArray:
    """sd (F, K, 4) degrees of every frame, NaN rows where not solved."""
    out = np.full((solved.shape[0], n_fingers, 4), np.nan)
    if np.any(solved):
        out[solved] = inputs.sd(constants)
    return out
