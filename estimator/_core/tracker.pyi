"""Type stub of the compiled module estimator._core.tracker (see tracker.pyx)."""

import numpy as np
from numpy.typing import NDArray

from estimator._core.solver import Model

FloatArray = NDArray[np.float64]


class Tracker:
    prior: int
    noise_ut: float
    accel_psd: float
    init_sigma: float
    init_rate_sigma: float
    reseed_chi: float
    reseed_gain: float
    reseed_floor_ut: float
    nominal_dt: float
    max_sigma: float
    max_rate_sigma: float
    max_iter: int
    reseed_cooldown: int
    initialised: bool
    n_multistarts: int
    n_abandoned: int
    abandon_iter: int
    def __init__(self, model: Model, prior: int, noise_ut: float, accel_psd: float,
                 init_sigma: float, init_rate_sigma: float, reseed_chi: float,
                 reseed_gain: float, nominal_dt: float, max_iter: int, seeds: FloatArray,
                 max_sigma: float, max_rate_sigma: float) -> None: ...
    def copy(self) -> Tracker: ...
    def set_pose_prior(self, mean: FloatArray, sd: FloatArray,
                       yield_: FloatArray | None = None,
                       wide_sd: FloatArray | None = None) -> None: ...
    def state(self) -> tuple[FloatArray, FloatArray, float, bool]: ...
    def set_state(self, z: FloatArray, P: FloatArray, t_last: float, initialised: bool) -> None: ...
    def run(self, y: FloatArray, mask: NDArray[np.uint8], t: FloatArray, smooth: bool,
            commit: int) -> tuple[FloatArray, NDArray[np.int8], FloatArray, NDArray[np.int32],
                                  NDArray[np.int8]]: ...
