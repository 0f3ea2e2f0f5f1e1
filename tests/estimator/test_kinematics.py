"""Kinematics in closed-form poses, and the bounds."""

from __future__ import annotations

import numpy as np

from estimator.kinematics import (
    DIP_COUPLING,
    LOWER_BOUNDS,
    THESIS_LOWER,
    THESIS_UPPER,
    UPPER_BOUNDS,
    finger_chain,
    full_angles,
    magnet_pose,
)

MCP = np.array([0.025, 0.027, -0.015])
BONES = np.array([0.046, 0.026, 0.018])


def test_straight_finger_points_distally() -> None:
    chain = finger_chain([0.0, 0.0, 0.0], MCP, BONES)
    np.testing.assert_allclose(chain.pip, MCP + np.array([BONES[0], 0, 0]))
    np.testing.assert_allclose(chain.tip, MCP + np.array([BONES.sum(), 0, 0]))
    np.testing.assert_allclose(chain.tip_direction, [1, 0, 0])


def test_mcp_90_points_the_finger_palmar() -> None:
    chain = finger_chain([np.pi / 2, 0.0, 0.0], MCP, BONES)
    np.testing.assert_allclose(chain.tip, MCP + np.array([0, 0, -BONES.sum()]), atol=1e-15)
    np.testing.assert_allclose(chain.tip_direction, [0, 0, -1], atol=1e-15)


def test_fist_closed_form() -> None:
    t_mcp, t_pip = np.radians(90), np.radians(90)
    chain = finger_chain([t_mcp, t_pip, 0.0], MCP, BONES)
    dip_angle = t_mcp + t_pip + DIP_COUPLING * t_pip  # 240°
    expected_dip = MCP + np.array([-BONES[1], 0, -BONES[0]])
    np.testing.assert_allclose(chain.dip, expected_dip, atol=1e-15)
    expected_tip = expected_dip + BONES[2] * np.array([np.cos(dip_angle), 0, -np.sin(dip_angle)])
    np.testing.assert_allclose(chain.tip, expected_tip, atol=1e-15)


def test_abduction_rotates_about_z_towards_y() -> None:
    phi = np.radians(20)
    chain = finger_chain([0.0, 0.0, phi], MCP, BONES)
    np.testing.assert_allclose(chain.tip - MCP, BONES.sum() * np.array([np.cos(phi), np.sin(phi), 0]))


def test_vectorised_and_polarity() -> None:
    rng = np.random.default_rng(0)
    states = rng.uniform(LOWER_BOUNDS, UPPER_BOUNDS, size=(5, 4, 3))
    mcp = rng.normal(size=(4, 3)) * 0.02
    centre, axis = magnet_pose(states, mcp, BONES, polarity=-1)
    assert centre.shape == (5, 4, 3)
    single = finger_chain(states[2, 1], mcp[1], BONES)
    np.testing.assert_allclose(centre[2, 1], single.tip)
    np.testing.assert_allclose(axis[2, 1], -single.tip_direction)
    np.testing.assert_allclose(np.linalg.norm(axis, axis=-1), 1.0)


def test_bones_keep_their_lengths() -> None:
    rng = np.random.default_rng(1)
    states = rng.uniform(LOWER_BOUNDS, UPPER_BOUNDS, size=(100, 3))
    chain = finger_chain(states, MCP, BONES)
    for start, end, length in ((chain.mcp, chain.pip, BONES[0]), (chain.pip, chain.dip, BONES[1]),
                               (chain.dip, chain.tip, BONES[2])):
        np.testing.assert_allclose(np.linalg.norm(end - start, axis=-1), length)


def test_bounds_and_full_angles() -> None:
    # docs/conventions.md: hyperextension is negative flexion
    np.testing.assert_allclose(np.degrees(LOWER_BOUNDS), [-50, -25, -35])
    np.testing.assert_allclose(np.degrees(UPPER_BOUNDS), [95, 115, 35])
    np.testing.assert_allclose(np.degrees(THESIS_LOWER), [0, 0, -30])
    np.testing.assert_allclose(np.degrees(THESIS_UPPER), [90, 110, 30])
    np.testing.assert_allclose(full_angles([0.3, 0.6, -0.1]), [0.3, 0.6, 0.4, -0.1])


def test_magnet_offset_lives_in_the_distal_bone_frame() -> None:
    offset = np.array([0.001, 0.002, 0.003])  # along, lateral, dorsal
    straight, _ = magnet_pose([0.0, 0.0, 0.0], MCP, BONES, offset=offset)
    np.testing.assert_allclose(straight, MCP + np.array([BONES.sum(), 0, 0]) + offset)
    # MCP at 90°: the finger points to −z, its dorsal side faces +x
    bent, axis = magnet_pose([np.pi / 2, 0.0, 0.0], MCP, BONES, offset=offset)
    np.testing.assert_allclose(axis, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(bent, MCP + np.array([0.003, 0.002, -BONES.sum() - 0.001]), atol=1e-12)
    # any pose: the offset keeps its distance from the DIP joint and turns with the bone
    rng = np.random.default_rng(3)
    states = rng.uniform(LOWER_BOUNDS, UPPER_BOUNDS, size=(50, 3))
    chain = finger_chain(states, MCP, BONES)
    centre, _ = magnet_pose(states, MCP, BONES, offset=[0.0, 0.002, 0.003])
    np.testing.assert_allclose(np.linalg.norm(centre - chain.dip, axis=-1),
                               np.hypot(BONES[2], np.hypot(0.002, 0.003)))
    np.testing.assert_allclose(np.einsum("fi,fi->f", centre - chain.tip, chain.tip_direction),
                               0.0, atol=1e-12)
