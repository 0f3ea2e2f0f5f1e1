# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False, auto_pickle=False
"""The forward model: readings (µT, sensor axes) and their Jacobian for K fingers at N sensors.

Units inside: metres, radians, µT. Everything here trusts its inputs; `estimator.model`
validates them once at the entry point.
"""

import numpy as np
cimport numpy as cnp
from libc.math cimport sin, cos, sqrt, M_PI
from libc.string cimport memset

from estimator._core.fields cimport (cylinder_gradient, cylinder_vector, dipole_gradient,
                                     dipole_vector)
from estimator._core.limits cimport MAXK, MAXN, MAXP, MAXM

cnp.import_array()

cdef double RHO_STEP = 1e-6  # m, central differences in ρ for the cylinder's gradient
cdef double DIP = 2.0 / 3.0


cdef class ForwardModel:
    """Sensor readings (µT, sensor axes) of K magnet-wearing fingers at N sensors.

    Thin compiled wrapper; construct it through estimator.model.build_model, which validates.
    """

    def __init__(self, double[:, ::1] mcp, double[:, ::1] bones, double[:, ::1] sensor_positions,
                 double[:, :, ::1] sensor_rotations, double length, double diameter,
                 double remanence, int polarity, bint dipole, double[:, ::1] lower,
                 double[:, ::1] upper, double[:, ::1] magnet_offset,
                 double[:, ::1] magnet_axis=None):
        cdef int k, n, i, j
        self.n_fingers = mcp.shape[0]
        self.n_sensors = sensor_positions.shape[0]
        self.n_out = 3 * self.n_sensors
        self.projected = False
        if not 1 <= self.n_fingers <= MAXK or not 1 <= self.n_sensors <= MAXN:
            raise ValueError(f"1..{MAXK} fingers and 1..{MAXN} sensors are supported")
        self.dipole = dipole
        self.radius = 0.5 * diameter
        self.half_length = 0.5 * length
        self.polarity = polarity
        if dipole:
            # μ0 |m| / 4π with |m| = Br V / μ0, in µT·m³
            self.scale = remanence * M_PI * self.radius * self.radius * length / (4.0 * M_PI) * 1e6
        else:
            self.scale = remanence * 1e6
        for k in range(self.n_fingers):
            for j in range(3):
                self.mcp[k][j] = mcp[k, j]
                self.bones[k][j] = bones[k, j]
                self.moff[k][j] = magnet_offset[k, j]
                if magnet_axis is None:
                    self.maxis[k][j] = 1.0 if j == 0 else 0.0
                else:
                    self.maxis[k][j] = magnet_axis[k, j]
                self.lo[3 * k + j] = lower[k, j]
                self.hi[3 * k + j] = upper[k, j]
        for n in range(self.n_sensors):
            for j in range(3):
                self.spos[n][j] = sensor_positions[n, j]
                for i in range(3):
                    self.srot[n][3 * i + j] = sensor_rotations[n, i, j]

    cdef void tip(self, int k, const double* x, double* T, double* u, double* dT,
                  double* du) noexcept nogil:
        """Magnet centre T and axis u of finger k with state x[0:3]; with dT, du (3×3,
        row = component, column = state) when those are not NULL."""
        cdef double th[3]
        cdef double c[3]
        cdef double s[3]
        cdef double fac[3]
        cdef double cp = cos(x[2]), sp = sin(x[2])
        cdef double l, oa, ol, od, a0, a1, a2
        cdef double d3[3]
        cdef double n3[3]
        cdef int i, j
        th[0] = x[0]
        th[1] = x[0] + x[1]
        th[2] = x[0] + (1.0 + DIP) * x[1]
        fac[0] = 0.0
        fac[1] = 1.0
        fac[2] = 1.0 + DIP
        for i in range(3):
            T[i] = self.mcp[k][i]
        if dT != NULL:
            memset(dT, 0, 9 * sizeof(double))
        for i in range(3):
            c[i] = cos(th[i])
            s[i] = sin(th[i])
            l = self.bones[k][i]
            T[0] += l * cp * c[i]
            T[1] += l * sp * c[i]
            T[2] -= l * s[i]
            if dT != NULL:
                # d/dΘ of d_i = (−cφ sΘ, −sφ sΘ, −cΘ); d/dφ = (−sφ cΘ, cφ cΘ, 0)
                dT[0] += l * (-cp * s[i])
                dT[3] += l * (-sp * s[i])
                dT[6] += l * (-c[i])
                dT[1] += l * fac[i] * (-cp * s[i])
                dT[4] += l * fac[i] * (-sp * s[i])
                dT[7] += l * fac[i] * (-c[i])
                dT[2] += l * (-sp * c[i])
                dT[5] += l * (cp * c[i])
        # mounting offset in the distal frame: along d3, lateral (−sφ, cφ, 0),
        # dorsal n3 = (cφ sΘ3, sφ sΘ3, cΘ3); ∂d3/∂Θ = −n3, ∂n3/∂Θ = d3
        oa = self.moff[k][0]
        ol = self.moff[k][1]
        od = self.moff[k][2]
        d3[0] = cp * c[2]
        d3[1] = sp * c[2]
        d3[2] = -s[2]
        n3[0] = cp * s[2]
        n3[1] = sp * s[2]
        n3[2] = c[2]
        T[0] += oa * d3[0] - ol * sp + od * n3[0]
        T[1] += oa * d3[1] + ol * cp + od * n3[1]
        T[2] += oa * d3[2] + od * n3[2]
        if dT != NULL:
            for i in range(3):
                l = od * d3[i] - oa * n3[i]  # ∂/∂Θ3 of the offset
                dT[3 * i] += l
                dT[3 * i + 1] += fac[2] * l
            # ∂/∂φ: ∂d3 = (−d3_y, d3_x, 0), ∂lateral = (−cφ, −sφ, 0), ∂n3 = (−n3_y, n3_x, 0)
            dT[2] += -oa * d3[1] - ol * cp - od * n3[1]
            dT[5] += oa * d3[0] - ol * sp + od * n3[0]
        # the axis in the distal frame (a0 along d3, a1 lateral, a2 dorsal); ∂/∂Θ3 of
        # a0 d3 + a2 n3 is a2 d3 − a0 n3, ∂/∂φ turns it about z
        a0 = self.polarity * self.maxis[k][0]
        a1 = self.polarity * self.maxis[k][1]
        a2 = self.polarity * self.maxis[k][2]
        u[0] = a0 * d3[0] - a1 * sp + a2 * n3[0]
        u[1] = a0 * d3[1] + a1 * cp + a2 * n3[1]
        u[2] = a0 * d3[2] + a2 * n3[2]
        if du != NULL:
            for i in range(3):
                l = a2 * d3[i] - a0 * n3[i]
                du[3 * i] = l
                du[3 * i + 1] = fac[2] * l
            du[2] = -u[1]
            du[5] = u[0]
            du[8] = 0.0

    cdef void finger_readings(self, int k, const double* xk, double* out, bint add) noexcept nogil:
        """Readings (3N) caused by finger k alone; added to `out` when `add`."""
        cdef double T[3]
        cdef double u[3]
        cdef double r[3]
        cdef double B[3]
        cdef int n, i
        cdef double* R
        self.tip(k, xk, T, u, NULL, NULL)
        for n in range(self.n_sensors):
            for i in range(3):
                r[i] = self.spos[n][i] - T[i]
            if self.dipole:
                dipole_vector(r, u, self.scale, B)
            else:
                cylinder_vector(r, u, self.radius, self.half_length, self.scale, B)
            R = self.srot[n]
            for i in range(3):
                if add:
                    out[3 * n + i] += R[i] * B[0] + R[3 + i] * B[1] + R[6 + i] * B[2]
                else:
                    out[3 * n + i] = R[i] * B[0] + R[3 + i] * B[1] + R[6 + i] * B[2]

    def set_projection(self, double[:, ::1] q):
        """Output q · readings instead of the readings: q (M, 3N) with orthonormal rows, e.g.
        the complement of a uniform field, whose unknown three components it removes."""
        cdef int m = 3 * self.n_sensors, r, c
        if q.shape[1] != m or not 1 <= q.shape[0] <= m:
            raise ValueError(f"the projection must be (M ≤ {m}, {m})")
        self.n_out = q.shape[0]
        self.projected = True
        for r in range(self.n_out):
            for c in range(m):
                self.proj[r * m + c] = q[r, c]

    cdef void project(self, const double* raw, double* out, int cols) noexcept nogil:
        """out (n_out × cols) = proj · raw (3N × cols), both row-major."""
        cdef int m = 3 * self.n_sensors, r, c, j
        cdef double acc
        for r in range(self.n_out):
            for j in range(cols):
                acc = 0.0
                for c in range(m):
                    acc += self.proj[r * m + c] * raw[c * cols + j]
                out[r * cols + j] = acc

    cdef void readings(self, const double* x, double* out) noexcept nogil:
        cdef int k
        cdef double raw[MAXM]
        cdef double* dst = out
        if self.projected:
            dst = &raw[0]
        memset(dst, 0, 3 * self.n_sensors * sizeof(double))
        for k in range(self.n_fingers):
            self.finger_readings(k, x + 3 * k, dst, True)
        if self.projected:
            self.project(raw, out, 1)

    cdef void jacobian_into(self, const double* x, double* J) noexcept nogil:
        """J (n_out × 3K, row-major) = ∂ output / ∂ states."""
        cdef double raw[MAXM * MAXP]
        self.n_jacobians += 1
        if not self.projected:
            self.raw_jacobian(x, J)
            return
        self.raw_jacobian(x, raw)
        self.project(raw, J, 3 * self.n_fingers)

    cdef void raw_jacobian(self, const double* x, double* J) noexcept nogil:
        """J (3N × 3K, row-major) = ∂ readings / ∂ states: the field's gradients in the magnet's
        offset and axis (fields.pxd) through the kinematic chain's dT, du."""
        cdef int p = 3 * self.n_fingers
        cdef int k, n, i, j, l
        cdef double T[3]
        cdef double u[3]
        cdef double dT[9]
        cdef double du[9]
        cdef double r[3]
        cdef double dBdr[9]
        cdef double dBdu[9]
        cdef double dB[9]
        cdef double* R
        for k in range(self.n_fingers):
            self.tip(k, x + 3 * k, T, u, dT, du)
            for n in range(self.n_sensors):
                for i in range(3):
                    r[i] = self.spos[n][i] - T[i]
                if self.dipole:
                    dipole_gradient(r, u, self.scale, dBdr, dBdu)
                else:
                    cylinder_gradient(r, u, self.radius, self.half_length, self.scale, RHO_STEP,
                                      dBdr, dBdu)
                # dB/dx_j = −dBdr · dT[:, j] + dBdu · du[:, j]
                for i in range(3):
                    for j in range(3):
                        dB[3 * i + j] = 0.0
                        for l in range(3):
                            dB[3 * i + j] += -dBdr[3 * i + l] * dT[3 * l + j] \
                                + dBdu[3 * i + l] * du[3 * l + j]
                R = self.srot[n]
                for i in range(3):
                    for j in range(3):
                        J[(3 * n + i) * p + 3 * k + j] = (R[i] * dB[j] + R[3 + i] * dB[3 + j]
                                                          + R[6 + i] * dB[6 + j])

    # -------------------------------------------------------------- Python entry points

    def predict(self, double[:, ::1] states):
        """Output (F, n_out) µT for states (F, 3K) rad: the readings, or their projection."""
        cdef Py_ssize_t f, nf = states.shape[0]
        cdef cnp.ndarray[double, ndim=2] out = np.empty((nf, self.n_out))
        cdef double[:, ::1] ov = out
        with nogil:
            for f in range(nf):
                self.readings(&states[f, 0], &ov[f, 0])
        return out

    def jacobian(self, double[::1] state):
        """∂ output / ∂ state, (n_out, 3K), for one state (3K,) rad."""
        cdef cnp.ndarray[double, ndim=2] J = np.empty((self.n_out, 3 * self.n_fingers))
        cdef double[:, ::1] jv = J
        self.jacobian_into(&state[0], &jv[0, 0])
        return J

    def jacobians(self, double[:, ::1] states):
        """∂ output / ∂ state for each of F states (F, 3K) rad: (F, n_out, 3K)."""
        cdef Py_ssize_t f, nf = states.shape[0]
        cdef cnp.ndarray[double, ndim=3] J = np.empty((nf, self.n_out, 3 * self.n_fingers))
        cdef double[:, :, ::1] jv = J
        with nogil:
            for f in range(nf):
                self.jacobian_into(&states[f, 0], &jv[f, 0, 0])
        return J

    def bounds(self):
        """(lower, upper), each (3K,) rad."""
        p = 3 * self.n_fingers
        return (np.array([self.lo[i] for i in range(p)]), np.array([self.hi[i] for i in range(p)]))

