"""Type stub of the compiled module estimator._core.fields (see fields.pyx)."""

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

def cel_array(kc: ArrayLike, p: ArrayLike, c: ArrayLike, s: ArrayLike) -> FloatArray: ...
def cylinder_field_array(observers: FloatArray, centres: FloatArray, axes: FloatArray,
                         length: float, diameter: float, remanence: float) -> FloatArray: ...
