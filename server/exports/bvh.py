"""BVH export: the estimated hand as a skeleton animation (Blender, MotionBuilder, ...).

Coordinates are the hand frame H of docs/conventions.md (+x distal, +z dorsal, +y = z × x) in
millimetres. The root `hand` is the bracket at H's origin; each finger is a chain
`<finger>_mcp` → `<finger>_pip` → `<finger>_dip` → End Site (the fingertip point T). A joint's
OFFSET is its position in its parent's frame: the MCP centre of the rig, then the bone lengths
l1, l2, l3 along the bone's local +x (fingers straight at zero rotation). Every joint has the
channels `Zrotation Yrotation Xrotation`, i.e. local rotation R_z(z) R_y(y) R_x(x) in degrees
(BVH's order: the first channel is the outermost rotation); the MCP gets z = φ_MCP and
y = θ_MCP, so the proximal bone points along R_z(φ) R_y(θ_MCP) e_x exactly as in
estimator.kinematics, the PIP y = θ_PIP and the DIP y = θ_DIP.

BVH has one frame time and no place for anything else, so the motion is the session's
timeline (server.timeline): one frame per frame interval, the frames missing in a gap
included, so the file lasts as long as the session. A frame without a pose (a gap's, a failed
one) holds the last estimate (the first estimate before it). Which frames those are is beside
the file: the CSV export's rows are the BVH's frames one for one (with status, residual and
each angle's sd), and `format=gaps` lists the gaps with their first and last frame.
"""

from __future__ import annotations

import numpy as np

from server.exports.model import FloatArray, SessionData, frame_interval, held_angles

ROOT = "hand"
ROTATION_CHANNELS = "CHANNELS 3 Zrotation Yrotation Xrotation"
ROOT_CHANNELS = "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"


def _vector(values: tuple[float, float, float] | FloatArray) -> str:
    return " ".join(f"{float(v):.4f}" for v in values)


def _hierarchy(data: SessionData) -> list[str]:
    lines = ["HIERARCHY", f"ROOT {ROOT}", "{", "\tOFFSET 0.0000 0.0000 0.0000", f"\t{ROOT_CHANNELS}"]
    for name in data.fingers:
        finger = data.rig.fingers[name]
        offsets = [np.array(finger.mcp) * 1000.0] + [np.array([b * 1000.0, 0.0, 0.0])
                                                     for b in finger.bones]
        depth = 1
        for joint, offset in zip(("mcp", "pip", "dip"), offsets, strict=False):
            pad = "\t" * depth
            lines += [f"{pad}JOINT {name}_{joint}", f"{pad}{{", f"{pad}\tOFFSET {_vector(offset)}",
                      f"{pad}\t{ROTATION_CHANNELS}"]
            depth += 1
        pad = "\t" * depth
        lines += [f"{pad}End Site", f"{pad}{{", f"{pad}\tOFFSET {_vector(offsets[3])}", f"{pad}}}"]
        for level in range(depth - 1, 0, -1):
            lines.append("\t" * level + "}")
    lines.append("}")
    return lines


def motion_channels(data: SessionData) -> FloatArray:
    """(S, 6 + 9 K) channel values of the timeline's rows in the hierarchy's order (degrees;
    root translation 0)."""
    angles, _ = held_angles(data)
    n, k = angles.shape[:2]
    joints = np.zeros((n, k, 3, 3))  # frame, finger, joint (mcp, pip, dip), channel (z, y, x)
    joints[:, :, 0, 0] = angles[:, :, 3]  # φ_MCP about z
    joints[:, :, 0, 1] = angles[:, :, 0]  # θ_MCP about y
    joints[:, :, 1, 1] = angles[:, :, 1]  # θ_PIP
    joints[:, :, 2, 1] = angles[:, :, 2]  # θ_DIP
    return np.hstack([np.zeros((n, 6)), joints.reshape(n, -1)])


def to_bvh(data: SessionData) -> str:
    """The BVH text: hierarchy from the rig (mm), one motion frame per row of the timeline
    (poses and gaps' frames), Frame Time = the median frame interval; needs two frames."""
    dt = frame_interval(data)
    lines = _hierarchy(data)
    lines += ["MOTION", f"Frames: {data.timeline.n_slots}", f"Frame Time: {dt:.6f}"]
    lines += [" ".join(f"{v:.4f}" for v in row) for row in motion_channels(data)]
    return "\n".join(lines) + "\n"
