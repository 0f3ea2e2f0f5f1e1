"""server.timeline: the gaps of a session's poses (lost, skipped, failed) and the frame grid the
exports lay them on, against timelines built by hand."""

from __future__ import annotations

import numpy as np
import pytest

from server.timeline import Gap, gaps, left_out, status_runs, timeline

DT = 0.01


def frames(n: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
    return np.arange(n) * DT, np.arange(n), ["converged"] * n


def test_no_gap_in_an_unbroken_recording() -> None:
    t, seq, status = frames(50)
    line = timeline(t, seq, status)
    assert line.gaps == [] and line.n_slots == 50 and line.dt == pytest.approx(DT)
    assert np.array_equal(line.slots, np.arange(50))


def test_a_link_drop_is_a_lost_gap_of_the_missing_frames() -> None:
    t, seq, status = frames(100)
    t[60:] += 0.3  # 30 frames never arrived; the recording's seq does not see them
    line = timeline(t, seq, status)
    (gap,) = line.gaps
    assert gap.kind == "lost" and gap.frames == 30
    assert gap.t_start == pytest.approx(0.60) and gap.t_end == pytest.approx(0.90)
    assert line.n_slots == 130  # lasts as long as the session: (130 - 1) × dt = t[-1]
    assert line.times[-1] == pytest.approx(t[-1])
    assert line.row_status[60:90] == ["lost"] * 30 and line.row_status[90] == "converged"
    assert line.slots[60] == 90


def test_frames_the_live_estimate_skipped_are_a_skipped_gap() -> None:
    t, seq, status = frames(100)
    keep = np.r_[0:40, 45:100]  # the live estimate fell behind and skipped five frames
    (gap,) = gaps(t[keep], seq[keep], [status[i] for i in keep])
    assert gap == Gap(pytest.approx(0.40), pytest.approx(0.45), "skipped", 5)  # type: ignore[arg-type]


def test_frames_left_after_the_last_pose_and_before_the_first() -> None:
    t, seq, status = frames(100)
    line = timeline(t[3:90], seq[3:90], status[3:90], recorded=100)
    first, last = line.gaps
    assert (first.kind, first.frames, last.kind, last.frames) == ("skipped", 3, "skipped", 10)
    assert first.t_start == pytest.approx(0.0) and last.t_end == pytest.approx(1.0)
    assert line.n_slots == 100


def test_a_live_estimate_of_every_other_frame_keeps_the_frame_rate() -> None:
    t, seq, status = frames(100)
    line = timeline(t[::2], seq[::2], status[::2])  # the live estimate posed every other frame
    assert line.dt == pytest.approx(DT) and line.n_slots == 99
    assert len(line.gaps) == 49 and {(g.kind, g.frames) for g in line.gaps} == {("skipped", 1)}


def test_failed_runs_are_gaps_and_disturbed_runs_are_not() -> None:
    t, seq, status = frames(100)
    status[10:15] = ["failed"] * 5
    status[99] = "failed"
    status[50:70] = ["disturbed"] * 20
    line = timeline(t, seq, status)
    assert [(g.kind, g.frames) for g in line.gaps] == [("failed", 5), ("failed", 1)]
    assert line.gaps[0].t_end == pytest.approx(0.15)
    assert line.gaps[1].t_end == pytest.approx(1.0)  # the last frame + one interval
    (flagged,) = status_runs(line.times, line.row_status, ("disturbed", "misfit"), "disturbed")
    assert flagged.frames == 20 and flagged.t_end - flagged.t_start == pytest.approx(0.2)


def test_a_stretch_with_more_frames_missing_than_skipped_is_lost() -> None:
    t, seq, status = frames(100)
    keep = np.r_[0:40, 45:100]
    t[45:] += 0.2  # five frames skipped, and twenty more never arrived
    (gap,) = gaps(t[keep], seq[keep], [status[i] for i in keep])
    assert gap.kind == "lost" and gap.frames == 25


def test_spread_fills_the_gap_rows() -> None:
    t, seq, status = frames(10)
    t[5:] += 0.02
    line = timeline(t, seq, status)
    out = line.spread(np.arange(10.0))
    assert np.array_equal(out[:5], np.arange(5.0)) and np.all(np.isnan(out[5:7]))
    assert np.array_equal(out[7:], np.arange(5.0, 10.0))


def test_mismatched_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="one entry per pose"):
        timeline(np.zeros(3), np.arange(2), ["converged"] * 3)
    assert timeline(np.zeros(0), np.zeros(0), []).gaps == []


def test_the_report_leaves_out_the_same_gaps_the_exports_have() -> None:
    t, seq, status = frames(200)
    t[120:] += 0.5  # a link drop of 50 frames
    keep = np.r_[0:40, 44:200]  # and four frames the live estimate skipped
    status[150:160] = ["disturbed"] * 10
    kept = [status[i] for i in keep]
    exported = [g for g in gaps(t[keep], seq[keep], kept) if g.kind != "failed"]
    missing = [iv for iv in left_out(t[keep], seq[keep], kept) if iv.kind == "missing"]
    assert [(g.t_start, g.t_end, g.frames) for g in exported] == [
        (iv.start, iv.end, iv.frames) for iv in missing]
    assert [(g.kind, g.frames) for g in exported] == [("skipped", 4), ("lost", 50)]
    # a phase's frames: gaps between them only, none before its first frame
    assert [iv.kind for iv in left_out(t[keep][100:], seq[keep][100:], kept[100:])] == [
        "missing", "disturbed"]
