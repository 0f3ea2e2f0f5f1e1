# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False, auto_pickle=False
"""Bounded Levenberg–Marquardt on the forward model: one frame's angles from its readings,
with an optional Gaussian prior (the filter's prediction) and a one-sided prior below straight
(hyperextension must be earned by the readings).

Units inside: radians, µT; costs in χ² units.
"""

import numpy as np
cimport numpy as cnp
from libc.math cimport fabs, isfinite, sqrt
from libc.string cimport memcpy

from estimator._core.limits cimport (MAXP, MAXM, ROW_READING, SOLVE_ABANDONED, SOLVE_CONVERGED,
                                     SOLVE_MAXITER, SOLVE_NONFINITE, ST_CONVERGED, ST_BOUNDED,
                                     ST_FAILED, row_residual)
from estimator._core.linalg cimport cholesky_solve
from estimator._core.model cimport ForwardModel

cnp.import_array()

# Frame status codes, shared with estimator.solver.result.
STATUS_CONVERGED = ST_CONVERGED
STATUS_BOUNDED = ST_BOUNDED
STATUS_FAILED = ST_FAILED

# Levenberg–Marquardt stopping rules. Costs are in χ² units (residuals over the noise σ), so
# an absolute decrease below ATOL is statistically nothing; steps are in radians.
cdef double GTOL = 1e-8
cdef double XTOL = 1e-10
cdef double XTOL_ACCEPTED = 1e-7
cdef double FTOL = 1e-10
cdef double ATOL = 1e-6
# initial damping, relative to the diagonal of the normal matrix: nearly Gauss–Newton, since
# warm starts are close and Marquardt damping would stall along weakly observed directions
cdef double MU0 = 1e-8


cdef class Model(ForwardModel):
    """The forward model with its bounded solver: what estimator.model.compiled_model builds."""

    cdef double cost(self, const double* x, const double* y, const unsigned char* mask,
                     double inv_var, const double* prior_mean, const double* prior_info,
                     double* h, double* data_cost) noexcept nogil:
        """½ (data + prior) cost; h receives the predicted readings."""
        cdef int m = self.n_out, p = 3 * self.n_fingers, i, j
        cdef double d = 0.0, pr = 0.0, e
        self.n_evaluations += 1
        self.readings(x, h)
        for i in range(m):
            e = row_residual(y[i], h[i], mask[i])
            d += e * e
        d *= inv_var
        if prior_info != NULL:
            for i in range(p):
                for j in range(p):
                    pr += (x[i] - prior_mean[i]) * prior_info[i * p + j] * (x[j] - prior_mean[j])
        if self.has_soft:
            for i in range(p):
                if x[i] < self.soft_lo[i]:
                    e = x[i] - self.soft_lo[i]
                    pr += self.soft_w[i] * e * e
        data_cost[0] = d
        return 0.5 * (d + pr)

    cdef int damped_step(self, const double* A, const double* g, const double* x, double mu,
                         const int* free_in, int nf_in, double* xn) noexcept nogil:
        """xn = x + the damped Gauss–Newton step within the bounds.

        Coordinates whose step would leave the box are put on their bound and the step is
        solved again for the others (an active-set refinement), so a finger resting on a
        bound does not stall the others. Returns -1 if the damped matrix is not definite."""
        cdef int p = 3 * self.n_fingers
        cdef int free_idx[MAXP]
        cdef double Ar[MAXP * MAXP]
        cdef double rhs[MAXP]
        cdef int nf = nf_in, i, j, a, b, k, clipped
        cdef double v
        memcpy(free_idx, free_in, nf * sizeof(int))
        memcpy(xn, x, p * sizeof(double))
        while nf > 0:
            for a in range(nf):
                i = free_idx[a]
                rhs[a] = -g[i]
                for k in range(p):
                    if xn[k] != x[k]:  # already put on a bound
                        rhs[a] -= A[i * p + k] * (xn[k] - x[k])
                for b in range(nf):
                    Ar[a * nf + b] = A[i * p + free_idx[b]]
                Ar[a * nf + a] += mu * max(A[i * p + i], 1e-9)
            if cholesky_solve(Ar, rhs, nf) != 0:
                return -1
            clipped = 0
            for a in range(nf):
                i = free_idx[a]
                v = x[i] + rhs[a]
                if v < self.lo[i] or v > self.hi[i]:
                    clipped = 1
            if not clipped:
                for a in range(nf):
                    xn[free_idx[a]] = x[free_idx[a]] + rhs[a]
                return 0
            b = 0
            for a in range(nf):
                i = free_idx[a]
                v = x[i] + rhs[a]
                if v < self.lo[i]:
                    xn[i] = self.lo[i]
                elif v > self.hi[i]:
                    xn[i] = self.hi[i]
                else:
                    free_idx[b] = i
                    b += 1
            nf = b
        return 0

    cdef int solve(self, const double* y, const unsigned char* mask, double* x,
                   double inv_var, const double* prior_mean, const double* prior_info,
                   int max_iter, double* data_cost, double* J) noexcept nogil:
        """Minimise ½ (inv_var ‖mask·(y − h(x))‖² + ‖x − x̄‖²_Λ) within the bounds.

        Projected Levenberg–Marquardt with Marquardt scaling and Nielsen's damping update;
        coordinates pinned at a bound by the gradient leave the step. x is the start and the
        result; J receives the Jacobian at the result. Returns SOLVE_* codes.
        """
        return self.solve_or_abandon(y, mask, x, inv_var, prior_mean, prior_info, max_iter, -1,
                                     0.0, data_cost, J)

    cdef int solve_or_abandon(self, const double* y, const unsigned char* mask, double* x,
                              double inv_var, const double* prior_mean, const double* prior_info,
                              int max_iter, int check_iter, double abandon_above,
                              double* data_cost, double* J) noexcept nogil:
        """solve, given up (SOLVE_ABANDONED) when the data cost is still above abandon_above
        after check_iter iterations (check_iter < 0: never). Until then the iterations are
        solve's own, so a start that is not given up ends exactly where solve would take it."""
        cdef int m = self.n_out, p = 3 * self.n_fingers
        cdef int it, i, j, r, nf, status = SOLVE_MAXITER
        cdef double h[MAXM]
        cdef double hn[MAXM]
        cdef double A[MAXP * MAXP]
        cdef double g[MAXP]
        cdef double step[MAXP]
        cdef double xn[MAXP]
        cdef int free_idx[MAXP]
        cdef double mu = MU0, nu = 2.0, c0, c1, dc0, dc1, predicted, rho_gain, e, gmax, smax, s
        self.n_solves += 1
        for i in range(p):
            x[i] = min(max(x[i], self.lo[i]), self.hi[i])
        c0 = self.cost(x, y, mask, inv_var, prior_mean, prior_info, h, &dc0)
        if not isfinite(c0):
            data_cost[0] = dc0
            return SOLVE_NONFINITE
        self.jacobian_into(x, J)
        for it in range(max_iter):
            if it == check_iter and dc0 > abandon_above:
                status = SOLVE_ABANDONED
                break
            # normal equations: A = inv_var JᵀJ + Λ, g = −inv_var Jᵀ(y−h) + Λ(x−x̄)
            for i in range(p):
                g[i] = 0.0
                for j in range(p):
                    A[i * p + j] = 0.0
            for r in range(m):
                e = row_residual(y[r], h[r], mask[r])
                if mask[r] == ROW_READING or e != 0.0:  # a clipped axis: while short of it
                    for i in range(p):
                        g[i] -= inv_var * J[r * p + i] * e
                        for j in range(i + 1):
                            A[i * p + j] += inv_var * J[r * p + i] * J[r * p + j]
            for i in range(p):
                for j in range(i):
                    A[j * p + i] = A[i * p + j]
            if prior_info != NULL:
                for i in range(p):
                    for j in range(p):
                        A[i * p + j] += prior_info[i * p + j]
                        g[i] += prior_info[i * p + j] * (x[j] - prior_mean[j])
            if self.has_soft:
                for i in range(p):
                    if x[i] < self.soft_lo[i]:
                        A[i * p + i] += self.soft_w[i]
                        g[i] += self.soft_w[i] * (x[i] - self.soft_lo[i])
            # free coordinates: not pinned at a bound by the gradient
            nf = 0
            gmax = 0.0
            for i in range(p):
                if (x[i] <= self.lo[i] and g[i] > 0.0) or (x[i] >= self.hi[i] and g[i] < 0.0):
                    continue
                free_idx[nf] = i
                nf += 1
                gmax = max(gmax, fabs(g[i]))
            if nf == 0 or gmax <= GTOL:
                status = SOLVE_CONVERGED
                break
            if self.damped_step(A, g, x, mu, free_idx, nf, xn) != 0:
                mu *= nu
                nu *= 2.0
                continue
            # predicted decrease of the undamped quadratic model: −gᵀs − ½ sᵀAs
            smax = 0.0
            predicted = 0.0
            for i in range(p):
                step[i] = xn[i] - x[i]
                smax = max(smax, fabs(step[i]))
            for i in range(p):
                s = 0.0
                for j in range(p):
                    s += A[i * p + j] * step[j]
                predicted -= step[i] * (g[i] + 0.5 * s)
            if smax <= XTOL:
                status = SOLVE_CONVERGED
                break
            c1 = self.cost(xn, y, mask, inv_var, prior_mean, prior_info, hn, &dc1)
            rho_gain = (c0 - c1) / predicted if predicted > 0.0 else -1.0
            if isfinite(c1) and c1 < c0:
                memcpy(x, xn, p * sizeof(double))
                memcpy(h, hn, m * sizeof(double))
                if c0 - c1 <= FTOL * c0 + ATOL:
                    c0 = c1
                    dc0 = dc1
                    status = SOLVE_CONVERGED
                    self.jacobian_into(x, J)
                    break
                c0 = c1
                dc0 = dc1
                self.jacobian_into(x, J)
                if rho_gain > 0.0:
                    mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho_gain - 1.0) ** 3)
                else:
                    mu *= 0.5
                nu = 2.0
                if smax <= XTOL_ACCEPTED:
                    status = SOLVE_CONVERGED
                    break
            else:
                mu *= nu
                nu *= 2.0
                if mu > 1e12:
                    status = SOLVE_CONVERGED
                    break
        data_cost[0] = dc0
        return status

    def set_soft_lower(self, double[::1] lower, double[::1] sd):
        """The one-sided prior below lower (3K,) rad: cost ½ ((x − lower) / sd)² (sd inf: none).
        A Cauchy tail (½ log(1 + d²/sd²)) let resting fingers of calibrated gloves slip past
        straight: bench/pipeline.py 4/8-still seeds 0-2, 2.08° → 3.39° (clinical unchanged)."""
        cdef int i, p = 3 * self.n_fingers
        self.has_soft = False
        for i in range(p):
            self.soft_lo[i] = lower[i]
            self.soft_w[i] = 1.0 / (sd[i] * sd[i]) if isfinite(sd[i]) and sd[i] > 0 else 0.0
            if self.soft_w[i] > 0.0:
                self.has_soft = True

    def soft_lower(self):
        """The one-sided prior as (lower (3K,) rad, information (3K,) 1/rad²; 0: none)."""
        cdef int p = 3 * self.n_fingers
        return (np.array([self.soft_lo[i] for i in range(p)]),
                np.array([self.soft_w[i] for i in range(p)]))

    cdef void add_soft_information(self, const double* x, double* H) noexcept nogil:
        """H (3K × 3K) += the penalty's curvature at x."""
        cdef int i, p = 3 * self.n_fingers
        if self.has_soft:
            for i in range(p):
                if x[i] < self.soft_lo[i]:
                    H[i * p + i] += self.soft_w[i]

    def solve_frame(self, double[::1] y, unsigned char[::1] mask, double[::1] x0,
                    double noise_ut=1.0, int max_iter=100):
        """One unregularised bounded solve: returns (x, status, data cost, iterations flag)."""
        cdef int p = 3 * self.n_fingers
        cdef cnp.ndarray[double, ndim=1] x = np.array(x0, dtype=float)
        cdef double[::1] xv = x
        cdef double J[MAXM * MAXP]
        cdef double dc
        cdef int code
        with nogil:  # candidates are solved side by side (estimator.solver.repair)
            code = self.solve(&y[0], &mask[0], &xv[0], 1.0 / (noise_ut * noise_ut), NULL,
                              NULL, max_iter, &dc, J)
        return x, code, dc

