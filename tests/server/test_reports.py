"""Range-of-motion reports on hand-built angle series with known extremes."""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from estimator.errors import InputError
from estimator.io.poses import Poses
from estimator.rig import default_rig
from server.exports.model import SessionData
from server.reports import progress_report, session_report

RATE = 50.0


def sweep(t: np.ndarray, low: float, high: float) -> np.ndarray:
    """low → high → low every 4 s: 1.5 s smooth moves, each extreme held 0.5 s (as a patient
    holds it for the clinician)."""
    phase = np.mod(t, 4.0)
    up = np.clip(phase / 1.5, 0.0, 1.0)
    down = np.clip((phase - 2.0) / 1.5, 0.0, 1.0)
    u = np.where(phase < 2.0, up, 1.0 - down)
    return np.asarray(low + (high - low) * 0.5 * (1.0 - np.cos(np.pi * u)), dtype=float)


def session(mcp: tuple[float, float] = (-10.0, 85.0), pip: tuple[float, float] = (0.0, 100.0),
            started: datetime = datetime(2024, 5, 1, 10, tzinfo=UTC), session_id: str = "s1",
            which: str = "final") -> SessionData:
    t = np.arange(0.0, 12.0, 1.0 / RATE)
    n = t.size
    angles = np.zeros((n, 4, 4))
    angles[:, :, 0] = sweep(t, *mcp)[:, None]
    angles[:, :, 1] = sweep(t, *pip)[:, None]
    angles[:, :, 2] = 2.0 / 3.0 * angles[:, :, 1]
    angles[:, :, 3] = sweep(t, -10.0, 15.0)[:, None]
    rig = default_rig()
    return SessionData(session_id, "pat-1", "Test Patient", "right", started, rig,
                       Poses(t, ["index", "middle", "ring", "pinky"], angles), ["converged"] * n,
                       np.zeros(n), which, None, {})  # type: ignore[arg-type]


def test_known_extremes_arc_and_tam() -> None:
    report = session_report(session())
    index = report["fingers"]["index"]
    mcp = index["joints"]["mcp"]
    assert mcp["min"] == pytest.approx(-10.0, abs=0.05) and mcp["max"] == pytest.approx(85.0, abs=0.05)
    assert mcp["arc"] == pytest.approx(95.0, abs=0.1)
    assert mcp["hyperextension"] == pytest.approx(10.0, abs=0.05) and mcp["extension_deficit"] == 0
    assert "hyperextension" not in index["joints"]["abd"]  # ab/adduction has no straight
    assert index["joints"]["pip"]["arc"] == pytest.approx(100.0, abs=0.1)
    assert index["joints"]["dip"]["max"] == pytest.approx(200.0 / 3.0, abs=0.05)
    assert index["joints"]["abd"]["arc"] == pytest.approx(25.0, abs=0.05)
    tam = index["tam"]
    # 85 + 100 + 66.7, the MCP's hyperextension is no deficit
    assert tam["value"] == pytest.approx(85.0 + 100.0 + 200.0 / 3.0, abs=0.1)
    assert tam["extension_deficit"] == pytest.approx(0.0, abs=0.05)
    assert tam["normal"] == 260.0 and tam["grade"] == "good"  # 96.8 % < 100 %
    assert report["poses"] == "final" and "flexion positive" in report["sign_convention"]
    assert index["joints"]["mcp"]["normal"]["flexion"] == 90.0


def test_extension_deficits_are_subtracted() -> None:
    report = session_report(session(pip=(15.0, 90.0)))  # the PIP never straightens
    tam = report["fingers"]["ring"]["tam"]
    deficit = 15.0 + 10.0  # PIP 15°, DIP 2/3 · 15°
    pip = report["fingers"]["ring"]["joints"]["pip"]
    assert pip["extension_deficit"] == pytest.approx(15.0, abs=0.05) and pip["hyperextension"] == 0
    assert tam["extension_deficit"] == pytest.approx(deficit, abs=0.1)
    assert tam["value"] == pytest.approx(85.0 + 90.0 + 60.0 - deficit, abs=0.1)
    assert tam["grade"] == "good"  # 210 / 260 = 80.8 %


def test_single_frame_glitches_do_not_set_the_range() -> None:
    data = session()
    angles = data.poses.angles.copy()
    angles[100, 0, 0] = 150.0  # one-frame spikes
    angles[250, 0, 0] = -60.0
    angles[300:302, 0, 1] = 140.0  # a two-frame spike
    angles[400:420, 1] = np.nan  # frames not estimated
    status = list(data.status)
    status[500:505] = ["failed"] * 5
    angles[500:505] = 170.0  # a failed frame's numbers are ignored
    report = session_report(replace(data, poses=Poses(data.poses.t, data.fingers, angles),
                                    status=status))
    index = report["fingers"]["index"]["joints"]
    assert index["mcp"]["max"] == pytest.approx(85.0, abs=0.05)
    assert index["mcp"]["min"] == pytest.approx(-10.0, abs=0.05)
    assert index["pip"]["max"] == pytest.approx(100.0, abs=0.05)
    assert report["fingers"]["middle"]["n_estimated"] == data.n_frames - 20 - 5
    assert report["fingers"]["middle"]["joints"]["mcp"]["arc"] == pytest.approx(95.0, abs=0.1)


def test_an_extreme_held_a_fifth_of_a_second_counts() -> None:
    data = session()
    angles = data.poses.angles.copy()
    angles[110:120, 2, 0] = 92.0  # 0.2 s at 92° in the ring's MCP
    report = session_report(replace(data, poses=Poses(data.poses.t, data.fingers, angles)))
    assert report["fingers"]["ring"]["joints"]["mcp"]["max"] == pytest.approx(92.0)
    assert report["method"]["window_frames"] == 11


def test_a_finger_never_estimated_has_no_values() -> None:
    data = session()
    angles = data.poses.angles.copy()
    angles[:, 3] = np.nan
    report = session_report(replace(data, poses=Poses(data.poses.t, data.fingers, angles)))
    pinky = report["fingers"]["pinky"]
    assert pinky["n_estimated"] == 0 and pinky["joints"]["mcp"]["arc"] is None
    assert pinky["tam"]["value"] is None and pinky["tam"]["grade"] is None


def test_progress_in_date_order_with_change_from_the_first() -> None:
    day = datetime(2024, 5, 1, 10, tzinfo=UTC)
    reports = [session_report(session(mcp=(0.0, 70.0), started=day + timedelta(days=14),
                                      session_id="b")),
               session_report(session(mcp=(0.0, 50.0), started=day, session_id="a")),
               session_report(session(mcp=(-5.0, 80.0), started=day + timedelta(days=28),
                                      session_id="c", which="live"))]
    progress = progress_report(reports)
    assert [s["session_id"] for s in progress["sessions"]] == ["a", "b", "c"]
    assert progress["sessions"][2]["poses"] == "live"
    mcp = progress["fingers"]["index"]["joints"]["mcp"]
    assert mcp["arc"] == pytest.approx([50.0, 70.0, 85.0], abs=0.1)
    assert mcp["arc_change"] == pytest.approx([0.0, 20.0, 35.0], abs=0.1)
    tam = progress["fingers"]["index"]["tam"]
    assert tam["change"] == pytest.approx([0.0, 20.0, 30.0], abs=0.1)  # hyperextension: no gain


def test_progress_refuses_mixed_patients() -> None:
    one = session_report(session())
    other = dict(one, patient_id="someone-else")
    with pytest.raises(InputError, match="patient_id"):
        progress_report([one, other])
    with pytest.raises(InputError, match="no session reports"):
        progress_report([])
