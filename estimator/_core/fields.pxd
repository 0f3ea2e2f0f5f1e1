"""Field kernels, inlined where they are used: Bulirsch's cel, the exact cylinder and the
dipole, per magnet and sensor. Units: metres; the caller's `scale` sets the field's unit."""

from libc.math cimport sqrt, fabs, M_PI


cdef inline double cel(double kc, double p, double c, double s) noexcept nogil:
    """Bulirsch's generalised complete elliptic integral C(kc, p, c, s)."""
    cdef double k = fabs(kc), em = 1.0, a = c, b = s, pp, f, g, q, prev
    cdef int it
    if p > 0.0:
        pp = sqrt(p)
        b = b / pp
    else:
        f = k * k
        g = 1.0 - p
        q = (1.0 - f) * (b - a * p)
        pp = sqrt((f - p) / g)
        a = (a - b) / g
        b = -q / (g * g * pp) + a * pp
    for it in range(60):
        f = a
        a = a + b / pp
        g = k * em / pp
        b = 2.0 * (b + f * g)
        pp = g + pp
        prev = em
        em = k + em
        if fabs(prev - k) <= prev * 1e-8:
            break
        k = 2.0 * sqrt(prev * k)
    return 0.5 * M_PI * (a * em + b) / (em * (em + pp))


cdef inline void cylinder_local(double rho, double z, double a, double b,
                                double* brho, double* bz) noexcept nogil:
    """(B_ρ, B_z) of a cylinder of radius a, half-length b, per unit remanence."""
    cdef double gamma = (a - rho) / (a + rho), g2 = gamma * gamma
    cdef double zp = z + b, zm = z - b
    cdef double op = sqrt(zp * zp + (a + rho) * (a + rho))
    cdef double om = sqrt(zm * zm + (a + rho) * (a + rho))
    cdef double kp = sqrt((zp * zp + (a - rho) * (a - rho)) / (zp * zp + (a + rho) * (a + rho)))
    cdef double km = sqrt((zm * zm + (a - rho) * (a - rho)) / (zm * zm + (a + rho) * (a + rho)))
    brho[0] = (a / op * cel(kp, 1.0, 1.0, -1.0) - a / om * cel(km, 1.0, 1.0, -1.0)) / M_PI
    bz[0] = a / (a + rho) * (zp / op * cel(kp, g2, 1.0, gamma)
                             - zm / om * cel(km, g2, 1.0, gamma)) / M_PI



cdef inline void cylinder_vector(const double* r, const double* u, double a, double b,
                                 double scale, double* B) noexcept nogil:
    """Field at offset r from a cylinder with unit axis u, times `scale`."""
    cdef double z = r[0] * u[0] + r[1] * u[1] + r[2] * u[2]
    cdef double q0 = r[0] - z * u[0], q1 = r[1] - z * u[1], q2 = r[2] - z * u[2]
    cdef double rho = sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    cdef double brho, bz, f
    cylinder_local(rho, z, a, b, &brho, &bz)
    f = scale * brho / rho if rho > 0.0 else 0.0
    bz = bz * scale
    B[0] = f * q0 + bz * u[0]
    B[1] = f * q1 + bz * u[1]
    B[2] = f * q2 + bz * u[2]


cdef inline void dipole_vector(const double* r, const double* u, double scale,
                               double* B) noexcept nogil:
    """Dipole field at offset r for unit moment direction u, times `scale` (= μ0|m|/4π)."""
    cdef double d2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    cdef double d = sqrt(d2)
    cdef double inv3 = scale / (d2 * d)
    cdef double ur = 3.0 * (u[0] * r[0] + u[1] * r[1] + u[2] * r[2]) / d2
    B[0] = inv3 * (ur * r[0] - u[0])
    B[1] = inv3 * (ur * r[1] - u[1])
    B[2] = inv3 * (ur * r[2] - u[2])



cdef inline void dipole_gradient(const double* r, const double* u, double scale,
                                 double* dBdr, double* dBdu) noexcept nogil:
    """∂B/∂r and ∂B/∂u (3×3, row-major) of dipole_vector: B = s (3 (u·r) r / d⁵ − u / d³)."""
    cdef double d2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    cdef double d = sqrt(d2)
    cdef double d5 = d2 * d2 * d
    cdef double ur = u[0] * r[0] + u[1] * r[1] + u[2] * r[2]
    cdef int i, j
    for i in range(3):
        for j in range(3):
            dBdr[3 * i + j] = scale * (3.0 * (r[i] * u[j] + (ur if i == j else 0.0)
                                              + u[i] * r[j]) / d5
                                       - 15.0 * ur * r[i] * r[j] / (d5 * d2))
            dBdu[3 * i + j] = scale * (3.0 * r[i] * r[j] / d5
                                       - (1.0 / (d2 * d) if i == j else 0.0))


cdef inline void cylinder_gradient(const double* r, const double* u, double a, double b,
                                   double scale, double h, double* dBdr,
                                   double* dBdu) noexcept nogil:
    """∂B/∂r and ∂B/∂u (3×3, row-major) of cylinder_vector.

    B = B_ρ(ρ, z) q̂ + B_z(ρ, z) u with z = r·u, q = r − z u, ρ = |q|. Only the two partials
    in ρ are differenced (central, step h metres: two local evaluations instead of the six a
    difference per joint angle costs); the field is curl- and divergence-free, so
    ∂B_ρ/∂z = ∂B_z/∂ρ and ∂B_z/∂z = −∂B_ρ/∂ρ − B_ρ/ρ."""
    cdef double z = r[0] * u[0] + r[1] * u[1] + r[2] * u[2]
    cdef double q[3]
    cdef double qh[3]
    cdef double rho, r1r, r1z, r2r, r2z, br, bz, br_rho, bz_rho, br_z, bz_z, br_over
    cdef double delta, proj
    cdef int i, j
    for i in range(3):
        q[i] = r[i] - z * u[i]
    rho = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    for i in range(3):
        qh[i] = q[i] / rho if rho > 0.0 else 0.0
    cylinder_local(rho + h, z, a, b, &r1r, &r1z)
    if rho >= h:
        cylinder_local(rho - h, z, a, b, &r2r, &r2z)
    else:  # across the axis: B_ρ is odd in ρ, B_z even
        cylinder_local(h - rho, z, a, b, &r2r, &r2z)
        r2r = -r2r
    br = 0.5 * (r1r + r2r)
    bz = 0.5 * (r1z + r2z)
    br_rho = (r1r - r2r) / (2.0 * h)
    bz_rho = (r1z - r2z) / (2.0 * h)
    br_over = br / rho if rho > 10.0 * h else br_rho  # B_ρ/ρ → ∂B_ρ/∂ρ on the axis
    br_z = bz_rho
    bz_z = -br_rho - br_over
    for i in range(3):
        for j in range(3):
            delta = 1.0 if i == j else 0.0
            proj = delta - qh[i] * qh[j]  # P = I − q̂q̂ᵀ
            dBdr[3 * i + j] = scale * (br_rho * qh[i] * qh[j] + br_z * (qh[i] * u[j] + u[i] * qh[j])
                                       + bz_z * u[i] * u[j] + br_over * (proj - u[i] * u[j]))
            dBdu[3 * i + j] = scale * (qh[i] * (-br_rho * z * qh[j] + br_z * r[j])
                                       - br_over * (u[i] * r[j] + z * proj)
                                       + u[i] * (-bz_rho * z * qh[j] + bz_z * r[j])
                                       + bz * delta)
