"""A bounded Levenberg–Marquardt solver for bundle adjustments: a few global unknowns shared
by many frames, each frame with its own few unknowns.

The normal equations are solved through the Schur complement of the per-frame blocks, so one
iteration costs F small p×p solves and one g×g solve, whatever the number of frames (a generic
sparse solver spent most of its time in LSMR on these ill-conditioned problems). Frame unknowns
have box bounds; a coordinate on its bound whose gradient points outwards is held there for the
step (an active set, as in the compiled per-frame solver).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
#: (globals (G,), states (F, P)) → residuals (F, M), ∂/∂globals (F, M, G), ∂/∂states (F, M, P)
Linearise = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray, FloatArray]]
Residuals = Callable[[FloatArray, FloatArray], FloatArray]


@dataclass(frozen=True)
class BundleResult:
    """globals (G,), states (F, P); cost ½‖r‖² with priors; information: the Gauss–Newton
    information of the globals with the states eliminated (G, G); status: 0 converged, 1 the
    iteration limit; iterations."""

    globals: FloatArray
    states: FloatArray
    cost: float
    information: FloatArray
    status: int
    iterations: int


@dataclass(frozen=True)
class GaussianPriors:
    """Gaussian priors: globals around global_mean with global_sd (G,); states around
    state_mean (F, P; None: 0) with state_sd (P,) or, per frame, (F, P); np.inf for none."""

    global_mean: FloatArray
    global_sd: FloatArray
    state_sd: FloatArray
    state_mean: FloatArray | None = None


def solve_bundle(residuals: Residuals, linearise: Linearise, globals0: FloatArray,
                 states0: FloatArray, lower: FloatArray, upper: FloatArray,
                 priors: GaussianPriors,
                 max_iter: int = 50, rtol: float = 1e-6) -> BundleResult:
    """Minimise ½ Σ_f ‖r_f(g, x_f)‖² + ½ ‖(g − ḡ)/σ_g‖² + ½ Σ_f ‖x_f/σ_x‖² with lower ≤ x_f
    ≤ upper (each (P,)). Residual functions get (g, X) with X (F, P)."""
    g, x = globals0.astype(float).copy(), np.clip(states0, lower, upper).astype(float)
    wg = 1.0 / priors.global_sd ** 2
    wx = np.broadcast_to(1.0 / priors.state_sd ** 2, x.shape)
    x_mean = np.zeros_like(x) if priors.state_mean is None else priors.state_mean

    def total(gv: FloatArray, xv: FloatArray, r: FloatArray | None = None) -> float:
        r = residuals(gv, xv) if r is None else r
        return 0.5 * float(np.sum(r * r) + np.sum(wg * (gv - priors.global_mean) ** 2)
                           + np.sum(wx * (xv - x_mean) ** 2))

    r, jg, jx = linearise(g, x)
    cost = total(g, x, r)
    mu, nu, status, it = 1e-3, 2.0, 1, 0
    n_glob, p = g.size, x.shape[1]
    eye_p = np.eye(p)
    blocks: tuple[FloatArray, FloatArray, FloatArray] | None = None
    for it in range(1, max_iter + 1):
        flat = jg.reshape(-1, n_glob)
        hgg = flat.T @ flat + np.diag(wg)
        hgx, hxx = _frame_blocks(jg, jx, wx)
        bg = flat.T @ r.ravel() + wg * (g - priors.global_mean)
        bx = (np.swapaxes(jx, 1, 2) @ r[:, :, None])[:, :, 0] + wx * (x - x_mean)
        # held on a bound: the gradient points outwards
        held = ((x <= lower) & (bx > 0)) | ((x >= upper) & (bx < 0))
        free = (~held).astype(float)
        hxx = hxx * free[:, :, None] * free[:, None, :] + eye_p * held[:, :, None]
        hgx = hgx * free[:, None, :]
        bx = bx * free
        blocks = (hgg, hgx, hxx)  # the information at this linearisation, if it is the last
        while True:
            dg_, dx_ = _damped_step(hgg, hgx, hxx, bg, bx, mu)
            gn, xn = g + dg_, np.clip(x + dx_, lower, upper)
            rn = residuals(gn, xn)
            cn = total(gn, xn, rn)
            if np.isfinite(cn) and cn < cost:
                break
            mu *= nu
            nu *= 2.0
            if mu > 1e10:
                return BundleResult(g, x, cost, _information(*blocks), 0, it)
        improvement = cost - cn
        g, x, cost = gn, xn, cn
        mu, nu = max(mu / 3.0, 1e-12), 2.0
        if improvement <= rtol * cost:
            status = 0
            break
        r, jg, jx = linearise(g, x)
    info = _information(*blocks) if blocks else np.zeros((n_glob, n_glob))
    return BundleResult(g, x, cost, info, status, it)


def _information(hgg: FloatArray, hgx: FloatArray, hxx: FloatArray) -> FloatArray:
    """The globals' information with the frames' states eliminated (Schur complement)."""
    eliminated = np.asarray(np.linalg.solve(hxx, np.swapaxes(hgx, 1, 2)), dtype=np.float64)
    out: FloatArray = np.subtract(hgg, _frame_sum(hgx, eliminated))
    return out


def _frame_blocks(jg: FloatArray, jx: FloatArray, wx: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    """Per frame, the normal equations' globals × states block (F, G, P) and states block
    (F, P, P) with the states' prior weights wx (F, P)."""
    hgx: FloatArray = np.swapaxes(jg, 1, 2) @ jx
    hxx: FloatArray = np.swapaxes(jx, 1, 2) @ jx + wx[:, :, None] * np.eye(jx.shape[2])
    return hgx, hxx


def _damped_step(hgg: FloatArray, hgx: FloatArray, hxx: FloatArray, bg: FloatArray,
                 bx: FloatArray, mu: float) -> tuple[FloatArray, FloatArray]:
    """The LM step (Marquardt scaling) through the Schur complement of the frame blocks."""
    dgg = hgg + mu * np.diag(np.diag(hgg))
    dxx = hxx + mu * np.einsum("fii->fi", hxx)[:, :, None] * np.eye(hxx.shape[1])
    inv_hxg = np.linalg.solve(dxx, np.swapaxes(hgx, 1, 2))  # (F, P, G)
    inv_bx = np.linalg.solve(dxx, bx[:, :, None])[:, :, 0]  # (F, P)
    schur = dgg - _frame_sum(hgx, inv_hxg)
    rhs = bg - _frame_sum(hgx, inv_bx)
    dg = -np.asarray(np.linalg.solve(schur, rhs), dtype=np.float64)
    dx: FloatArray = -(inv_bx + inv_hxg @ dg)
    return dg, dx


def _frame_sum(a: FloatArray, b: FloatArray) -> FloatArray:
    """Σ_f a_f · b_f for a (F, G, P) and b (F, P, ...) (BLAS, where einsum would loop)."""
    out: FloatArray = np.tensordot(a, b, axes=([0, 2], [0, 1]))
    return out


def frame_information(jg: FloatArray, jx: FloatArray, state_sd: FloatArray) -> FloatArray:
    """Each frame's Gauss–Newton information on the globals with its own states eliminated,
    (F, G, G), from ∂r/∂globals (F, M, G), ∂r/∂states (F, M, P) and the states' prior σ ((P,)
    or (F, P)); summed over frames plus the globals' prior it is BundleResult.information
    (bounds aside): summing a subset says what those frames alone tell."""
    wx = np.broadcast_to(1.0 / state_sd ** 2, (jx.shape[0], jx.shape[2]))
    hgx, hxx = _frame_blocks(jg, jx, wx)
    out: FloatArray = np.swapaxes(jg, 1, 2) @ jg - hgx @ np.linalg.solve(hxx, np.swapaxes(hgx, 1, 2))
    return out
