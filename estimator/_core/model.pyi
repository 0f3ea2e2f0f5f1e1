"""Type stub of the compiled module estimator._core.model (see model.pyx)."""

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

class ForwardModel:
    n_fingers: int
    n_sensors: int
    n_out: int
    dipole: int
    n_jacobians: int
    n_evaluations: int
    n_solves: int
    def __init__(self, mcp: FloatArray, bones: FloatArray, sensor_positions: FloatArray,
                 sensor_rotations: FloatArray, length: float, diameter: float,
                 remanence: float, polarity: int, dipole: bool, lower: FloatArray,
                 upper: FloatArray, magnet_offset: FloatArray,
                 magnet_axis: FloatArray | None = None) -> None: ...
    def set_projection(self, q: FloatArray) -> None: ...
    def predict(self, states: FloatArray) -> FloatArray: ...
    def jacobian(self, state: FloatArray) -> FloatArray: ...
    def jacobians(self, states: FloatArray) -> FloatArray: ...
    def bounds(self) -> tuple[FloatArray, FloatArray]: ...
