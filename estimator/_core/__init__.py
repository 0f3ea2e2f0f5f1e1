"""Compiled hot paths, one module per concern, with `.pxd` files between them:

- fields: the kernels (Bulirsch's cel, the exact cylinder, the dipole) and their test entry points
- model: the forward model (ForwardModel): magnet poses, readings, Jacobian
- solver: Model, the forward model with its bounded Levenberg–Marquardt solver
- tracker: Tracker, the iterated EKF with its motion prior and the RTS smoother

Units inside: metres, radians, µT. Everything here trusts its inputs; `estimator.model` and
`estimator.solver` validate them once at the entry point.
"""

from estimator._core.fields import cel_array, cylinder_field_array
from estimator._core.solver import STATUS_BOUNDED, STATUS_CONVERGED, STATUS_FAILED, Model
from estimator._core.tracker import Tracker

__all__ = ["STATUS_BOUNDED", "STATUS_CONVERGED", "STATUS_FAILED", "Model", "Tracker",
           "cel_array", "cylinder_field_array"]
