"""CSV and JSON exports: checked against the estimator's own pose/recording readers and writers."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import replace
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from estimator.errors import InputError
from estimator.io.poses import Poses, read_poses, write_poses
from estimator.io.recording import read_recording
from server.exports import SessionData, to_csv, to_json
from tests.server.exports.sessions import FAILED, simulated_session


@pytest.fixture(scope="module")
def data() -> SessionData:
    return simulated_session()


def test_csv_holds_the_pose_file_with_status_residual_time_and_sd(
        data: SessionData, tmp_path: Path) -> None:
    path = tmp_path / "poses.csv"
    write_poses(path, data.poses)  # the estimator's writer: the reference
    reference = list(csv.reader(path.open(encoding="utf-8")))
    rows = list(csv.reader(io.StringIO(to_csv(data))))
    assert rows[0][:8] == ["t", "utc", "status", "residual_uT", "index_mcp", "index_pip",
                           "index_dip", "index_abd"]
    assert rows[0][20:22] == ["index_mcp_sd", "index_pip_sd"] and len(rows[0]) == 36
    pose = [0, *range(4, 20)]
    assert [[r[i] for i in pose] for r in rows] == reference  # the pose file's cells, exactly
    assert rows[1 + FAILED[0]][4:] == [""] * 32  # a failed frame keeps its row, empty cells
    assert rows[1 + FAILED[0]][2] == "failed" and rows[1 + FAILED[0]][3] == ""
    assert rows[1][1] == "2024-03-05T09:30:00.000Z" and rows[2][1] == "2024-03-05T09:30:00.020Z"
    assert rows[1][3] == "0.5000" and rows[8][2] == "bounded"  # every 7th frame is bounded
    assert all(cell == "" for cell in rows[1][20:])  # no uncertainty given: empty


def test_csv_sd_columns_hold_each_angles_uncertainty(data: SessionData) -> None:
    sd = np.full(data.poses.angles.shape, np.nan)
    sd[5] = np.arange(16).reshape(4, 4) / 10
    rows = list(csv.reader(io.StringIO(to_csv(replace(data, sd=sd)))))
    assert rows[6][20:36] == [f"{v / 10:.4f}" for v in range(16)]
    assert rows[6][rows[0].index("ring_pip_sd")] == "0.9000"
    assert rows[7][20] == ""


def test_failed_status_empties_the_row_even_with_angles(data: SessionData, tmp_path: Path) -> None:
    angles = np.nan_to_num(data.poses.angles, nan=5.0)  # a solver that left numbers behind
    kept = replace(data, poses=Poses(data.poses.t, data.fingers, angles))
    path = tmp_path / "p.csv"
    path.write_text(to_csv(kept), encoding="utf-8")
    back = read_poses(path)
    assert np.all(np.isnan(back.angles[FAILED]))
    assert np.allclose(back.angles[50], data.poses.angles[50], atol=5e-5)


def test_csv_with_raw_reads_back_as_poses_and_recording(data: SessionData, tmp_path: Path) -> None:
    path = tmp_path / "export.csv"
    path.write_text(to_csv(data, raw=True), encoding="utf-8")
    header = path.read_text(encoding="utf-8").splitlines()[0].split(",")
    assert header[36:39] == ["s0_x", "s0_y", "s0_z"]
    assert header[-4:] == ["qw", "qx", "qy", "qz"]
    poses = read_poses(path)
    assert poses.fingers == data.fingers
    assert np.allclose(poses.angles, data.poses.angles, atol=5e-5, equal_nan=True)
    rec = read_recording(path, data.rig)
    assert data.raw is not None and rec.quaternions is not None
    assert np.allclose(rec.raw, data.raw.raw, atol=5e-6, equal_nan=True)
    assert data.raw.quaternions is not None
    assert np.allclose(rec.quaternions, data.raw.quaternions, atol=1e-6)


def test_raw_export_without_readings_names_the_field(data: SessionData) -> None:
    with pytest.raises(InputError, match="'raw'"):
        to_csv(replace(data, raw=None), raw=True)


def test_json_metadata_and_frames(data: SessionData) -> None:
    doc = json.loads(json.dumps(to_json(data, raw=True)))  # must be plain JSON
    assert doc["session"]["id"] == "sess-1" and doc["patient"] == {"id": "pat-7"}
    assert "Ada" not in json.dumps(doc)  # the name stays out of the data export
    assert doc["poses"] == "final"
    assert doc["units"]["angles"] == "deg" and doc["units"]["raw"] == "uT"
    assert "flexion positive" in doc["sign_convention"]
    assert datetime.fromisoformat(doc["session"]["started_at"]) == data.started_at
    header = to_csv(data, raw=True).splitlines()[0].split(",")
    assert doc["columns"] == [c for c in header if c not in ("utc", "status", "residual_uT")]
    header = doc["columns"]
    frames = np.array(doc["frames"], dtype=float)  # None -> nan
    assert frames.shape == (data.n_frames, len(header))
    assert np.allclose(frames[:, 0], data.poses.t)
    assert np.allclose(frames[:, 1:17].reshape(-1, 4, 4), data.poses.angles, atol=5e-5,
                       equal_nan=True)
    assert all(v is None for v in doc["frames"][FAILED[0]][1:17])
    assert doc["status"][FAILED[0]] == "failed" and len(doc["status"]) == data.n_frames
    assert doc["residual_uT"][FAILED[0]] is None
    assert doc["residual_uT"][0] == pytest.approx(0.5)


def test_json_without_raw_has_only_pose_columns(data: SessionData) -> None:
    doc = to_json(replace(data, which="live"))
    assert doc["poses"] == "live"
    assert len(doc["columns"]) == 33 and "raw" not in doc["units"]  # t, angles, their sd
    assert doc["columns"][17] == "index_mcp_sd" and doc["units"]["sd"] == "deg"
    assert doc["gaps"] == [{"t_start": 2.0, "t_end": 2.22, "kind": "failed", "frames": 11,
                            "first_row": 100, "last_row": 110},
                           {"t_start": 8.0, "t_end": 8.02, "kind": "failed", "frames": 1,
                            "first_row": 400, "last_row": 400}]


@pytest.mark.parametrize(("change", "field"), [
    ({"status": ["converged"] * 3}, "'status'"),
    ({"which": "offline"}, "'which'"),
    ({"hand": "both"}, "'hand'"),
    ({"started_at": datetime(2024, 1, 1)}, "'started_at'"),
    ({"residual_ut": np.zeros(2)}, "'residual_ut'"),
    ({"session_id": ""}, "'session_id'"),
])
def test_session_data_rejects_bad_fields(data: SessionData, change: dict[str, object],
                                         field: str) -> None:
    with pytest.raises(InputError, match=field):
        replace(data, **change)  # type: ignore[arg-type]


def test_session_data_rejects_bad_status_and_shapes(data: SessionData) -> None:
    status = list(data.status)
    status[3] = "ok"
    with pytest.raises(InputError, match="'ok' is not one of"):
        replace(data, status=status)
    with pytest.raises(InputError, match=r"'poses\.angles'"):
        replace(data, poses=Poses(data.poses.t, data.fingers, data.poses.angles[:, :3]))
    assert data.raw is not None
    with pytest.raises(InputError, match="'raw'"):
        replace(data, raw=replace(data.raw, t=data.raw.t + 1.0))
