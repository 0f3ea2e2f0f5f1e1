"""A session's timeline: the stretches the range of motion leaves out, and why.

A stretch is left out when its frames were not judged (status failed, misfit or disturbed:
estimator.solver.result.UNJUDGED) or when there are no frames at all (a gap in the session's
frame numbers `seq`, or in its clock `t` longer than one and a half frame intervals: a lost
link, or frames an estimate skipped). The report counts them in seconds and lists them with
their times ("12.4 s left out: magnetic disturbance at 03:12–03:24").

One function, `left_out`, is the place for this (issue 33, parts 3 and 4 share it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimator.solver.result import STATUS_NAMES, UNJUDGED

FloatArray = NDArray[np.float64]

#: the status names range of motion leaves out
UNJUDGED_NAMES = frozenset(STATUS_NAMES[s] for s in UNJUDGED)
#: a step in t longer than this many median frame intervals is a gap
GAP_FACTOR = 1.5
#: stretches of one kind closer than this (s) are listed as one
MERGE_S = 1.0
#: what each kind of stretch means, in a clinician's words
KIND_TEXT = {"disturbed": "magnetic disturbance", "misfit": "the calibration did not fit",
             "failed": "no estimate", "missing": "no frames (link lost or frames skipped)"}


@dataclass(frozen=True)
class Interval:
    """One left-out stretch: kind (a KIND_TEXT key), start and end (s on the session's clock,
    end exclusive: the time the next judged frame would start), frames (how many frames it
    lacks or left out), seconds (how long is left out in it: end − start, less once nearby
    stretches are merged)."""

    kind: str
    start: float
    end: float
    frames: int
    seconds: float


def frame_step(t: FloatArray) -> float:
    """The median frame interval (s) of (F,) times; 0 with fewer than two frames."""
    return float(np.median(np.diff(t))) if t.shape[0] >= 2 else 0.0


def left_out(t: FloatArray, seq: NDArray[np.int64] | None, status: Sequence[str]
             ) -> list[Interval]:
    """The stretches of a session range of motion leaves out, in time order.

    t (F,) s, increasing; seq (F,) the frames' numbers in the session (consecutive when none is
    missing), or None to find gaps in t alone; status (F,) STATUS_NAMES. A run of consecutive
    frames with the same unjudged status is one interval from its first frame's time to one
    frame interval after its last; missing frames between two stored frames i, i+1 are an
    interval from t[i] + dt to t[i+1] (dt the median frame interval), counting the frames that
    seq says are missing, else those the clock says.
    """
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    if n == 0:
        return []
    dt = frame_step(t)
    gap = _gaps(t, seq, dt)
    out: list[Interval] = []
    names = [str(s) for s in status]
    i = 0
    while i < n:  # runs of one unjudged status, not across a gap
        kind = names[i]
        if kind not in UNJUDGED_NAMES:
            i += 1
            continue
        j = i
        while j + 1 < n and names[j + 1] == kind and not gap[j]:
            j += 1
        out.append(Interval(kind, float(t[i]), float(t[j] + dt), j - i + 1, (j - i + 1) * dt))
        i = j + 1
    for j in (int(g) for g in np.flatnonzero(gap)):
        by_seq = 0 if seq is None else int(seq[j + 1] - seq[j] - 1)
        by_clock = max(1, round(float(t[j + 1] - t[j]) / dt) - 1) if dt > 0 else 1
        start, end = float(t[j] + dt), float(max(t[j + 1], t[j] + dt))
        out.append(Interval("missing", start, end, by_seq if by_seq > 0 else by_clock,
                            end - start))
    return sorted(out, key=lambda iv: (iv.start, iv.kind))


def _gaps(t: FloatArray, seq: NDArray[np.int64] | None, dt: float) -> NDArray[np.bool_]:
    """(F − 1,) whether frames are missing between stored frames j and j + 1."""
    gap = np.diff(t) > GAP_FACTOR * dt if dt > 0 else np.zeros(t.shape[0] - 1, dtype=bool)
    if seq is not None:
        gap |= np.diff(np.asarray(seq, dtype=np.int64)) > 1
    return gap


def merged(intervals: Sequence[Interval], within_s: float = MERGE_S) -> list[Interval]:
    """Stretches of one kind less than `within_s` apart joined into one (for a readable list:
    a disturbance that flickers is one stretch); frames and seconds add up."""
    out: list[Interval] = []
    for iv in sorted(intervals, key=lambda iv: (iv.kind, iv.start)):
        last = out[-1] if out else None
        if last is not None and last.kind == iv.kind and iv.start - last.end < within_s:
            out[-1] = Interval(iv.kind, last.start, max(last.end, iv.end),
                               last.frames + iv.frames, last.seconds + iv.seconds)
        else:
            out.append(iv)
    return sorted(out, key=lambda iv: (iv.start, iv.kind))


def clock(seconds: float) -> str:
    """mm:ss of a time from the session's start (whole seconds, rounded down)."""
    whole = max(0, int(np.floor(seconds)))
    return f"{whole // 60:02d}:{whole % 60:02d}"


def describe(intervals: Sequence[Interval]) -> str:
    """'12.4 s left out: magnetic disturbance at 03:12–03:24, no frames … at 05:01–05:04', or
    'nothing left out'."""
    if not intervals:
        return "nothing left out"
    total = sum(iv.seconds for iv in intervals)
    parts = [f"{KIND_TEXT.get(iv.kind, iv.kind)} at {clock(iv.start)}–{clock(iv.end)}"
             for iv in intervals]
    return f"{total:.1f} s left out: " + ", ".join(parts)
