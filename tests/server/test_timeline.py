"""The stretches a report leaves out: unjudged runs and missing frames, on hand-made clocks."""

from __future__ import annotations

import numpy as np
import pytest

from server.timeline import Interval, clock, describe, left_out, merged

DT = 0.02


def times(n: int) -> np.ndarray:
    return np.arange(n, dtype=float) * DT


def test_runs_of_unjudged_frames_and_gaps() -> None:
    t = times(100)
    status = ["converged"] * 100
    status[10:20] = ["disturbed"] * 10
    status[20:25] = ["misfit"] * 5
    status[50] = "failed"
    status[60] = "bounded"  # judged: an angle on its bound is still a measurement
    found = left_out(t, np.arange(100), status)
    assert [(iv.kind, iv.frames) for iv in found] == [("disturbed", 10), ("misfit", 5),
                                                      ("failed", 1)]
    assert found[0].start == pytest.approx(0.2) and found[0].end == pytest.approx(0.4)
    assert found[0].seconds == pytest.approx(0.2)


def test_missing_frames_by_seq_and_by_clock() -> None:
    seq = np.concatenate([np.arange(0, 50), np.arange(60, 100)])  # 10 frames never stored
    t = seq.astype(float) * DT
    found = left_out(t, seq, ["converged"] * seq.size)
    assert [(iv.kind, iv.frames) for iv in found] == [("missing", 10)]
    assert found[0].start == pytest.approx(1.0) and found[0].seconds == pytest.approx(0.2)
    by_clock = left_out(t, None, ["converged"] * seq.size)  # the same gap from t alone
    assert [(iv.kind, iv.frames) for iv in by_clock] == [("missing", 10)]
    # a skipped seq with a steady clock (the live estimate skipped, t of the stored frames)
    assert left_out(times(5), np.array([0, 1, 3, 4, 5]), ["converged"] * 5)[0].frames == 1


def test_a_run_does_not_span_a_gap() -> None:
    seq = np.concatenate([np.arange(0, 10), np.arange(20, 30)])
    found = left_out(seq.astype(float) * DT, seq, ["disturbed"] * 20)
    assert [iv.kind for iv in found] == ["disturbed", "missing", "disturbed"]
    assert sum(iv.seconds for iv in found) == pytest.approx(30 * DT)


def test_listing_merges_a_flickering_disturbance() -> None:
    ivs = [Interval("disturbed", 10.0, 10.5, 25, 0.5), Interval("disturbed", 10.9, 11.3, 20, 0.4),
           Interval("missing", 11.0, 12.0, 50, 1.0), Interval("disturbed", 13.0, 13.2, 10, 0.2)]
    out = merged(ivs)
    assert [(iv.kind, iv.start, iv.end, iv.frames) for iv in out] == [
        ("disturbed", 10.0, 11.3, 45), ("missing", 11.0, 12.0, 50), ("disturbed", 13.0, 13.2, 10)]
    assert out[0].seconds == pytest.approx(0.9)
    assert describe(out[:1]) == "0.9 s left out: magnetic disturbance at 00:10–00:11"
    assert describe([]) == "nothing left out"


def test_clock() -> None:
    assert clock(192.4) == "03:12" and clock(0.0) == "00:00" and clock(3725.0) == "62:05"
