"""Finger forward kinematics (docs/conventions.md), vectorised over any leading shape.

A finger state is x = (θ_MCP, θ_PIP, φ_MCP) in radians; θ_DIP = 2/3 θ_PIP.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

DIP_COUPLING = 2.0 / 3.0
#: Default bounds per state component (rad): θ_MCP, θ_PIP, φ_MCP (docs/conventions.md). Negative
#: flexion is hyperextension.
LOWER_BOUNDS = np.radians([-50.0, -25.0, -35.0])
UPPER_BOUNDS = np.radians([95.0, 115.0, 35.0])
#: The thesis' bounds (flexion from straight only). The calibration recordings' bundle keeps
#: them: their protocol poses do not go past straight, and freeing them there let the fit
#: trade hyperextension for rig error (sample-real4x8: 3.15° → 4.6°).
THESIS_LOWER = np.radians([0.0, 0.0, -30.0])
THESIS_UPPER = np.radians([90.0, 110.0, 30.0])
#: σ (rad) of the one-sided prior below straight on θ_MCP and θ_PIP (none on φ): near the
#: open hand the field hardly changes with flexion, so without it noise pushes resting fingers
#: into hyperextension (4/8-still 2.31° → 10.3° with the wide bounds alone); a real −30°
#: changes the readings by far more than the prior's pull. The ratio follows the bounds' (PIP
#: hyperextends half as far as MCP). Chosen with bench/pipeline.py
#: (see docs/notes/2026-12-22-estimator-choices.md, "Hyperextension").
EXTENSION_SD = np.radians([4.0, 2.0, np.inf])


class FingerChain(NamedTuple):
    """Joint positions (m) of one or many fingers, each of shape (..., 3)."""

    mcp: FloatArray
    pip: FloatArray
    dip: FloatArray
    tip: FloatArray
    tip_direction: FloatArray  # unit vector d3 of the distal bone


def bone_direction(theta: ArrayLike, phi: ArrayLike) -> FloatArray:
    """d = R_z(φ) R_y(Θ) e_x for cumulative flexion Θ and ab/adduction φ; shape (..., 3)."""
    theta = np.asarray(theta, dtype=float)
    phi = np.asarray(phi, dtype=float)
    ct = np.cos(theta)
    return np.stack(np.broadcast_arrays(np.cos(phi) * ct, np.sin(phi) * ct, -np.sin(theta)),
                    axis=-1)


def finger_chain(states: ArrayLike, mcp: ArrayLike, bones: ArrayLike,
                 dip: ArrayLike = DIP_COUPLING) -> FingerChain:
    """Joint and fingertip positions.

    states: (..., 3) rad; mcp: (..., 3) m, MCP joint centres; bones: (..., 3) m, l1, l2, l3;
    dip: θ_DIP / θ_PIP (the estimator's 2/3; the simulator gives a hand its own, per finger).
    Leading shapes broadcast against each other.
    """
    x = np.asarray(states, dtype=float)
    p = np.asarray(mcp, dtype=float)
    length = np.asarray(bones, dtype=float)
    t_mcp, t_pip, phi = x[..., 0], x[..., 1], x[..., 2]
    d1 = bone_direction(t_mcp, phi)
    d2 = bone_direction(t_mcp + t_pip, phi)
    d3 = bone_direction(t_mcp + (1.0 + np.asarray(dip, dtype=float)) * t_pip, phi)
    pip = p + length[..., 0:1] * d1
    dip = pip + length[..., 1:2] * d2
    tip = dip + length[..., 2:3] * d3
    p_full = np.broadcast_to(p, tip.shape)
    return FingerChain(p_full, pip, dip, tip, d3)


def distal_frame(states: ArrayLike, dip: ArrayLike = DIP_COUPLING
                 ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The distal bone's axes (d3, lateral, dorsal), each (..., 3): R_z(φ) R_y(Θ3) applied to
    e_x, e_y, e_z. A magnet's mounting offset is given in this frame."""
    x = np.asarray(states, dtype=float)
    theta = x[..., 0] + (1.0 + np.asarray(dip, dtype=float)) * x[..., 1]
    phi = x[..., 2]
    along = bone_direction(theta, phi)
    zero = np.zeros_like(phi)
    lateral = np.stack(np.broadcast_arrays(-np.sin(phi), np.cos(phi), zero), axis=-1)
    st = np.sin(theta)
    dorsal = np.stack(np.broadcast_arrays(np.cos(phi) * st, np.sin(phi) * st, np.cos(theta)),
                      axis=-1)
    return along, lateral, dorsal


def tilted_axis(tilt: ArrayLike) -> FloatArray:
    """The magnet's unit axis in the distal bone's frame (along, lateral, dorsal), (..., 3),
    for a tilt (..., 2) rad on its ring towards the lateral and dorsal sides: the axis
    (1, tan lateral, tan dorsal), normalised; no tilt is the bone's own axis."""
    t = np.tan(np.asarray(tilt, dtype=float))
    axis = np.concatenate([np.ones((*t.shape[:-1], 1)), t], axis=-1)
    out: FloatArray = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    return out


def axis_tilt(axis: ArrayLike) -> FloatArray:
    """The tilt (..., 2) rad (lateral, dorsal) of unit axes (..., 3) in the distal frame: the
    inverse of tilted_axis."""
    a = np.asarray(axis, dtype=float)
    out: FloatArray = np.arctan2(a[..., 1:], a[..., :1])
    return out


def magnet_pose(states: ArrayLike, mcp: ArrayLike, bones: ArrayLike, polarity: int = 1,
                offset: ArrayLike | None = None, dip: ArrayLike = DIP_COUPLING,
                axis: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Magnet centre (m) and unit magnetisation axis (polarity · d3), both (..., 3).

    offset (..., 3) m: where the magnet's centre sits relative to the fingertip point T, in the
    distal bone's frame (along the bone, lateral, dorsal); a ring puts it a few mm off axis.
    axis (..., 3): the magnet's axis in that frame when it is tilted on its ring (unit; None:
    along the bone). dip: as in finger_chain."""
    chain = finger_chain(states, mcp, bones, dip)
    centre = chain.tip
    direction = chain.tip_direction
    if offset is not None or axis is not None:
        along, lateral, dorsal = distal_frame(states, dip)
        if offset is not None:
            o = np.asarray(offset, dtype=float)
            centre = centre + o[..., 0:1] * along + o[..., 1:2] * lateral + o[..., 2:3] * dorsal
        if axis is not None:
            a = np.asarray(axis, dtype=float)
            direction = a[..., 0:1] * along + a[..., 1:2] * lateral + a[..., 2:3] * dorsal
    return centre, polarity * direction


def full_angles(states: ArrayLike) -> FloatArray:
    """(θ_MCP, θ_PIP, θ_DIP, φ_MCP) from states (..., 3): the pose file's column order."""
    x = np.asarray(states, dtype=float)
    return np.stack([x[..., 0], x[..., 1], DIP_COUPLING * x[..., 1], x[..., 2]], axis=-1)
