"""MagHand estimator: hand kinematics, magnet field models, calibration and the pose solver.

A pure numerical library: no network, no database, no user interface. Internally SI units
(metres, radians, tesla) are used for geometry and fields, and µT for sensor readings; files and
the command line use mm, degrees and µT (docs/conventions.md).
"""

__version__ = "0.1.0"
