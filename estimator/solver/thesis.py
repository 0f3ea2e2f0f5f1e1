"""The thesis' per-frame methods, kept for comparison: SciPy SLSQP with bounds, BFGS without.

Objective ½‖M̃ − M(X)‖², tolerance 1e-7, warm start from the previous estimate, model and
gradient from the compiled code (the thesis also used Cython for the model functions).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.kinematics import THESIS_LOWER, THESIS_UPPER
from estimator.solver.options import EstimateOptions
from estimator.solver.result import FrameStatus

FloatArray = NDArray[np.float64]


def solve_thesis(model: _core.Model, y: FloatArray, mask: NDArray[np.uint8],
                 options: EstimateOptions, progress: Callable[[int], None] | None = None
                 ) -> tuple[FloatArray, NDArray[np.int8], FloatArray]:
    """Per-frame SLSQP or BFGS; returns states (F, 3K), status (F,), sum of squares (F,)."""
    from scipy.optimize import minimize

    n_frames, p = y.shape[0], 3 * model.n_fingers
    lower, upper = model.bounds()
    # the thesis bounded both flexions at 0 (no hyperextension)
    lower = np.maximum(lower, np.tile(THESIS_LOWER, model.n_fingers))
    upper = np.minimum(upper, np.tile(THESIS_UPPER, model.n_fingers))
    bounds = list(zip(lower, upper, strict=True)) if options.method == "slsqp" else None
    states = np.zeros((n_frames, p))
    status = np.zeros(n_frames, dtype=np.int8)
    cost = np.zeros(n_frames)
    x = np.zeros(p)
    for f in range(n_frames):
        valid = mask[f].astype(bool)
        if not valid.any():
            status[f] = FrameStatus.FAILED
            continue
        target = y[f]

        def objective(xv: FloatArray, target: FloatArray = target,
                      valid: NDArray[np.bool_] = valid) -> tuple[float, FloatArray]:
            r = np.where(valid, model.predict(xv[None, :])[0] - target, 0.0)
            return 0.5 * float(r @ r), model.jacobian(np.ascontiguousarray(xv)).T @ r

        res = minimize(objective, x, jac=True, method="SLSQP" if bounds else "BFGS",
                       bounds=bounds, tol=1e-7)
        x = np.asarray(res.x, dtype=float)
        states[f] = x
        cost[f] = 2.0 * float(res.fun)
        at_bound = np.any((x <= lower) | (x >= upper))
        if not np.all(np.isfinite(x)):
            status[f] = FrameStatus.FAILED
            x = np.zeros(p)
        else:
            status[f] = FrameStatus.BOUNDED if at_bound else FrameStatus.CONVERGED
        if progress is not None and (f + 1) % 100 == 0:
            progress(100)
    if progress is not None and n_frames % 100:
        progress(n_frames % 100)
    return states, status, cost
