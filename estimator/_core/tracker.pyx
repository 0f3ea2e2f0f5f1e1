# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False, auto_pickle=False
"""The sequential estimator: an iterated EKF on (angles, rates) with a constant-velocity
motion prior and re-seeding, and the RTS smoother over blocks.

Units inside: radians, seconds, µT.
"""

import numpy as np
cimport numpy as cnp
from libc.math cimport sqrt, fabs, exp, M_PI, isfinite, INFINITY
from libc.string cimport memcpy, memset

from estimator._core.limits cimport (MAXP, MAXM, MAXS, ROW_READING, SOLVE_ABANDONED,
                                     SOLVE_CONVERGED, SOLVE_MAXITER, SOLVE_NONFINITE,
                                     ST_CONVERGED, ST_BOUNDED, ST_FAILED)
from estimator._core.linalg cimport cholesky_solve, spd_inverse, matmul
from estimator._core.solver cimport Model

cnp.import_array()

# a re-seed start still above ABANDON_RATIO × the cost it must beat after abandon_iter
# iterations is given up (Tracker.multistart)
cdef double ABANDON_RATIO = 4.0


cdef class Tracker:
    """Frame-by-frame estimation with warm start, motion prior and re-seeding.

    prior = 0: per-frame solves warm-started from the previous frame;
    prior = 1: extended Kalman filter on (angles, angular rates), constant-velocity model,
               the measurement update solved as a bounded MAP problem (iterated EKF);
    The RTS smoother runs over blocks in `run` when `smooth` is set.
    The state carries over between `run` calls, so one call per frame (commit = 1) gives the
    same estimates as one call over the whole sequence. reseed_cooldown (frames, default 0):
    after a re-seed attempt that found no better basin, skip that many frames' attempts.
    """
    cdef Model model
    cdef public int prior
    cdef public double noise_ut, accel_psd, init_sigma, init_rate_sigma, reseed_chi
    cdef public double reseed_gain, nominal_dt, max_sigma, max_rate_sigma, reseed_floor_ut
    cdef public long n_multistarts  # work counters, for benchmarks and tests
    cdef public long n_abandoned
    # iterations after which a re-seed start that cannot be taken any more is given up
    # (multistart; < 0: never)
    cdef public int abandon_iter
    cdef public int max_iter
    # frames without a re-seed attempt after one that found no better basin (0: none; live
    # use bounds its latency so: a failed attempt says the residual is model error)
    cdef public int reseed_cooldown
    cdef int cooldown_left
    cdef double[:, ::1] seeds
    # filter state carried between blocks
    cdef double z[MAXS]
    cdef double P[MAXS * MAXS]
    cdef double t_last
    cdef public bint initialised
    # a static pose prior per state, applied at every update: N(pose_mu, 1 / pose_w), or,
    # where pose_a > 0, a mixture with N(pose_mu, 1 / pose_ww) that takes over past pose_a
    # (rad) from pose_mu (see set_pose_prior)
    cdef double pose_mu[MAXP]
    cdef double pose_w[MAXP]
    cdef double pose_a[MAXP]
    cdef double pose_ww[MAXP]
    cdef bint has_pose_prior

    def __init__(self, Model model, int prior, double noise_ut, double accel_psd,
                 double init_sigma, double init_rate_sigma, double reseed_chi, double reseed_gain,
                 double nominal_dt, int max_iter, double[:, ::1] seeds, double max_sigma,
                 double max_rate_sigma):
        self.model = model
        self.prior = prior
        self.noise_ut = noise_ut
        self.accel_psd = accel_psd
        self.init_sigma = init_sigma
        self.init_rate_sigma = init_rate_sigma
        self.reseed_chi = reseed_chi
        self.reseed_gain = reseed_gain
        self.nominal_dt = nominal_dt
        self.max_iter = max_iter
        self.seeds = seeds
        self.max_sigma = max_sigma
        self.max_rate_sigma = max_rate_sigma
        self.reseed_floor_ut = 1.0
        self.reseed_cooldown = 0
        self.cooldown_left = 0
        self.abandon_iter = 10
        self.initialised = False
        self.has_pose_prior = False
        memset(self.pose_w, 0, MAXP * sizeof(double))
        memset(self.pose_mu, 0, MAXP * sizeof(double))
        memset(self.pose_a, 0, MAXP * sizeof(double))
        memset(self.pose_ww, 0, MAXP * sizeof(double))

    def set_pose_prior(self, double[::1] mean, double[::1] sd, yield_=None, wide_sd=None):
        """A prior on the states (3K,) rad, independent per state (sd = inf: none), combined
        with the motion prior at every measurement update of the filter. Gaussian where
        yield_ (3K,) rad is None or inf; else a mixture of N(mean, sd²) and the wider
        N(mean, wide_sd²) weighted so that the two densities cross at yield_ from the mean:
        as tight as sd near it, and past yield_ it pulls no harder than the wide one, so a
        real excursion is not dragged back. It enters each update as a Gaussian with the
        mixture's weight at the predicted state (one re-weighting step)."""
        cdef int i, p = 3 * self.model.n_fingers
        cdef double a, wide
        self.has_pose_prior = False
        for i in range(p):
            self.pose_mu[i] = mean[i]
            self.pose_w[i] = 1.0 / (sd[i] * sd[i]) if sd[i] > 0 and sd[i] < 1e300 else 0.0
            a = 0.0 if yield_ is None else float(yield_[i])
            wide = 0.0 if wide_sd is None else float(wide_sd[i])
            self.pose_a[i] = a if a > 0 and a < 1e300 and wide > sd[i] else 0.0
            self.pose_ww[i] = 1.0 / (wide * wide) if self.pose_a[i] > 0 and wide < 1e300 else 0.0
            if self.pose_w[i] > 0:
                self.has_pose_prior = True

    def copy(self):
        """A tracker with the same model, settings, pose prior and carried state: one per
        thread where candidate tracks run side by side (run releases the GIL)."""
        cdef Tracker out = Tracker(self.model, self.prior, self.noise_ut, self.accel_psd,
                                   self.init_sigma, self.init_rate_sigma, self.reseed_chi,
                                   self.reseed_gain, self.nominal_dt, self.max_iter, self.seeds,
                                   self.max_sigma, self.max_rate_sigma)
        out.reseed_floor_ut = self.reseed_floor_ut
        out.reseed_cooldown = self.reseed_cooldown
        out.cooldown_left = self.cooldown_left
        out.abandon_iter = self.abandon_iter
        out.has_pose_prior = self.has_pose_prior
        memcpy(out.pose_mu, self.pose_mu, MAXP * sizeof(double))
        memcpy(out.pose_w, self.pose_w, MAXP * sizeof(double))
        memcpy(out.pose_a, self.pose_a, MAXP * sizeof(double))
        memcpy(out.pose_ww, self.pose_ww, MAXP * sizeof(double))
        memcpy(out.z, self.z, MAXS * sizeof(double))
        memcpy(out.P, self.P, MAXS * MAXS * sizeof(double))
        out.t_last = self.t_last
        out.initialised = self.initialised
        return out

    cdef void reset_covariance(self) noexcept nogil:
        cdef int p = 3 * self.model.n_fingers, s = 2 * p, i
        memset(self.P, 0, s * s * sizeof(double))
        for i in range(p):
            self.P[i * s + i] = self.init_sigma * self.init_sigma
            self.P[(p + i) * s + p + i] = self.init_rate_sigma * self.init_rate_sigma
            self.z[p + i] = 0.0

    cdef void condition_state(self) noexcept nogil:
        """Keep the filter's belief usable: symmetric P, standard deviations capped at
        max_sigma (angles) and max_rate_sigma (rates) by a diagonal rescaling (which keeps P
        positive definite), and no rate that pushes an angle on its bound further out.

        Near the open hand the field barely depends on some angles; without the cap their
        variance grows without limit and the prior stops holding them."""
        cdef int p = 3 * self.model.n_fingers, s = 2 * p, i, j
        cdef double scale[MAXS]
        cdef double q, cap
        for i in range(s):
            for j in range(i):
                q = 0.5 * (self.P[i * s + j] + self.P[j * s + i])
                self.P[i * s + j] = q
                self.P[j * s + i] = q
        for i in range(s):
            cap = self.max_sigma if i < p else self.max_rate_sigma
            q = self.P[i * s + i]
            scale[i] = sqrt(cap * cap / q) if q > cap * cap else 1.0
        for i in range(s):
            for j in range(s):
                self.P[i * s + j] *= scale[i] * scale[j]
        for i in range(p):
            if (self.z[i] <= self.model.lo[i] and self.z[p + i] < 0.0) or \
                    (self.z[i] >= self.model.hi[i] and self.z[p + i] > 0.0):
                self.z[p + i] = 0.0

    cdef double multistart(self, const double* y, const unsigned char* mask, double* x,
                           double inv_var, double* J, int* code, double needed) noexcept nogil:
        """Unregularised solves from the seeds, from x, and from x with one finger replaced by
        each seed pose; x receives the best. Returns its data cost. Only a start that ends
        below `needed` (a data cost) can be taken: one still above ABANDON_RATIO × needed after
        abandon_iter iterations is given up (Model.solve_or_abandon); solving such starts out
        was most of a misfitting glove's re-seed cost."""
        cdef int p = 3 * self.model.n_fingers, K = self.model.n_fingers
        cdef int ns = self.seeds.shape[0], trial, k, j, c
        cdef double best = 1e300, dc
        cdef double base[MAXP]
        cdef double cand[MAXP]
        cdef double best_x[MAXP]
        cdef double Jc[MAXM * MAXP]
        self.n_multistarts += 1
        memcpy(base, x, p * sizeof(double))
        memcpy(best_x, x, p * sizeof(double))
        for trial in range(1 + ns + ns * K if K > 1 else 1 + ns):
            if trial == 0:
                memcpy(cand, base, p * sizeof(double))
            elif trial <= ns:
                for k in range(K):
                    for j in range(3):
                        cand[3 * k + j] = self.seeds[trial - 1, j]
            else:
                memcpy(cand, base, p * sizeof(double))
                k = (trial - 1 - ns) // ns
                for j in range(3):
                    cand[3 * k + j] = self.seeds[(trial - 1 - ns) % ns, j]
            c = self.model.solve_or_abandon(y, mask, cand, inv_var, NULL, NULL, self.max_iter,
                                            self.abandon_iter, ABANDON_RATIO * needed, &dc, Jc)
            if c == SOLVE_ABANDONED:
                self.n_abandoned += 1
            elif c != SOLVE_NONFINITE and dc < best:
                best = dc
                code[0] = c
                memcpy(best_x, cand, p * sizeof(double))
                memcpy(J, Jc, self.model.n_out * p * sizeof(double))
        memcpy(x, best_x, p * sizeof(double))
        return best

    def state(self):
        """The carried filter state (z, P, t_last, initialised), to resume after a block."""
        s = 6 * self.model.n_fingers
        return (np.array([self.z[i] for i in range(s)]),
                np.array([self.P[i] for i in range(s * s)]).reshape(s, s),
                self.t_last, bool(self.initialised))

    def set_state(self, double[::1] z, double[:, ::1] P, double t_last, bint initialised):
        cdef int s = 6 * self.model.n_fingers, i, j
        for i in range(s):
            self.z[i] = z[i]
            for j in range(s):
                self.P[i * s + j] = P[i, j]
        self.t_last = t_last
        self.initialised = initialised
        self.cooldown_left = 0  # a fresh start: no pause left from an earlier re-seed attempt

    def run(self, double[:, ::1] y, unsigned char[:, ::1] mask, double[::1] t, bint smooth,
            int commit):
        """Estimate a block of F frames (y, mask: (F, n_out); t: (F,)). mask says what each
        row is (estimator.solver.rows): a reading, a clipped axis's bound, or unused; n_valid
        counts the readings.

        Returns (states (F, 3K), status (F,), data_cost (F,), n_valid (F,), reseeded (F,)).
        With `smooth`, the states are RTS-smoothed over the block. The filter state after frame
        `commit` − 1 is kept for the next block, so a caller can pass look-ahead frames.
        """
        cdef int F = y.shape[0], K = self.model.n_fingers, p = 3 * K, s = 2 * p
        cdef int m = self.model.n_out
        cdef cnp.ndarray[double, ndim=2] states = np.zeros((F, p))
        cdef cnp.ndarray[cnp.int8_t, ndim=1] status = np.zeros(F, dtype=np.int8)
        cdef cnp.ndarray[double, ndim=1] cost = np.full(F, np.nan)
        cdef cnp.ndarray[cnp.int32_t, ndim=1] n_valid = np.zeros(F, dtype=np.int32)
        cdef cnp.ndarray[cnp.int8_t, ndim=1] reseeded = np.zeros(F, dtype=np.int8)
        cdef cnp.ndarray[double, ndim=2] zf_a, Pf_a, zp_a, Pp_a
        cdef double[:, ::1] st = states
        cdef cnp.int8_t[::1] stv = status
        cdef double[::1] cv = cost
        cdef cnp.int32_t[::1] nv = n_valid
        cdef cnp.int8_t[::1] rv = reseeded
        cdef double[:, ::1] zf, Pf, zp, Pp
        if smooth:
            zf_a = np.zeros((F, s)); Pf_a = np.zeros((F, s * s))
            zp_a = np.zeros((F, s)); Pp_a = np.zeros((F, s * s))
        else:
            zf_a = np.zeros((1, s)); Pf_a = np.zeros((1, s * s))
            zp_a = np.zeros((1, s)); Pp_a = np.zeros((1, s * s))
        zf = zf_a; Pf = Pf_a; zp = zp_a; Pp = Pp_a
        cdef double inv_var = 1.0 / (self.noise_ut * self.noise_ut)
        # a residual is suspicious only when it is also large in µT, not just in σ units
        cdef double reseed_floor = self.reseed_floor_ut * self.reseed_floor_ut * inv_var
        cdef double x[MAXP]
        cdef double xbar[MAXP]
        cdef double J[MAXM * MAXP]
        cdef double Lam[MAXP * MAXP]
        cdef double Pbar[MAXS * MAXS]
        cdef double zbar[MAXS]
        cdef double Ppost[MAXP * MAXP]
        cdef double Hinfo[MAXP * MAXP]
        cdef double G[MAXS * MAXP]
        cdef double D[MAXP * MAXP]
        cdef double tmp[MAXS * MAXP]
        cdef double saved_z[MAXS]
        cdef double saved_P[MAXS * MAXS]
        cdef double saved_t = 0.0
        cdef bint saved_init = False
        cdef int saved_cooldown = 0
        cdef int f, i, j, r, code, nvalid, rcode, dof
        cdef double dt, dc, dc2, q
        cdef double xtrial[MAXP]
        cdef double Jtrial[MAXM * MAXP]
        cdef double* lam_ptr = NULL
        cdef double* mean_ptr = NULL
        cdef double Lc[MAXP * MAXP]
        cdef double mc[MAXP]
        cdef double Lci[MAXP * MAXP]  # scratch: Lc's Cholesky factor
        cdef double wp[MAXP]  # this update's pose-prior weights
        cdef double d
        cdef bint at_bound, have_prior, posed
        with nogil:
            for f in range(F):
                nvalid = 0
                for r in range(m):  # readings; a clipped axis only bounds the pose
                    nvalid += mask[f, r] == ROW_READING
                nv[f] = nvalid
                have_prior = self.initialised and self.prior == 1
                posed = False
                # ---- prediction
                if self.initialised:
                    dt = t[f] - self.t_last
                    if not dt > 0.0:
                        dt = self.nominal_dt
                    if self.prior == 1:
                        for i in range(p):
                            zbar[i] = self.z[i] + dt * self.z[p + i]
                            zbar[p + i] = self.z[p + i]
                        # Pbar = F P Fᵀ + Q, F = [[I, dt I], [0, I]]
                        for i in range(s):
                            for j in range(s):
                                Pbar[i * s + j] = self.P[i * s + j]
                        for i in range(p):
                            for j in range(s):
                                Pbar[i * s + j] += dt * self.P[(p + i) * s + j]
                        for i in range(s):
                            for j in range(p):
                                Pbar[i * s + j] += dt * Pbar[i * s + p + j]
                        q = self.accel_psd
                        for i in range(p):
                            Pbar[i * s + i] += q * dt * dt * dt / 3.0
                            Pbar[i * s + p + i] += q * dt * dt / 2.0
                            Pbar[(p + i) * s + i] += q * dt * dt / 2.0
                            Pbar[(p + i) * s + p + i] += q * dt
                    else:
                        memcpy(zbar, self.z, s * sizeof(double))
                    for i in range(p):
                        xbar[i] = min(max(zbar[i], self.model.lo[i]), self.model.hi[i])
                if nvalid == 0 or (not self.initialised and nvalid < p):
                    # nothing to estimate from: keep the prediction, mark the frame failed
                    stv[f] = ST_FAILED
                    if self.initialised and self.prior == 1:
                        memcpy(self.z, zbar, s * sizeof(double))
                        memcpy(self.P, Pbar, s * s * sizeof(double))
                        self.t_last = t[f]
                    for i in range(p):
                        st[f, i] = self.z[i] if self.initialised else 0.0
                    if smooth:
                        for i in range(s):
                            zf[f, i] = self.z[i]
                            zp[f, i] = zbar[i] if self.initialised else self.z[i]
                        for i in range(s * s):
                            Pf[f, i] = self.P[i]
                            Pp[f, i] = Pbar[i] if have_prior else self.P[i]
                else:
                    # ---- measurement update
                    if not self.initialised:
                        for i in range(p):
                            x[i] = 0.0
                        dc = self.multistart(&y[f, 0], &mask[f, 0], x, inv_var, J, &code,
                                             INFINITY)
                        rv[f] = 1
                    else:
                        for i in range(p):
                            x[i] = min(max(self.z[i], self.model.lo[i]), self.model.hi[i])
                        if have_prior:
                            # information of the x-marginal: (Pbar_xx)⁻¹
                            for i in range(p):
                                for j in range(p):
                                    D[i * p + j] = Pbar[i * s + j]
                            if spd_inverse(D, Lam, p) != 0:
                                have_prior = False
                        lam_ptr = Lam if have_prior else NULL
                        mean_ptr = xbar
                        if have_prior and self.has_pose_prior:
                            # motion prior × pose prior: information Lc, mean mc
                            memcpy(Lc, Lam, p * p * sizeof(double))
                            for i in range(p):
                                wp[i] = self.pose_w[i]
                                if self.pose_a[i] > 0.0:  # re-weighted at the prediction
                                    d = xbar[i] - self.pose_mu[i]
                                    # the wide component's share over the tight one's
                                    d = 0.5 * (wp[i] - self.pose_ww[i]) * (
                                        d * d - self.pose_a[i] * self.pose_a[i])
                                    d = exp(min(d, 700.0))
                                    wp[i] = (wp[i] + d * self.pose_ww[i]) / (1.0 + d)
                                Lc[i * p + i] += wp[i]
                                mc[i] = wp[i] * self.pose_mu[i]
                                for j in range(p):
                                    mc[i] += Lam[i * p + j] * xbar[j]
                            memcpy(Lci, Lc, p * p * sizeof(double))  # factorised in place
                            if cholesky_solve(Lci, mc, p) == 0:  # mc: Lc⁻¹ (Λ x̄ + W μ)
                                lam_ptr = Lc
                                mean_ptr = mc
                                posed = True
                        code = self.model.solve(&y[f, 0], &mask[f, 0], x, inv_var, mean_ptr,
                                                lam_ptr, self.max_iter, &dc, J)
                        # χ² test: the residual is more than noise can explain
                        dof = nvalid - p if nvalid > p else 1
                        if self.cooldown_left > 0:
                            self.cooldown_left -= 1
                        elif dc > dof + self.reseed_chi * sqrt(2.0 * dof) + reseed_floor * nvalid:
                            # a wrong basin is likely: try the seeds without the prior
                            memcpy(xtrial, x, p * sizeof(double))
                            dc2 = self.multistart(&y[f, 0], &mask[f, 0], xtrial, inv_var, Jtrial,
                                                  &rcode, self.reseed_gain * dc)
                            if dc2 < self.reseed_gain * dc:
                                memcpy(x, xtrial, p * sizeof(double))
                                memcpy(J, Jtrial, m * p * sizeof(double))
                                dc = dc2
                                code = rcode
                                rv[f] = 1
                                have_prior = False
                            else:
                                self.cooldown_left = self.reseed_cooldown
                    # ---- posterior
                    if self.prior == 1 and have_prior:
                        # Hinfo = inv_var JᵀJ over valid rows; Ppost = (Λ + Hinfo)⁻¹
                        for i in range(p):
                            for j in range(p):
                                Hinfo[i * p + j] = Lam[i * p + j]
                                if i == j and posed:
                                    Hinfo[i * p + j] += wp[i]
                                for r in range(m):
                                    if mask[f, r] == ROW_READING:
                                        Hinfo[i * p + j] += inv_var * J[r * p + i] * J[r * p + j]
                        self.model.add_soft_information(x, Hinfo)
                        if spd_inverse(Hinfo, Ppost, p) != 0:
                            have_prior = False
                    if self.prior == 1 and have_prior:
                        # G = Pbar[:, :p] Λ ; z = zbar + G (x − xbar)
                        for i in range(s):
                            for j in range(p):
                                G[i * p + j] = 0.0
                                for r in range(p):
                                    G[i * p + j] += Pbar[i * s + r] * Lam[r * p + j]
                        for i in range(s):
                            self.z[i] = zbar[i]
                            for j in range(p):
                                self.z[i] += G[i * p + j] * (x[j] - xbar[j])
                        for i in range(p):
                            self.z[i] = x[i]
                        # P = Pbar − G (Pbar_xx − Ppost) Gᵀ
                        for i in range(p):
                            for j in range(p):
                                D[i * p + j] = Pbar[i * s + j] - Ppost[i * p + j]
                        matmul(G, D, tmp, s, p, p)
                        for i in range(s):
                            for j in range(s):
                                q = 0.0
                                for r in range(p):
                                    q += tmp[i * p + r] * G[j * p + r]
                                self.P[i * s + j] = Pbar[i * s + j] - q
                        self.condition_state()
                    else:
                        for i in range(p):
                            self.z[i] = x[i]
                        self.reset_covariance()
                        if smooth:
                            memcpy(zbar, self.z, s * sizeof(double))
                            memcpy(Pbar, self.P, s * s * sizeof(double))
                    self.initialised = True
                    self.t_last = t[f]
                    at_bound = False
                    for i in range(p):
                        st[f, i] = x[i]
                        if x[i] <= self.model.lo[i] or x[i] >= self.model.hi[i]:
                            at_bound = True
                    cv[f] = dc / inv_var  # µT², sum of squared residuals
                    if code == SOLVE_NONFINITE:
                        stv[f] = ST_FAILED
                    elif at_bound:
                        stv[f] = ST_BOUNDED
                    else:
                        stv[f] = ST_CONVERGED
                    if smooth:
                        for i in range(s):
                            zf[f, i] = self.z[i]
                            zp[f, i] = zbar[i]
                        for i in range(s * s):
                            Pf[f, i] = self.P[i]
                            Pp[f, i] = Pbar[i]
                if f == commit - 1:
                    memcpy(saved_z, self.z, s * sizeof(double))
                    memcpy(saved_P, self.P, s * s * sizeof(double))
                    saved_t = self.t_last
                    saved_init = self.initialised
                    saved_cooldown = self.cooldown_left
            if commit < F:
                self.cooldown_left = saved_cooldown
                memcpy(self.z, saved_z, s * sizeof(double))
                memcpy(self.P, saved_P, s * s * sizeof(double))
                self.t_last = saved_t
                self.initialised = saved_init
            if smooth and self.prior == 1 and F > 1:
                self.rts(zf, Pf, zp, Pp, st, t, F)
        return states, status, cost, n_valid, reseeded

    cdef void rts(self, double[:, ::1] zf, double[:, ::1] Pf, double[:, ::1] zp,
                  double[:, ::1] Pp, double[:, ::1] st, double[::1] t, int F) noexcept nogil:
        """Rauch–Tung–Striebel backward pass over one block; writes smoothed angles into st.
        Across a re-seed the stored prediction is the reset belief, whose large covariance
        makes the gain small, so little is carried across the jump."""
        cdef int p = 3 * self.model.n_fingers, s = 2 * p, f, i, j, r
        cdef double zs[MAXS]
        cdef double zs_next[MAXS]
        cdef double Pinv[MAXS * MAXS]
        cdef double PF[MAXS * MAXS]
        cdef double C[MAXS * MAXS]
        cdef double d[MAXS]
        cdef double dt
        for i in range(s):
            zs_next[i] = zf[F - 1, i]
        for f in range(F - 2, -1, -1):
            dt = t[f + 1] - t[f]
            if not dt > 0.0:
                dt = self.nominal_dt
            if spd_inverse(&Pp[f + 1, 0], Pinv, s) != 0:
                for i in range(s):
                    zs_next[i] = zf[f, i]
                continue
            # PF = P_f Fᵀ  (Fᵀ = [[I, 0], [dt I, I]])
            for i in range(s):
                for j in range(s):
                    PF[i * s + j] = Pf[f, i * s + j]
                for j in range(p):
                    PF[i * s + j] += dt * Pf[f, i * s + p + j]
            matmul(PF, Pinv, C, s, s, s)
            for i in range(s):
                d[i] = zs_next[i] - zp[f + 1, i]
            for i in range(s):
                zs[i] = zf[f, i]
                for r in range(s):
                    zs[i] += C[i * s + r] * d[r]
            for i in range(p):
                zs[i] = min(max(zs[i], self.model.lo[i]), self.model.hi[i])
                st[f, i] = zs[i]
            memcpy(zs_next, zs, s * sizeof(double))
        for i in range(p):
            st[F - 1, i] = min(max(zf[F - 1, i], self.model.lo[i]), self.model.hi[i])
