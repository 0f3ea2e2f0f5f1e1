"""The forward model: magnet poses along each finger's kinematic chain, the readings at the
sensors and their Jacobian. The solver (solver.pxd) extends it."""

from estimator._core.limits cimport MAXK, MAXN, MAXP, MAXM


cdef class ForwardModel:
    cdef public int n_fingers, n_sensors, dipole
    cdef public int n_out  # rows of the model's output: 3N, or fewer when projected
    cdef bint projected
    cdef double proj[MAXM * MAXM]  # n_out × 3N, row-major, when projected
    cdef public long n_jacobians, n_evaluations, n_solves  # work counters, for benchmarks
    cdef double mcp[MAXK][3]
    cdef double bones[MAXK][3]
    cdef double moff[MAXK][3]
    cdef double maxis[MAXK][3]  # the magnet's unit axis in the distal frame
    cdef double spos[MAXN][3]
    cdef double srot[MAXN][9]
    cdef double radius, half_length, scale, polarity
    cdef double lo[MAXP]
    cdef double hi[MAXP]

    cdef void tip(self, int k, const double* x, double* T, double* u, double* dT,
                  double* du) noexcept nogil
    cdef void finger_readings(self, int k, const double* xk, double* out, bint add) noexcept nogil
    cdef void project(self, const double* raw, double* out, int cols) noexcept nogil
    cdef void readings(self, const double* x, double* out) noexcept nogil
    cdef void jacobian_into(self, const double* x, double* J) noexcept nogil
    cdef void raw_jacobian(self, const double* x, double* J) noexcept nogil
