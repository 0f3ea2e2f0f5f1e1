# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False, auto_pickle=False
"""Python entry points of the field kernels (fields.pxd), for tests and benchmarks."""

import numpy as np
cimport numpy as cnp

from estimator._core.fields cimport cel, cylinder_vector

cnp.import_array()


def cel_array(kc, p, c, s):
    """Vectorised C(kc, p, c, s) for tests: the compiled twin of estimator.fields.cel."""
    cdef cnp.ndarray[double, ndim=1] k_, p_, c_, s_, out
    b = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (kc, p, c, s)))
    shape = b[0].shape
    k_, p_, c_, s_ = [np.ascontiguousarray(v, dtype=float).ravel() for v in b]
    out = np.empty(k_.shape[0])
    cdef Py_ssize_t i
    for i in range(k_.shape[0]):
        out[i] = cel(k_[i], p_[i], c_[i], s_[i])
    return out.reshape(shape)


def cylinder_field_array(double[:, ::1] observers, double[:, ::1] centres, double[:, ::1] axes,
                         double length, double diameter, double remanence):
    """Compiled cylinder field (T) at (P, 3) observers; twin of estimator.fields.cylinder_field."""
    cdef Py_ssize_t i, n = observers.shape[0]
    cdef cnp.ndarray[double, ndim=2] out = np.empty((n, 3))
    cdef double r[3]
    cdef double u[3]
    cdef double B[3]
    cdef int j
    for i in range(n):
        for j in range(3):
            r[j] = observers[i, j] - centres[i, j]
            u[j] = axes[i, j]
        cylinder_vector(r, u, 0.5 * diameter, 0.5 * length, remanence, B)
        for j in range(3):
            out[i, j] = B[j]
    return out

