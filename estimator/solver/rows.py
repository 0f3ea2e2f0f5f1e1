"""What each row of the readings mask tells the compiled solver (estimator/_core/limits.pxd).

A row is unused, a reading, or a clipped axis: a magnet close to a sensor drives an axis past
its range, and the clipped value still says the field there is at least (or at most) that.
The solver charges a clipped row only while the predicted field falls short of it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
UNUSED, READING, AT_LEAST, AT_MOST = 0, 1, 2, 3


def row_kinds(usable: NDArray[np.bool_], clipped: NDArray[np.int8]) -> NDArray[np.uint8]:
    """The mask (same shape) from usable readings and clipped directions (+1: at least, −1: at
    most, 0: not clipped)."""
    kinds = np.where(usable, READING, UNUSED)
    kinds = np.where(~usable & (clipped > 0), AT_LEAST, kinds)
    kinds = np.where(~usable & (clipped < 0), AT_MOST, kinds)
    return kinds.astype(np.uint8)


def residuals(y: FloatArray, predicted: FloatArray, kinds: NDArray[np.uint8]) -> FloatArray:
    """y − predicted on readings; on a clipped row, how far the prediction falls short of its
    bound (0 past it); 0 on unused rows."""
    r = y - predicted
    out = np.where(kinds == READING, r, 0.0)
    out = np.where((kinds == AT_LEAST) & (r > 0), r, out)
    return np.where((kinds == AT_MOST) & (r < 0), r, out)


def readings_only(kinds: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The mask with clipped rows unused (for what cannot use a bound)."""
    only: NDArray[np.uint8] = (kinds == READING).astype(np.uint8)
    return only
