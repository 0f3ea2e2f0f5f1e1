"""When the model does not fit the readings: which frames, and the likely culprit.

An iron file from another glove, a fit from another day, a rig with a wrong unit all give
poses at exit 0 that are tens of degrees off, with residuals 100× the noise or more. A good
calibration leaves about the noise (a harder glove up to 3×). Frames whose residual is more
than MISFIT_RATIO times the noise are flagged, and when they are many, the estimate says so
and names the likely culprit from where the misfit shows:
- already with the fingers open (the magnets far, their field small): the offsets are wrong,
  that is the iron calibration or the fit's background;
- only where the magnets come close: the field model is wrong, that is the fit or the rig
  (dimensions, magnet).

A magnetic disturbance (steel brought near during a session: estimator.disturbance) is judged
first and its frames are left out here: a residual that rises suddenly is the environment's,
one that is high throughout is the calibration's. Live, the same judgement runs over the last
seconds (estimator.disturbance.LiveMisfit) and warns the viewers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimator import _core

FloatArray = NDArray[np.float64]
#: a frame whose RMS residual per reading exceeds this many noise σ does not fit the model
MISFIT_RATIO = 10.0
#: the share of misfit frames from which the estimate warns
WARN_SHARE = 0.1


@dataclass(frozen=True)
class Misfit:
    """frames (F,): residual beyond MISFIT_RATIO × noise; culprit: 'offsets' or 'model' (or
    '' when the estimate fits); ratio: the mean residual over the noise."""

    frames: NDArray[np.bool_]
    culprit: str
    ratio: float


def misfit(residual_ut: FloatArray, noise_ut: float, magnet_field_ut: FloatArray) -> Misfit:
    """residual_ut (F,) RMS residual per reading (NaN: not estimated); noise_ut σ;
    magnet_field_ut (F,) RMS magnets' field per reading at the estimated poses (how close the
    magnets came)."""
    bad = np.nan_to_num(residual_ut, nan=0.0) > MISFIT_RATIO * noise_ut
    ratio = float(np.nanmean(residual_ut) / noise_ut) if np.any(np.isfinite(residual_ut)) \
        else 0.0
    if np.mean(bad) < WARN_SHARE:
        return Misfit(bad, "", ratio)
    solved = np.isfinite(residual_ut) & np.isfinite(magnet_field_ut)
    far = solved & (magnet_field_ut <= np.nanpercentile(magnet_field_ut[solved], 25)) \
        if np.any(solved) else solved
    open_bad = float(np.mean(bad[far])) if np.any(far) else 1.0
    return Misfit(bad, "offsets" if open_bad >= 0.5 else "model", ratio)


def magnet_field_rms(model: _core.Model, states: FloatArray, usable: NDArray[np.bool_]
                     ) -> FloatArray:
    """(F,) µT: the magnets' RMS field per usable reading at states (F, 3K) rad (NaN counts as
    0), over usable (F, 3N): how close the magnets came (misfit's culprit, and what the field
    model's own error scales with: estimator.disturbance)."""
    flat = np.ascontiguousarray(np.nan_to_num(states, nan=0.0))
    predicted = np.where(usable, model.predict(flat), 0.0)
    used = np.maximum(usable.sum(axis=1), 1)
    out: FloatArray = np.sqrt(np.sum(predicted ** 2, axis=1) / used)
    return out
