"""The bounded Levenberg–Marquardt solver on the forward model."""

from estimator._core.limits cimport MAXP
from estimator._core.model cimport ForwardModel


cdef class Model(ForwardModel):
    # a one-sided quadratic penalty below soft_lo (rad) with information soft_w (1/rad²; 0:
    # none): hyperextension the readings must earn, where a hard bound would forbid it
    cdef double soft_lo[MAXP]
    cdef double soft_w[MAXP]
    cdef bint has_soft
    cdef double cost(self, const double* x, const double* y, const unsigned char* mask,
                     double inv_var, const double* prior_mean, const double* prior_info,
                     double* h, double* data_cost) noexcept nogil
    cdef int damped_step(self, const double* A, const double* g, const double* x, double mu,
                         const int* free_in, int nf_in, double* xn) noexcept nogil
    cdef int solve(self, const double* y, const unsigned char* mask, double* x,
                   double inv_var, const double* prior_mean, const double* prior_info,
                   int max_iter, double* data_cost, double* J) noexcept nogil
    cdef int solve_or_abandon(self, const double* y, const unsigned char* mask, double* x,
                              double inv_var, const double* prior_mean, const double* prior_info,
                              int max_iter, int check_iter, double abandon_above,
                              double* data_cost, double* J) noexcept nogil
    cdef void add_soft_information(self, const double* x, double* H) noexcept nogil
