"""Type stub of the compiled module estimator._core.solver (see solver.pyx)."""

import numpy as np
from numpy.typing import NDArray

from estimator._core.model import ForwardModel

FloatArray = NDArray[np.float64]

STATUS_CONVERGED: int
STATUS_BOUNDED: int
STATUS_FAILED: int


class Model(ForwardModel):
    def set_soft_lower(self, lower: FloatArray, sd: FloatArray) -> None: ...
    def soft_lower(self) -> tuple[FloatArray, FloatArray]: ...
    def solve_frame(self, y: FloatArray, mask: NDArray[np.uint8], x0: FloatArray,
                    noise_ut: float = 1.0, max_iter: int = 100) -> tuple[FloatArray, int, float]: ...
