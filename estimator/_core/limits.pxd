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

cdef enum:
    ST_CONVERGED = 0
    ST_BOUNDED = 1
    ST_FAILED = 2
