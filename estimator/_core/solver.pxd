"""The bounded Levenberg–Marquardt solver on the forward model."""

from estimator._core.model cimport ForwardModel


cdef class Model(ForwardModel):
    cdef double cost(self, const double* x, const double* y, const unsigned char* mask,
                     double inv_var, const double* prior_mean, const double* prior_info,
                     double* h, double* data_cost) noexcept nogil
    cdef int damped_step(self, const double* A, const double* g, const double* x, double mu,
                         const int* free_in, int nf_in, double* xn) noexcept nogil
    cdef int solve(self, const double* y, const unsigned char* mask, double* x,
                   double inv_var, const double* prior_mean, const double* prior_info,
                   int max_iter, double* data_cost, double* J) noexcept nogil
