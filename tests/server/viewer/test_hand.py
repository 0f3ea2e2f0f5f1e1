"""The joint rotations against estimator.kinematics (applied with scipy's Rotation)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from estimator.kinematics import bone_direction
from estimator.rig import default_rig
from server.live.events import PoseEvent, PoseStatus
from server.viewer.hand import hand_geometry, joint_quaternions


def test_chained_joint_frames_point_bones_as_the_kinematics_do() -> None:
    rng = np.random.default_rng(3)
    angles = np.column_stack([rng.uniform(0, 90, 50), rng.uniform(0, 110, 50),
                              rng.uniform(0, 70, 50), rng.uniform(-30, 30, 50)])
    q = joint_quaternions(angles)  # (50, 3, 4) wxyz
    assert q.shape == (50, 3, 4)
    total = Rotation.identity(50)
    cumulative = np.cumsum(np.radians(angles[:, :3]), axis=1)
    for j in range(3):
        total = total * Rotation.from_quat(q[:, j, [1, 2, 3, 0]])  # scipy: xyzw
        expected = bone_direction(cumulative[:, j], np.radians(angles[:, 3]))
        np.testing.assert_allclose(total.apply([1.0, 0.0, 0.0]), expected, atol=1e-12)


def test_bad_shape_and_missing_angles() -> None:
    with pytest.raises(ValueError, match="angles_deg"):
        joint_quaternions(np.zeros((2, 3)))
    pose = PoseEvent(0, 0.0, PoseStatus.CONVERGED, 0.5, ("index",),
                     np.array([[1.0, 2.0, 3.0, -4.0]]))
    assert pose.angles_of("middle") is None  # a finger the pose has no angles of
    failed = PoseEvent(0, 0.0, PoseStatus.FAILED, float("nan"), ("index",), np.zeros((1, 4)))
    assert failed.angles_of("index") is None
    got = pose.angles_of("index")
    assert got is not None and got.tolist() == [1, 2, 3, -4]


def test_geometry_of_the_default_rig() -> None:
    rig = default_rig()
    hand = hand_geometry(rig)
    assert [f.name for f in hand.fingers] == ["index", "middle", "ring", "pinky"]
    assert hand.thumb_side == 1.0  # right hand: index at +y, the thumb beyond it
    assert hand.thumb_base[1] > rig.fingers["index"].mcp[1]
    x0 = hand.palm_centre[0] + hand.palm_size[0] / 2
    assert x0 == pytest.approx(max(f.mcp[0] for f in rig.fingers.values()))
