"""Fixed sizes of the compiled core's stack buffers, and its status codes."""

cdef enum:
    MAXK = 4           # fingers
    MAXN = 32          # sensors
    MAXP = 12          # unknowns (3 per finger)
    MAXM = 96          # readings (3 per sensor)
    MAXS = 24          # filter state (angles and rates)

cdef enum:
    SOLVE_CONVERGED = 0
    SOLVE_MAXITER = 1
    SOLVE_NONFINITE = 2
    SOLVE_ABANDONED = 3  # still above the caller's cost limit at its check (Model.solve_or_abandon)

cdef enum:
    ST_CONVERGED = 0
    ST_BOUNDED = 1
    ST_FAILED = 2

# what a row of the readings mask says (estimator.solver.rows; estimator.pipeline.Measurements.for_solver)
cdef enum:
    ROW_UNUSED = 0
    ROW_READING = 1
    ROW_AT_LEAST = 2   # a clipped axis: the field there is at least y
    ROW_AT_MOST = 3    # a clipped axis: the field there is at most y


cdef inline double row_residual(double y, double h, unsigned char kind) noexcept nogil:
    """y − h for a reading; for a clipped axis, how far h falls short of its bound (0 past
    it); 0 for an unused row."""
    if kind == ROW_READING:
        return y - h
    if kind == ROW_AT_LEAST:
        return y - h if h < y else 0.0
    if kind == ROW_AT_MOST:
        return y - h if h > y else 0.0
    return 0.0
