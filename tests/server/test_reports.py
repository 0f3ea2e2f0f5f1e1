"""Range-of-motion reports on hand-built angle series with known extremes and known
uncertainty: held extremes, noise below 0° not charted as hyperextension, real hyperextension
charted, each extreme's uncertainty, left-out stretches counted and listed, ROM per marked
phase, the change since the previous session, progress."""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from estimator.errors import InputError
from estimator.io.poses import Poses
from estimator.rig import default_rig
from server.exports.model import SessionData
from server.reports import compare, progress_report, session_report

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
            which: str = "final", seconds: float = 12.0, hand: str = "right") -> SessionData:
    t = np.arange(0.0, seconds, 1.0 / RATE)
    n = t.size
    angles = np.zeros((n, 4, 4))
    angles[:, :, 0] = sweep(t, *mcp)[:, None]
    angles[:, :, 1] = sweep(t, *pip)[:, None]
    angles[:, :, 2] = 2.0 / 3.0 * angles[:, :, 1]
    angles[:, :, 3] = sweep(t, -10.0, 15.0)[:, None]
    rig = default_rig()
    return SessionData(session_id, "pat-1", "Test Patient", hand, started, rig,  # type: ignore[arg-type]
                       Poses(t, ["index", "middle", "ring", "pinky"], angles), ["converged"] * n,
                       np.zeros(n), which, None, {})  # type: ignore[arg-type]


def with_angles(data: SessionData, angles: np.ndarray, status: list[str] | None = None
                ) -> SessionData:
    return replace(data, poses=Poses(data.poses.t, data.fingers, angles),
                   status=list(data.status) if status is None else status)


def noisy(data: SessionData, sigma: float, seed: int = 1) -> SessionData:
    """The same session with white estimator noise of `sigma` degrees on every angle (the DIP
    stays 2/3 of the PIP, as the estimator writes it)."""
    angles = data.poses.angles + np.random.default_rng(seed).normal(0.0, sigma,
                                                                    data.poses.angles.shape)
    angles[:, :, 2] = 2.0 / 3.0 * angles[:, :, 1]
    return with_angles(data, angles)


def test_known_extremes_arc_and_tam() -> None:
    report = session_report(session())
    index = report["fingers"]["index"]
    mcp = index["joints"]["mcp"]
    assert mcp["min"] == pytest.approx(-10.0, abs=0.05) and mcp["max"] == pytest.approx(85.0, abs=0.05)
    assert mcp["arc"] == pytest.approx(95.0, abs=0.1)
    # no sd stored: the min is stated as it is, and said to be of unknown uncertainty
    assert mcp["hyperextension"] == pytest.approx(10.0, abs=0.05) and mcp["extension_deficit"] == 0
    assert mcp["min_sd"] is None and "uncertainty unknown" in mcp["statement"]
    assert report["uncertainty"] == "unknown"
    assert "hyperextension" not in index["joints"]["abd"]  # ab/adduction has no straight
    assert index["joints"]["pip"]["arc"] == pytest.approx(100.0, abs=0.1)
    assert index["joints"]["dip"]["max"] == pytest.approx(200.0 / 3.0, abs=0.05)
    assert "2/3" in index["joints"]["dip"]["derived"] and index["joints"]["pip"]["derived"] is None
    assert index["joints"]["abd"]["arc"] == pytest.approx(25.0, abs=0.05)
    tam = index["tam"]
    # 85 + 100 + 66.7, the MCP's hyperextension is no deficit
    assert tam["value"] == pytest.approx(85.0 + 100.0 + 200.0 / 3.0, abs=0.1)
    assert tam["extension_deficit"] == pytest.approx(0.0, abs=0.05) and tam["sd"] is None
    assert tam["normal"] == 260.0 and tam["grade"] == "good"  # 96.8 % < 100 %
    assert report["poses"] == "final" and "flexion positive" in report["sign_convention"]
    assert index["joints"]["mcp"]["normal"]["flexion"] == 90.0
    assert report["duration_s"] == pytest.approx(12.0) and report["duration"] == "00:12"
    assert report["left_out"]["seconds"] == 0 and report["left_out"]["text"] == "nothing left out"


def test_extension_deficits_are_subtracted() -> None:
    report = session_report(session(pip=(15.0, 90.0)))  # the PIP never straightens
    tam = report["fingers"]["ring"]["tam"]
    deficit = 15.0 + 10.0  # PIP 15°, DIP 2/3 · 15°
    pip = report["fingers"]["ring"]["joints"]["pip"]
    assert pip["extension_deficit"] == pytest.approx(15.0, abs=0.05) and pip["hyperextension"] == 0
    assert pip["past_straight"] == "extension_deficit"
    assert tam["extension_deficit"] == pytest.approx(deficit, abs=0.1)
    assert tam["value"] == pytest.approx(85.0 + 90.0 + 60.0 - deficit, abs=0.1)
    assert tam["grade"] == "good"  # 210 / 260 = 80.8 %


def test_glitches_and_unjudged_frames_do_not_set_the_range() -> None:
    data = session()
    angles = data.poses.angles.copy()
    angles[100, 0, 0] = 150.0  # one-frame spikes
    angles[250, 0, 0] = -60.0
    angles[300:305, 0, 1] = 140.0  # a five-frame spike (0.1 s)
    angles[400:420, 1] = np.nan  # frames not estimated
    status = list(data.status)
    for start, name in ((500, "failed"), (520, "misfit"), (540, "disturbed")):
        status[start:start + 5] = [name] * 5
        angles[start:start + 5] = 170.0  # an unjudged frame's numbers are ignored
    report = session_report(with_angles(data, angles, status))
    index = report["fingers"]["index"]["joints"]
    assert index["mcp"]["max"] == pytest.approx(85.0, abs=0.05)
    assert index["mcp"]["min"] == pytest.approx(-10.0, abs=0.05)
    assert index["pip"]["max"] == pytest.approx(100.0, abs=0.05)
    assert report["fingers"]["middle"]["n_estimated"] == data.n_frames - 20 - 15
    assert report["fingers"]["middle"]["joints"]["mcp"]["arc"] == pytest.approx(95.0, abs=0.1)
    assert report["left_out"]["frames"] == 15
    assert report["left_out"]["by_kind"] == pytest.approx({"failed": 0.1, "misfit": 0.1,
                                                           "disturbed": 0.1})


def test_an_extreme_counts_when_held_a_quarter_second_not_less() -> None:
    data = session()
    angles = data.poses.angles.copy()
    angles[60:75, 2, 0] = 92.0  # 0.3 s at 92° in the ring's MCP: held
    angles[260:270, 3, 0] = 92.0  # 0.2 s in the little finger's: passed, not held
    report = session_report(with_angles(data, angles))
    assert report["fingers"]["ring"]["joints"]["mcp"]["max"] == pytest.approx(92.0)
    assert report["fingers"]["ring"]["joints"]["mcp"]["max_t"] == pytest.approx(1.34, abs=0.1)
    assert report["fingers"]["pinky"]["joints"]["mcp"]["max"] == pytest.approx(85.0, abs=0.05)
    assert report["method"]["hold_frames"] == 25 and report["method"]["hold_s"] == 0.5


def test_noise_below_zero_is_not_hyperextension() -> None:
    """A hand that never goes past straight, its angles with 1.5° of estimator noise and that
    sd stored: every joint 'reaches straight'; without the sd the same min is charted as it
    is, with its uncertainty unknown."""
    data = noisy(session(mcp=(0.0, 80.0), pip=(0.0, 95.0), seconds=40.0), 1.5)
    sd = np.full(data.poses.angles.shape, 1.5)
    sd[:, :, 2] = 1.0  # the DIP's, 2/3 of the PIP's
    report = session_report(data, sd=sd)
    assert report["uncertainty"] != "unknown"
    for finger in report["fingers"].values():
        for name in ("mcp", "pip", "dip"):
            joint = finger["joints"][name]
            assert joint["min"] < 0.0  # the noise does go below straight
            assert joint["past_straight"] == "straight", joint
            assert joint["hyperextension"] == 0 and joint["extension_deficit"] == 0
            assert joint["statement"] == f"reaches straight: 0° (±{2 * joint['min_sd']:.1f}°)"
        mcp = finger["joints"]["mcp"]
        assert abs(mcp["max"] - 80.0) <= 2.0 * mcp["max_sd"]  # the true peak within 2 sd
        assert mcp["arc_sd"] == pytest.approx(np.hypot(1.5, 1.5), abs=0.01)
    unknown = session_report(data)["fingers"]["index"]["joints"]["pip"]
    assert unknown["hyperextension"] > 0 and "uncertainty unknown" in unknown["statement"]


def test_real_hyperextension_is_reported() -> None:
    """MCPs to −35° (as the clinic gloves do) under 1.5° noise with sd 2°: charted, within
    its uncertainty."""
    data = noisy(session(mcp=(-35.0, 60.0), seconds=20.0), 1.5, seed=2)
    report = session_report(data, sd=np.full(data.poses.angles.shape, 2.0))
    for finger in report["fingers"].values():
        mcp = finger["joints"]["mcp"]
        assert mcp["past_straight"] == "hyperextension"
        assert abs(mcp["hyperextension"] - 35.0) <= 2.0 * mcp["min_sd"]
        assert mcp["statement"] == f"hyperextends {mcp['hyperextension']:.1f}° (±4.0°)"


def test_each_extreme_carries_the_uncertainty_where_it_was_reached() -> None:
    """sd 1° while flexed, 3° while extended: the max carries 1°, the min 3°; an extension
    deficit of 4° is within 2 sd (6°) and not stated, with 1° (2 sd = 2°) it is."""
    data = session(mcp=(4.0, 85.0))
    mcp = data.poses.angles[:, :, 0]
    sd = np.where(mcp[..., None] > 40.0, 1.0, 3.0) * np.ones(data.poses.angles.shape)
    report = session_report(data, sd=sd)
    joint = report["fingers"]["index"]["joints"]["mcp"]
    assert joint["max_sd"] == pytest.approx(1.0) and joint["min_sd"] == pytest.approx(3.0)
    assert joint["arc_sd"] == pytest.approx(np.hypot(1.0, 3.0), abs=0.01)
    assert joint["past_straight"] == "straight" and joint["extension_deficit"] == 0
    assert joint["statement"] == "reaches straight: 0° (±6.0°)"
    assert joint["flexion_statement"] == "flexes to 85.0° (±2.0°)"
    tam = report["fingers"]["index"]["tam"]
    # MCP max 1°, PIP + DIP max (1° + 1°, DIP derived: linear), no deficit stated
    assert tam["sd"] == pytest.approx(np.hypot(1.0, 2.0), abs=0.01)
    tight = session_report(data, sd=np.ones(data.poses.angles.shape))
    joint = tight["fingers"]["index"]["joints"]["mcp"]
    assert joint["past_straight"] == "extension_deficit"
    assert joint["extension_deficit"] == pytest.approx(4.0, abs=0.05)
    # MCP max, PIP + DIP max, and now the MCP's stated deficit
    assert tight["fingers"]["index"]["tam"]["sd"] == pytest.approx(np.sqrt(1 + 4 + 1), abs=0.01)
    with pytest.raises(InputError, match="sd has shape"):
        session_report(data, sd=np.ones((3, 4, 4)))


def test_left_out_stretches_are_counted_and_listed() -> None:
    """A magnetic disturbance 03:12–03:24 (steel reads the MCP −50°) and a 3 s link drop."""
    data = session(seconds=240.0)
    t = data.poses.t
    angles = data.poses.angles.copy()
    status = list(data.status)
    steel = (t >= 192.0) & (t < 204.4 - 1e-9)
    angles[steel, 0, 0] = -50.0
    for i in np.flatnonzero(steel):
        status[i] = "disturbed"
    keep = ~((t >= 220.0) & (t < 223.0))
    seq = np.arange(t.size)[keep]
    dropped = replace(with_angles(data, angles, status),
                      poses=Poses(t[keep], data.fingers, angles[keep]),
                      status=[s for s, k in zip(status, keep, strict=True) if k],
                      residual_ut=np.zeros(int(keep.sum())))
    report = session_report(dropped, seq=seq)
    gone = report["left_out"]
    assert gone["seconds"] == pytest.approx(12.4 + 3.0, abs=0.01)
    assert gone["frames"] == 620 and gone["missing_frames"] == 150
    steel_iv, gap = gone["intervals"]
    assert steel_iv["kind"] == "disturbed" and steel_iv["at"] == "03:12–03:24"
    assert steel_iv["seconds"] == pytest.approx(12.4) and steel_iv["what"] == "magnetic disturbance"
    assert gap["kind"] == "missing" and gap["at"] == "03:40–03:43"
    assert gone["text"].startswith("15.4 s left out: magnetic disturbance at 03:12–03:24, no frames")
    assert report["fingers"]["index"]["joints"]["mcp"]["min"] == pytest.approx(-10.0, abs=0.05)
    assert report["duration_s"] == pytest.approx(240.0)
    alone = session_report(with_angles(data, angles, status))
    assert alone["left_out"]["text"] == "12.4 s left out: magnetic disturbance at 03:12–03:24"


def test_range_of_motion_per_marked_phase() -> None:
    """The MCP reaches 50° between 'warm-up' and 'fist', 80° between 'fist' and 'rest'."""
    data = session(seconds=12.0)
    t = data.poses.t
    angles = data.poses.angles.copy()
    angles[:, :, 0] = np.where(t[:, None] < 4.0, sweep(t, 0.0, 50.0)[:, None],
                               sweep(t, 0.0, 80.0)[:, None])
    status = list(data.status)
    status[250:275] = ["disturbed"] * 25  # 0.5 s in the second phase
    marks = [{"t": 8.0, "label": "rest"}, {"t": 0.0, "label": "warm-up"},
             {"t": 4.0, "label": "fist"}]
    report = session_report(with_angles(data, angles, status), marks=marks)
    first, second = report["phases"]
    assert first["label"] == "warm-up → fist" and second["label"] == "fist → rest"
    assert first["at"] == "00:00–00:04" and second["seconds"] == 4.0
    assert first["fingers"]["index"]["joints"]["mcp"]["max"] == pytest.approx(50.0, abs=0.05)
    assert second["fingers"]["index"]["joints"]["mcp"]["max"] == pytest.approx(80.0, abs=0.05)
    assert first["left_out_s"] == 0 and second["left_out_s"] == pytest.approx(0.5)
    assert report["fingers"]["index"]["joints"]["mcp"]["max"] == pytest.approx(80.0, abs=0.05)
    assert [m["label"] for m in report["marks"]] == ["rest", "warm-up", "fist"]


def test_ab_adduction_in_clinical_words() -> None:
    """+y is radial on a right hand, ulnar on a left one (docs/conventions.md)."""
    right = session_report(session())["fingers"]["index"]["joints"]["abd"]
    assert right["radial"] == pytest.approx(15.0, abs=0.05)
    assert right["ulnar"] == pytest.approx(10.0, abs=0.05)
    assert right["statement"].startswith("radial deviation 15.0°")
    left = session_report(session(hand="left"))
    assert left["fingers"]["index"]["joints"]["abd"]["radial"] == pytest.approx(10.0, abs=0.05)
    assert "positive = ulnar deviation" in left["sign_convention"]
    assert "positive = radial deviation" in session_report(session())["sign_convention"]


def test_change_since_the_previous_session_with_its_uncertainty() -> None:
    day = datetime(2024, 5, 1, 10, tzinfo=UTC)
    before = session(mcp=(0.0, 60.0), started=day, session_id="a")
    after = session(mcp=(0.0, 70.0), started=day + timedelta(days=7), session_id="b")
    shape = before.poses.angles.shape
    then = session_report(before, sd=np.full(shape, 2.0))
    now = session_report(after, sd=np.full(shape, 2.0))
    change = compare(now, then)
    assert change is not None and change["session_id"] == "a"
    arc = change["fingers"]["index"]["joints"]["mcp"]["arc"]
    assert arc["change"] == pytest.approx(10.0, abs=0.1)
    assert arc["change_sd"] == pytest.approx(np.hypot(np.hypot(2, 2), np.hypot(2, 2)), abs=0.01)
    assert arc["beyond_uncertainty"] is True  # 10° > 2 · 4°
    small = compare(session_report(session(mcp=(0.0, 62.0)), sd=np.full(shape, 2.0)), then)
    assert small is not None
    assert small["fingers"]["index"]["joints"]["mcp"]["arc"]["beyond_uncertainty"] is False
    assert change["fingers"]["index"]["tam"]["change"] == pytest.approx(10.0, abs=0.1)
    assert compare(now, None) is None
    unknown = compare(session_report(after), session_report(before))
    assert unknown is not None
    assert unknown["fingers"]["index"]["joints"]["mcp"]["arc"]["beyond_uncertainty"] is None


def test_a_finger_never_estimated_has_no_values() -> None:
    data = session()
    angles = data.poses.angles.copy()
    angles[:, 3] = np.nan
    report = session_report(with_angles(data, angles))
    pinky = report["fingers"]["pinky"]
    assert pinky["n_estimated"] == 0 and pinky["joints"]["mcp"]["arc"] is None
    assert pinky["tam"]["value"] is None and pinky["tam"]["grade"] is None
    assert pinky["joints"]["mcp"]["statement"] == "not estimated"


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
    assert progress["sessions"][0]["duration_s"] == pytest.approx(12.0)
    mcp = progress["fingers"]["index"]["joints"]["mcp"]
    assert mcp["arc"] == pytest.approx([50.0, 70.0, 85.0], abs=0.1)
    assert mcp["arc_change"] == pytest.approx([0.0, 20.0, 35.0], abs=0.1)
    assert mcp["arc_change_since_last"][0] is None
    assert mcp["arc_change_since_last"][1:] == pytest.approx([20.0, 15.0], abs=0.1)
    assert mcp["arc_sd"] == [None, None, None]
    tam = progress["fingers"]["index"]["tam"]
    assert tam["change"] == pytest.approx([0.0, 20.0, 30.0], abs=0.1)  # hyperextension: no gain


def test_progress_refuses_mixed_patients() -> None:
    one = session_report(session())
    other = dict(one, patient_id="someone-else")
    with pytest.raises(InputError, match="patient_id"):
        progress_report([one, other])
    with pytest.raises(InputError, match="no session reports"):
        progress_report([])
