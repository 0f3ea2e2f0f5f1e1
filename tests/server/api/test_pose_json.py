"""The live stream's pose message (docs/api.md) made from the hub's PoseEvent at the WebSocket edge:
its keys, order and rounding."""

from __future__ import annotations

import json
import math

import numpy as np

from server.api.stream import as_json, pose_json
from server.live.events import PoseEvent, PoseStatus


def test_a_pose_keeps_api_md_keys_and_rounding() -> None:
    pose = PoseEvent(7, 1.234567, PoseStatus.BOUNDED, 0.123456, ("index", "ring"),
                     np.array([[10.123, 20.456, 30.789, -4.444], [1.0, 2.005, 3.0, 0.0]]))
    got = pose_json(pose)
    assert got == {"seq": 7, "t": 1.2346, "status": "bounded", "residual_uT": 0.123,
                   "fingers": {"index": {"mcp": 10.12, "pip": 20.46, "dip": 30.79, "abd": -4.44},
                               "ring": {"mcp": 1.0, "pip": 2.0, "dip": 3.0, "abd": 0.0}}}
    assert json.dumps(got) == (
        '{"seq": 7, "t": 1.2346, "status": "bounded", "residual_uT": 0.123, "fingers": '
        '{"index": {"mcp": 10.12, "pip": 20.46, "dip": 30.79, "abd": -4.44}, '
        '"ring": {"mcp": 1.0, "pip": 2.0, "dip": 3.0, "abd": 0.0}}}')
    assert type(got["status"]) is str


def test_a_failed_pose_has_no_fingers_and_no_residual() -> None:
    failed = PoseEvent(3, 0.5, PoseStatus.FAILED, 2.0, ("index",), np.ones((1, 4)))
    assert pose_json(failed) == {"seq": 3, "t": 0.5, "status": "failed", "residual_uT": None,
                                 "fingers": {}}
    unknown = PoseEvent(4, 0.5, PoseStatus.MISFIT, math.inf, ("index",), np.zeros((1, 4)))
    assert pose_json(unknown)["residual_uT"] is None
    assert pose_json(unknown)["status"] == "disturbed"  # api.md knows no `misfit` on the wire


def test_sd_has_the_shape_of_fingers_and_only_when_every_angle_was_judged() -> None:
    angles = np.array([[10.0, 20.0, 13.3, 1.0]])
    sd = np.array([[1.234, 2.345, 1.567, 0.5]])
    pose = PoseEvent(1, 0.1, PoseStatus.DISTURBED, 9.0, ("index",), angles, sd)
    got = pose_json(pose)
    assert got["status"] == "disturbed" and got["fingers"]["index"]["mcp"] == 10.0
    assert got["sd"] == {"index": {"mcp": 1.23, "pip": 2.35, "dip": 1.57, "abd": 0.5}}
    sd[0, 2] = np.nan
    assert "sd" not in pose_json(PoseEvent(1, 0.1, PoseStatus.CONVERGED, 0.5, ("index",),
                                           angles, sd))
    assert "sd" not in pose_json(PoseEvent(1, 0.1, PoseStatus.CONVERGED, 0.5, ("index",),
                                           angles))


def test_events_go_out_as_they_are() -> None:
    event = {"event": "behind", "skipped": 2, "live_skipped": 2}
    assert as_json(event) is event
