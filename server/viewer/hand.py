"""The 3D hand's geometry from a rig (metres, hand frame H) and the joint rotations of a pose.

Each finger is a chain of three frames: MCP at the rig's joint centre rotated by
R_z(φ_MCP) R_y(θ_MCP), then PIP at (l1, 0, 0) of it rotated by R_y(θ_PIP), then DIP at
(l2, 0, 0) rotated by R_y(θ_DIP): the composition is estimator.kinematics' bone direction
d_i = R_z(φ) R_y(Θ_i) e_x (docs/conventions.md), so a bone's segment lies along its frame's +x.
The rig has no thumb: it is drawn static beside the index (radial side).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimator.rig import Rig

FloatArray = NDArray[np.float64]
JOINT_NAMES = ("mcp", "pip", "dip")
#: the static thumb's segment lengths (m) and its fixed opposition angle (rad, about z)
THUMB_BONES = (0.045, 0.032, 0.025)
THUMB_ANGLE = np.radians(50.0)


@dataclass(frozen=True)
class FingerGeometry:
    name: str
    mcp: tuple[float, float, float]  # m, hand frame
    bones: tuple[float, float, float]  # m, l1 l2 l3
    magnet_offset: tuple[float, float, float]  # m, distal frame (along, lateral, dorsal)
    has_magnet: bool


@dataclass(frozen=True)
class HandGeometry:
    """What the scene draws: fingers, sensors (m), magnet cylinder (m), palm box (m), thumb base."""

    fingers: tuple[FingerGeometry, ...]
    sensors: tuple[tuple[str, tuple[float, float, float]], ...]
    magnet_length: float
    magnet_diameter: float
    palm_centre: tuple[float, float, float]
    palm_size: tuple[float, float, float]
    thumb_base: tuple[float, float, float]
    thumb_side: float  # +1: the thumb is towards +y, -1 towards -y


def hand_geometry(rig: Rig) -> HandGeometry:
    """The geometry of `rig` (which was validated when it was stored)."""
    fingers = tuple(FingerGeometry(f.name, f.mcp, f.bones, f.magnet_offset,
                                   f.name in rig.magnets_on) for f in rig.fingers.values())
    if not fingers:
        raise ValueError("rig: 'fingers' is empty, there is no hand to draw")
    mcp = np.array([f.mcp for f in fingers])
    by_name = {f.name: np.array(f.mcp) for f in fingers}
    side = 1.0
    if "index" in by_name and "pinky" in by_name:
        side = 1.0 if by_name["index"][1] >= by_name["pinky"][1] else -1.0
    y_lo, y_hi = float(mcp[:, 1].min()) - 0.012, float(mcp[:, 1].max()) + 0.012
    x_hi, x_lo = float(mcp[:, 0].max()), float(mcp[:, 0].min()) - 0.075
    z = float(mcp[:, 2].mean())
    radial_y = y_hi if side > 0 else y_lo
    return HandGeometry(
        fingers=fingers,
        sensors=tuple((s.id, s.position) for s in rig.sensors),
        magnet_length=rig.magnet.length, magnet_diameter=rig.magnet.diameter,
        palm_centre=((x_lo + x_hi) / 2, (y_lo + y_hi) / 2, z),
        palm_size=(x_hi - x_lo, y_hi - y_lo, 0.02),
        thumb_base=(x_lo + 0.025, radial_y, z),
        thumb_side=side)


def _quat_y(angle: FloatArray) -> FloatArray:
    half = angle / 2
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, np.sin(half), zero], axis=-1)


def _quat_z(angle: FloatArray) -> FloatArray:
    half = angle / 2
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], axis=-1)


def quat_multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product a·b of wxyz quaternions, shapes (..., 4) broadcast."""
    p, q = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    w1, x1, y1, z1 = np.moveaxis(p, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(q, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def joint_quaternions(angles_deg: ArrayLike) -> FloatArray:
    """Local wxyz rotations of the MCP, PIP and DIP frames.

    angles_deg (..., 4): θ_MCP, θ_PIP, θ_DIP, φ_MCP in degrees (the pose columns' order);
    returns (..., 3, 4). A NaN angle is treated as 0 (the caller decides what to hold)."""
    a = np.radians(np.nan_to_num(np.asarray(angles_deg, dtype=float)))
    if a.shape[-1:] != (4,):
        raise ValueError(f"angles_deg: expected shape (..., 4), got {a.shape}")
    mcp = quat_multiply(_quat_z(a[..., 3]), _quat_y(a[..., 0]))
    return np.stack([mcp, _quat_y(a[..., 1]), _quat_y(a[..., 2])], axis=-2)


def thumb_quaternion(side: float) -> FloatArray:
    """The static thumb's wxyz: pointing forward and out to the radial side, (4,)."""
    return _quat_z(np.asarray(side * THUMB_ANGLE))
