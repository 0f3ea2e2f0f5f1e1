"""Small dense linear algebra on row-major stack buffers (n ≤ MAXS), inlined where used."""

from libc.math cimport sqrt
from libc.string cimport memcpy

from estimator._core.limits cimport MAXS


cdef inline int cholesky_solve(double* A, double* x, int n) noexcept nogil:
    """Solve A x = b in place (x holds b) for symmetric positive definite A (row-major, n×n).
    A is overwritten with its Cholesky factor. Returns 0, or -1 if A is not positive definite."""
    cdef int i, j, k
    cdef double s
    for j in range(n):
        s = A[j * n + j]
        for k in range(j):
            s -= A[j * n + k] * A[j * n + k]
        if not s > 0.0:
            return -1
        A[j * n + j] = sqrt(s)
        for i in range(j + 1, n):
            s = A[i * n + j]
            for k in range(j):
                s -= A[i * n + k] * A[j * n + k]
            A[i * n + j] = s / A[j * n + j]
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= A[i * n + k] * x[k]
        x[i] = s / A[i * n + i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= A[k * n + i] * x[k]
        x[i] = s / A[i * n + i]
    return 0


cdef inline int spd_inverse(const double* A, double* inv, int n) noexcept nogil:
    """inv = A⁻¹ for symmetric positive definite A (n ≤ MAXS). Returns 0 or -1."""
    cdef double L[MAXS * MAXS]
    cdef double col[MAXS]
    cdef int i, j
    for j in range(n):
        memcpy(L, A, n * n * sizeof(double))
        for i in range(n):
            col[i] = 1.0 if i == j else 0.0
        if cholesky_solve(L, col, n) != 0:
            return -1
        for i in range(n):
            inv[i * n + j] = col[i]
    return 0


cdef inline void matmul(const double* A, const double* B, double* C, int n, int m, int p) noexcept nogil:
    """C (n×p) = A (n×m) · B (m×p), row-major."""
    cdef int i, j, k
    cdef double s
    for i in range(n):
        for j in range(p):
            s = 0.0
            for k in range(m):
                s += A[i * m + k] * B[k * p + j]
            C[i * p + j] = s

