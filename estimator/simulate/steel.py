"""What steel (a table, a chair, a tool) near the bracket adds to the readings: a field the
glove's model cannot explain, different at every sensor (the nearer sensors more)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def steel_field(n_sensors: int, magnitude_ut: float, seed: int = 0) -> FloatArray:
    """(n_sensors, 3) µT in sensor axes, added to the raw readings: a random direction per
    sensor (from `seed`), the first sensor `magnitude_ut` and the last 0.3 × that (the steel
    is nearer one end of the bracket); zeros for a magnitude of 0."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n_sensors, 3))
    scale = np.linspace(1.0, 0.3, n_sensors)[:, None]
    field: FloatArray = magnitude_ut * scale * d / np.linalg.norm(d, axis=1, keepdims=True)
    return field


def with_steel(raw: FloatArray, t: FloatArray, start_s: float, end_s: float,
               magnitude_ut: float, seed: int = 0) -> FloatArray:
    """raw (F, N, 3) µT with steel_field added to the frames of t (F,) s in [start_s, end_s):
    steel brought to the bracket at start_s and taken away at end_s."""
    near = (t >= start_s) & (t < end_s)
    out: FloatArray = raw + near[:, None, None] * steel_field(raw.shape[1], magnitude_ut, seed)
    return out
