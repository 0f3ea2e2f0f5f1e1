"""The uniform background field (earth and other distant sources) during a recording.

It is the same vector at every sensor of the rigid bracket (docs/conventions.md) and reads as
R_nᵀ b at sensor n. The fit's rest or world field ('static', 'imu') is removed by the front end
(estimator.frontend, which also chooses the mode); this module holds the offline mode
'estimated': three more unknowns per frame. A first pass solves the finger states with the
uniform field projected out of the readings (variable projection: per frame, the readings'
component that a uniform field could explain is ignored); the field is then fitted to that
pass's residuals, smoothed over time (it varies slowly as the hand turns) and removed, and a
second pass solves with all readings. Needs 3N − 3 > 3K (overdetermined without the field).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from estimator.model import Geometry, uniform_basis

FloatArray = NDArray[np.float64]
__all__ = ["complement", "fit_field", "overdetermined", "smooth_field", "uniform_basis"]
#: Standard deviation (s) of the Gaussian that smooths the estimated field over time.
SMOOTHING_S = 0.25


def complement(geom: Geometry) -> FloatArray:
    """Q (3N − 3, 3N), orthonormal rows orthogonal to every uniform field's readings."""
    q, _ = np.linalg.qr(uniform_basis(geom), mode="complete")
    out: FloatArray = np.ascontiguousarray(q[:, 3:].T)
    return out


def overdetermined(geom: Geometry) -> bool:
    """Whether the readings still outnumber the unknowns once the field is unknown too."""
    return 3 * geom.n_sensors - 3 > 3 * geom.n_fingers


def fit_field(basis: FloatArray, residual: FloatArray, mask: NDArray[np.bool_]
              ) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Per frame, the uniform field (F, 3) µT that best explains residual (F, 3N) over the
    usable readings; the second array says where at least four readings made that possible."""
    n = residual.shape[0]
    field = np.zeros((n, 3))
    ok = mask.sum(axis=1) >= 4
    for f in np.flatnonzero(ok):
        rows = mask[f]
        field[f] = np.linalg.lstsq(basis[rows], residual[f, rows], rcond=None)[0]
    return field, ok


def smooth_field(t: FloatArray, field: FloatArray, valid: NDArray[np.bool_],
                 sigma_s: float = SMOOTHING_S) -> FloatArray:
    """Gaussian-weighted average over the valid frames, at every frame (F, 3)."""
    if not np.any(valid):
        return np.zeros_like(field)
    tv, fv = t[valid], field[valid]
    out = np.empty_like(field)
    half = 4.0 * sigma_s
    for f in range(t.shape[0]):
        lo, hi = np.searchsorted(tv, [t[f] - half, t[f] + half])
        if hi <= lo:  # a long gap: the nearest valid frame
            j = int(np.argmin(np.abs(tv - t[f])))
            out[f] = fv[j]
            continue
        w = np.exp(-0.5 * ((tv[lo:hi] - t[f]) / sigma_s) ** 2)
        out[f] = w @ fv[lo:hi] / w.sum()
    return out
