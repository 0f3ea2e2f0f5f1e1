"""A quick knuckle-angle trace of the MCP-90° gesture while it is recorded, before any fit.

The gesture bends every magnet-wearing finger's MCP together with PIP and DIP straight, so one
common angle θ explains each frame: the readings are compared with the rig's prediction on a
grid of θ after removing the rest background (the first seconds' median minus the straight
hand's prediction). Good to a few degrees with caliper dimensions — feedback for the wearer
("bend further"), not a measurement.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimator.model import geometry, predict_readings
from estimator.rig import Rig

FloatArray = NDArray[np.float64]
#: the θ grid searched (degrees)
GRID_DEG = np.arange(-20.0, 121.0, 1.0)


@dataclass(frozen=True)
class KnuckleTrace:
    """t (F,) s and the common MCP angle (F,) degrees (NaN where no sensor read)."""

    t: FloatArray
    mcp_deg: FloatArray


def knuckle_trace(t: FloatArray, y: FloatArray, sensor_ids: list[str], rig: Rig,
                  rest_s: float = 2.0, max_points: int = 300) -> KnuckleTrace:
    """t (M,) s; y (M, N, 3) µT iron-corrected readings in `sensor_ids` order, NaN = none.
    At most `max_points` evenly spaced frames are traced."""
    used = [s for s in sensor_ids if s in rig.sensor_ids]
    if not used or not rig.magnets_on or len(t) == 0:
        return KnuckleTrace(np.zeros(0), np.zeros(0))
    geom = geometry(rig, None, used)
    columns = [sensor_ids.index(s) for s in used]
    states = np.zeros((GRID_DEG.size, len(geom.fingers), 3))
    states[:, :, 0] = np.radians(GRID_DEG)[:, None]
    predicted = predict_readings(geom, states)  # (G, N, 3)
    readings = y[:, columns]
    n_rest = max(1, int(np.searchsorted(t, t[0] + rest_s)))
    straight = int(np.argmin(np.abs(GRID_DEG)))
    with warnings.catch_warnings():  # a sensor with no reading at rest stays NaN: unused
        warnings.simplefilter("ignore", RuntimeWarning)
        background = np.nanmedian(readings[:n_rest], axis=0) - predicted[straight]
    pick = np.unique(np.linspace(0, len(t) - 1, min(max_points, len(t))).astype(int))
    diff = readings[pick, None] - background - predicted[None]  # (F, G, N, 3)
    seen = np.isfinite(diff)
    cost = np.where(seen, diff, 0.0) ** 2
    cost_sum = cost.sum(axis=(2, 3))
    angles = GRID_DEG[np.argmin(cost_sum, axis=1)]
    angles = np.where(seen.any(axis=(1, 2, 3)), angles, np.nan)
    return KnuckleTrace(t[pick] - t[0], angles)
