"""Every export keeps the session's timeline after a link drop, flags disturbed frames and holds
the marks: read back with independent readers (bvh, c3d, fhir.resources, csv)."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import replace
from pathlib import Path

import c3d
import numpy as np
import pytest
from bvh import Bvh
from fhir.resources.R4B.bundle import Bundle

from estimator.io.poses import Poses, read_poses
from server.exports import SessionData, to_bvh, to_c3d, to_csv, to_fhir, to_json
from server.exports.model import Mark
from server.exports.tabular import gaps_csv
from server.reports import session_report
from tests.server.exports.sessions import FAILED, simulated_session

#: frames 200–349 (3 s at 50 Hz) never arrived; frames 500–509 were disturbed
LOST = range(200, 350)
DISTURBED = range(500, 510)
MARKS = [Mark(1.5, "start of fist"), Mark(9.25, "spread")]


@pytest.fixture(scope="module")
def full() -> SessionData:
    return simulated_session()


@pytest.fixture(scope="module")
def dropped(full: SessionData) -> SessionData:
    keep = np.setdiff1d(np.arange(full.n_frames), LOST)
    status = [("disturbed" if i in DISTURBED else full.status[i]) for i in keep]
    assert full.raw is not None
    raw = replace(full.raw, t=full.raw.t[keep], raw=full.raw.raw[keep],
                  quaternions=None if full.raw.quaternions is None
                  else full.raw.quaternions[keep])
    sd = np.full((len(keep), 4, 4), 1.5)
    return replace(full, poses=Poses(full.poses.t[keep], full.fingers, full.poses.angles[keep]),
                   status=status, residual_ut=full.residual_ut[keep], raw=raw, sd=sd,
                   seq=np.arange(len(keep)), recorded=len(keep), marks=MARKS)


def test_bvh_lasts_as_long_as_the_session(full: SessionData, dropped: SessionData) -> None:
    parsed = Bvh(to_bvh(dropped))
    duration = full.poses.t[-1] - full.poses.t[0]
    assert parsed.nframes == full.n_frames  # 16.7 s of file for 19.7 s of session, no more
    assert (parsed.nframes - 1) * parsed.frame_time == pytest.approx(duration)
    # a gap's frames hold the last estimate before it, then the poses go on in time
    held = parsed.frame_joint_channel(250, "index_mcp", "Yrotation")
    assert held == pytest.approx(full.poses.angles[199, 0, 0], abs=1e-3)
    after = parsed.frame_joint_channel(400 + 2, "index_mcp", "Yrotation")
    assert after == pytest.approx(full.poses.angles[402, 0, 0], abs=1e-3)


def c3d_read(data: SessionData) -> tuple[c3d.Reader, np.ndarray, np.ndarray]:
    reader = c3d.Reader(io.BytesIO(to_c3d(data)))
    points, analog = [], []
    for _, p, a in reader.read_frames():
        points.append(p)
        analog.append(a[:, 0])
    return reader, np.array(points), np.array(analog)


def test_c3d_gap_frames_are_invalid_and_status_is_a_channel(full: SessionData,
                                                            dropped: SessionData) -> None:
    reader, points, analog = c3d_read(dropped)
    assert reader.last_frame - reader.first_frame + 1 == full.n_frames == points.shape[0]
    assert reader.point_rate == pytest.approx(50.0) and reader.analog_rate == pytest.approx(50.0)
    assert np.all(points[list(LOST), :, 3] == -1)  # every point of every missing frame
    assert np.all(points[list(FAILED), :, 3] == -1)
    assert np.all(points[[150, 401, 505], :, 3] == 0)  # valid, a disturbed one too
    labels = [label.strip() for label in reader.analog_labels]
    assert labels[:3] == ["STATUS", "RESIDUAL_UT", "INDEX_MCP_SD"] and len(labels) == 18
    status = analog[:, 0]
    assert np.all(status[list(LOST)] == 5) and np.all(status[list(DISTURBED)] == 4)
    assert status[FAILED[0]] == 2 and status[1] == 0 and status[7] == 1  # every 7th bounded
    assert np.all(analog[list(LOST), 1] == -1) and analog[0, 1] == pytest.approx(0.5)
    assert np.all(analog[400, 2:] == pytest.approx(1.5)) and np.all(analog[list(LOST), 2:] == -1)
    units = [u.strip() for u in reader.get("ANALOG:UNITS").string_array]
    assert units[1:3] == ["uT", "deg"]


def test_c3d_events_are_the_marks(dropped: SessionData) -> None:
    reader, _, _ = c3d_read(dropped)
    assert reader.get("EVENT:USED").int16_value == 2
    labels = [label.strip() for label in reader.get("EVENT:LABELS").string_array]
    assert labels == ["start of fist", "spread"]
    times = reader.get("EVENT:TIMES").float_array  # (n, 2): minutes, seconds
    assert np.allclose(60 * times[:, 0] + times[:, 1], [1.5, 9.25])
    assert [c.strip() for c in reader.get("EVENT:CONTEXTS").string_array] == ["General"] * 2
    no_marks, _, _ = c3d_read(replace(dropped, marks=()))
    assert no_marks.get("EVENT:USED").int16_value == 0


def test_csv_rows_are_the_timeline(full: SessionData, dropped: SessionData,
                                   tmp_path: Path) -> None:
    text = to_csv(dropped, raw=True)
    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:]
    assert len(body) == full.n_frames
    status = [r[header.index("status")] for r in body]
    assert status[199] == "converged" and set(status[200:350]) == {"lost"}
    assert set(status[500:510]) == {"disturbed"}
    assert body[200][header.index("utc")] == "2024-03-05T09:30:04.000Z"
    assert body[350][0] == "7.0000"  # the first frame after the drop, at its own time
    assert all(r[header.index("index_mcp")] == "" for r in body[200:350])
    assert body[400][header.index("index_mcp_sd")] == "1.5000"
    path = tmp_path / "export.csv"
    path.write_text(text, encoding="utf-8")
    poses = read_poses(path)  # the estimator's reader skips the text columns
    assert np.allclose(poses.angles[350:], full.poses.angles[350:], atol=5e-5, equal_nan=True)


def test_json_gaps_and_marks(dropped: SessionData) -> None:
    doc = json.loads(json.dumps(to_json(dropped)))
    lost = [g for g in doc["gaps"] if g["kind"] == "lost"]
    assert lost == [{"t_start": 4.0, "t_end": 7.0, "kind": "lost", "frames": 150,
                     "first_row": 200, "last_row": 349}]
    assert doc["marks"] == [{"t": 1.5, "label": "start of fist"},
                            {"t": 9.25, "label": "spread"}]
    assert len(doc["frames"]) == len(doc["status"]) == 700
    assert doc["status"][250] == "lost" and doc["frames"][250][1] is None
    assert doc["frame_interval_s"] == pytest.approx(0.02)
    lines = gaps_csv(dropped).splitlines()
    assert lines[0] == "t_start,t_end,kind,frames,first_row,last_row"
    assert "4.0000,7.0000,lost,150,200,349" in lines


def test_fhir_holds_the_marks_and_states_the_gap(dropped: SessionData) -> None:
    bundle = json.loads(json.dumps(to_fhir(dropped, session_report(dropped))))
    Bundle.model_validate(bundle)
    resources = [e["resource"] for e in bundle["entry"]]
    marks = [r for r in resources if r.get("code", {}).get("coding", [{}])[0].get("code")
             == "session-mark"]
    assert [m["valueString"] for m in marks] == ["start of fist", "spread"]
    assert marks[0]["effectiveDateTime"].startswith("2024-03-05T09:30:01.5")
    rom = next(r for r in resources if r["resourceType"] == "Observation"
               and r["code"]["coding"][0]["code"] == "mcp-flexion-arom")
    note = rom["note"][1]["text"]
    assert "3.0 s link lost" in note and "0.2 s magnetically disturbed" in note
    assert "0.2 s estimate failed (2 stretches)" in note
