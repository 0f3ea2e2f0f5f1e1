"""The measurement model: readings of a rig's sensors for given finger states.

`Geometry` gathers the arrays a model needs (validated once from a `Rig`);
`predict_readings` is the numpy reference, `compiled_model` the fast Cython twin that also
gives the Jacobian and runs the solver.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimator import _core
from estimator.errors import InputError
from estimator.fields import cylinder_field, dipole_field
from estimator.fields.dipole import cylinder_moment
from estimator.kinematics import (
    EXTENSION_SD,
    LOWER_BOUNDS,
    THESIS_LOWER,
    THESIS_UPPER,
    UPPER_BOUNDS,
    magnet_pose,
    tilted_axis,
)
from estimator.rig import Rig

FloatArray = NDArray[np.float64]
FieldModel = Literal["cylinder", "dipole"]
FIELD_MODELS: tuple[FieldModel, ...] = ("cylinder", "dipole")
TESLA_TO_UT = 1e6


@dataclass(frozen=True)
class Geometry:
    """Arrays of the fingers being estimated and the sensors being used (SI units).

    mcp, bones: (K, 3) m; sensor_positions: (N, 3) m; sensor_rotations: (N, 3, 3), columns are
    the sensor axes in the hand frame; lower, upper: (K, 3) rad bounds; magnet_offset: (K, 3) m,
    the magnet centre relative to the fingertip point in the distal bone's frame; magnet_axis:
    (K, 3) unit, the magnet's axis in that frame (None: along the bone).
    """

    fingers: tuple[str, ...]
    sensor_ids: tuple[str, ...]
    mcp: FloatArray
    bones: FloatArray
    sensor_positions: FloatArray
    sensor_rotations: FloatArray
    length: float
    diameter: float
    remanence: float
    polarity: int
    lower: FloatArray
    upper: FloatArray
    magnet_offset: FloatArray
    #: (K, 3) rad: σ of the one-sided prior below 0 (hyperextension must be earned by the
    #: readings; kinematics.EXTENSION_SD); inf or None: none
    extension_sd: FloatArray | None = None
    magnet_axis: FloatArray | None = None

    @property
    def n_fingers(self) -> int:
        return len(self.fingers)

    @property
    def n_sensors(self) -> int:
        return len(self.sensor_ids)


def geometry(rig: Rig, fingers: list[str] | None = None,
             sensors: list[str] | None = None) -> Geometry:
    """Geometry for the named fingers (default: all magnet-wearing) and sensors (default: all)."""
    fingers = list(rig.magnets_on) if fingers is None else fingers
    sensors = rig.sensor_ids if sensors is None else sensors
    if not fingers:
        raise InputError("--fingers", "no finger to estimate: the rig's 'magnets_on' is empty")
    for name in fingers:
        if name not in rig.magnets_on:
            raise InputError("--fingers", f"finger '{name}' wears no magnet in the rig "
                             f"(magnets_on: {', '.join(rig.magnets_on) or 'none'})")
    if len(set(fingers)) != len(fingers):
        raise InputError("--fingers", "a finger is named twice")
    if len(fingers) > 4:
        raise InputError("--fingers", "at most four fingers can be estimated")
    known = rig.sensor_ids
    for sid in sensors:
        if sid not in known:
            raise InputError("--sensors", f"unknown sensor id '{sid}' (rig has {', '.join(known)})")
    if len(set(sensors)) != len(sensors):
        raise InputError("--sensors", "a sensor is named twice")
    if not sensors:
        raise InputError("--sensors", "no sensor to estimate from")
    by_id = {s.id: s for s in rig.sensors}
    order = [f for f in rig.magnets_on if f in fingers]
    k = len(order)
    return Geometry(
        fingers=tuple(order),
        sensor_ids=tuple(sensors),
        mcp=np.array([rig.fingers[f].mcp for f in order], dtype=float),
        bones=np.array([rig.fingers[f].bones for f in order], dtype=float),
        sensor_positions=np.array([by_id[s].position for s in sensors], dtype=float),
        sensor_rotations=np.array([by_id[s].rotation_matrix for s in sensors], dtype=float),
        length=rig.magnet.length,
        diameter=rig.magnet.diameter,
        remanence=rig.magnet.remanence,
        polarity=rig.magnet.polarity,
        lower=np.tile(LOWER_BOUNDS, (k, 1)),
        upper=np.tile(UPPER_BOUNDS, (k, 1)),
        magnet_offset=np.array([rig.fingers[f].magnet_offset for f in order], dtype=float),
        extension_sd=np.tile(EXTENSION_SD, (k, 1)),
        magnet_axis=tilted_axis([rig.fingers[f].magnet_tilt for f in order]),
    )


def magnet_axes(geom: Geometry) -> FloatArray:
    """(K, 3): each magnet's unit axis in its distal bone's frame."""
    if geom.magnet_axis is None:
        return np.tile([1.0, 0.0, 0.0], (geom.n_fingers, 1))
    return geom.magnet_axis


def thesis_bounded(geom: Geometry) -> Geometry:
    """The geometry within the thesis' bounds (no hyperextension) and without the prior below
    straight: for recordings that do not go past straight (the calibration poses), and where
    the readings cannot tell hyperextension apart (an estimated uniform field)."""
    return replace(geom, lower=np.maximum(geom.lower, THESIS_LOWER),
                   upper=np.minimum(geom.upper, THESIS_UPPER), extension_sd=None)


def one_finger(geom: Geometry, k: int) -> Geometry:
    """The geometry of finger k alone (same sensors and magnet): its field is that finger's
    share of the readings."""
    part = slice(k, k + 1)
    return replace(geom, fingers=geom.fingers[part], mcp=geom.mcp[part], bones=geom.bones[part],
                   lower=geom.lower[part], upper=geom.upper[part],
                   magnet_offset=geom.magnet_offset[part],
                   magnet_axis=None if geom.magnet_axis is None else geom.magnet_axis[part],
                   extension_sd=None if geom.extension_sd is None else geom.extension_sd[part])


def field_at_sensors(geom: Geometry, states: ArrayLike, model: FieldModel = "cylinder",
                     per_magnet: bool = False) -> FloatArray:
    """Magnet field (µT) in the hand frame at every sensor: states (..., K, 3) rad →
    (..., N, 3), or (..., K, N, 3) with per_magnet."""
    x = np.asarray(states, dtype=float)
    centre, axis = magnet_pose(x, geom.mcp, geom.bones, geom.polarity,
                               geom.magnet_offset, axis=geom.magnet_axis)  # (..., K, 3)
    return magnets_field(geom, centre, axis, model, per_magnet)


def magnets_field(geom: Geometry, centre: FloatArray, axis: FloatArray,
                  model: FieldModel = "cylinder", per_magnet: bool = False) -> FloatArray:
    """Field (µT, hand frame) at every sensor of the geometry's magnets with centres and unit
    axes (..., K, 3): (..., N, 3), or (..., K, N, 3) with per_magnet."""
    obs = geom.sensor_positions[None, :, :]  # (1, N, 3)
    c = centre[..., :, None, :]
    u = axis[..., :, None, :]
    if model == "cylinder":
        b = cylinder_field(obs, c, u, geom.length, geom.diameter, geom.remanence)
    elif model == "dipole":
        m = cylinder_moment(geom.length, geom.diameter, geom.remanence) * u
        b = dipole_field(obs, c, m)
    else:
        raise ValueError(f"unknown field model {model!r}")
    field: FloatArray = b * TESLA_TO_UT
    return field if per_magnet else field.sum(axis=-3)


def predict_readings(geom: Geometry, states: ArrayLike,
                     model: FieldModel = "cylinder") -> FloatArray:
    """Readings (µT) in each sensor's own axes: states (..., K, 3) rad → (..., N, 3).

    The numpy reference of the measurement model (no iron, no background field).
    """
    field = field_at_sensors(geom, states, model)
    readings: FloatArray = np.einsum("nji,...nj->...ni", geom.sensor_rotations, field)
    return readings


def uniform_basis(geom: Geometry) -> FloatArray:
    """U (3N, 3): the readings of a uniform field b (hand frame) at every sensor are U · b."""
    basis: FloatArray = np.concatenate([r.T for r in geom.sensor_rotations], axis=0)
    return basis


def compiled_model(geom: Geometry, model: FieldModel = "cylinder") -> _core.Model:
    """The Cython model for this geometry: readings, Jacobian and the bounded solver."""
    if model not in FIELD_MODELS:
        raise InputError("options", f"unknown field model '{model}' (cylinder or dipole)")
    out = _core.Model(
        np.ascontiguousarray(geom.mcp), np.ascontiguousarray(geom.bones),
        np.ascontiguousarray(geom.sensor_positions),
        np.ascontiguousarray(geom.sensor_rotations),
        geom.length, geom.diameter, geom.remanence, geom.polarity, model == "dipole",
        np.ascontiguousarray(geom.lower), np.ascontiguousarray(geom.upper),
        np.ascontiguousarray(geom.magnet_offset),
        np.ascontiguousarray(magnet_axes(geom)),
    )
    if geom.extension_sd is not None:
        out.set_soft_lower(np.zeros(3 * geom.n_fingers),
                           np.ascontiguousarray(geom.extension_sd.ravel()))
    return out
