"""A session's timeline, defined once for the exports and the report: its gaps (stretches
without poses), the frame grid the exports lay the poses on, and the stretches the range of
motion leaves out.

A recording's frames come at a fixed device rate; the poses of an estimate are stored at the
frames' times (`t`, s since the first frame) with the frame's index in the recording (`seq`).
A **gap** is a stretch of the session without an estimated pose, of one of three kinds:

- `lost`: the recording has no frames there (the link dropped, the device lost frames): seen
  as a jump in `t` between consecutive poses of more than one and a half frame intervals
  (rounded to whole frames);
- `skipped`: the recording has the frames, the estimate has no pose for them (the live
  estimate fell behind and skipped the oldest frames, or stopped before the last ones): seen
  as missing `seq` values (before the first pose, between poses, after the last one);
- `failed`: the estimate has the frames, with status `failed` (no angles).

Where one stretch between two poses holds both, it is `lost` when more frames are missing from
the time grid than `seq` says were skipped, else `skipped`. Disturbed and misfit frames are not
gaps (they have angles, flagged by their status); `status_runs(tl.times, tl.row_status,
("disturbed", "misfit"), "disturbed")` of a `timeline` gives their stretches the same way.

Every interval is half-open, [t_start, t_end): t_start is the first missing frame's time,
t_end the next pose's time (for a stretch at the end: the last missing frame's time plus one
frame interval), so `t_end - t_start` is the missing time and `frames` the number of frames
missing. The exports lay the poses on a grid at the frame rate (`slots`), with one empty slot
per missing frame, so a file of `n_slots` frames lasts as long as the session.

The report (`left_out`) leaves out the gaps (`missing`: lost and skipped frames) and the runs
of frames not judged (status failed, misfit or disturbed: estimator.solver.result.UNJUDGED),
counts them in seconds and lists them with their times ("12.4 s left out: magnetic
disturbance at 03:12–03:24").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimator.solver.result import STATUS_NAMES, UNJUDGED

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
GAP_KINDS = ("lost", "skipped", "failed")
#: A timeline row's status: a pose's (STATUS_NAMES, codes 0–4), or a missing frame's kind
#: (lost 5, skipped 6); the exports that hold numbers only (C3D) use the index as a code.
ROW_STATUSES = (*STATUS_NAMES, "lost", "skipped")
#: the status names range of motion leaves out
UNJUDGED_NAMES = frozenset(STATUS_NAMES[s] for s in UNJUDGED)
#: stretches of one kind closer than this (s) are listed as one
MERGE_S = 1.0
#: what each kind of stretch means, in a clinician's words
KIND_TEXT = {"disturbed": "magnetic disturbance", "misfit": "the calibration did not fit",
             "failed": "no estimate", "missing": "no frames (link lost or frames skipped)"}

def frame_step(t: ArrayLike) -> float:
    """The median frame interval (s) of (F,) increasing times; 0 with fewer than two frames."""
    times = np.asarray(t, dtype=float)
    return float(np.median(np.diff(times))) if times.shape[0] >= 2 else 0.0


def frame_interval(t: ArrayLike, seq: ArrayLike) -> float:
    """The recording's frame interval (s) from poses at times t (F,) of frames seq (F,): the
    median of Δt / Δseq, so that poses of every other frame (a live estimate skipping) still
    give the frames' interval; 0 with fewer than two poses."""
    times, seqs = np.asarray(t, dtype=float), np.asarray(seq, dtype=float)
    if times.shape[0] < 2:
        return 0.0
    return float(np.median(np.diff(times) / np.maximum(np.diff(seqs), 1.0)))


class Gap(NamedTuple):
    """A stretch without poses: [t_start, t_end) in s on the session's clock, its kind
    (GAP_KINDS) and the number of frames missing."""

    t_start: float
    t_end: float
    kind: str
    frames: int


class Timeline(NamedTuple):
    """The poses laid on the frame-rate grid: slots (F,) the grid row of each pose, times
    (S,) s of every row (a pose's own time, spread evenly across a gap), dt the frame
    interval (s), row_status (S,) ROW_STATUSES names, gaps the stretches without poses."""

    slots: IntArray
    times: FloatArray
    dt: float
    row_status: list[str]
    gaps: list[Gap]

    @property
    def n_slots(self) -> int:
        return int(self.times.shape[0])

    def spread(self, values: ArrayLike, fill: float = np.nan) -> FloatArray:
        """Per-pose values (F, ...) as per-row values (S, ...), `fill` in the gaps' rows."""
        array = np.asarray(values, dtype=float)
        out = np.full((self.n_slots, *array.shape[1:]), fill)
        out[self.slots] = array
        return out


def runs(mask: ArrayLike) -> list[tuple[int, int]]:
    """The runs of True in a (F,) mask as (first, last + 1) index pairs."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def status_runs(t: ArrayLike, status: Sequence[str], names: Sequence[str], kind: str,
                dt: float | None = None) -> list[Gap]:
    """The stretches of frames whose status is one of `names` (e.g. `("disturbed",
    "misfit")`), as intervals of the given kind: [the first frame's time, the next frame's
    time) (the last frame's time + dt at the end)."""
    times = np.asarray(t, dtype=float)
    dt = frame_step(times) if dt is None else dt
    flagged = np.isin(np.asarray(list(status), dtype=object), list(names))
    out = []
    for a, b in runs(flagged):
        end = float(times[b]) if b < times.shape[0] else float(times[b - 1]) + dt
        out.append(Gap(float(times[a]), end, kind, b - a))
    return out


def timeline(t: ArrayLike, seq: ArrayLike, status: Sequence[str], *, dt: float | None = None,
             recorded: int | None = None) -> Timeline:
    """The grid and gaps of poses at times t (F,) s, recording indices seq (F,) and statuses
    (F,) STATUS_NAMES; dt the frame interval (default `frame_interval(t, seq)`); recorded the
    number of frames the recording holds (default: no frames after the last pose)."""
    times = np.asarray(t, dtype=float)
    seqs = np.asarray(seq, dtype=np.int64)
    n = times.shape[0]
    if seqs.shape != (n,) or len(status) != n:
        raise ValueError(f"t, seq and status must have one entry per pose ({n})")
    if n == 0:
        return Timeline(np.zeros(0, np.int64), np.zeros(0), dt or 0.0, [], [])
    dt = frame_interval(times, seqs) if dt is None else dt
    if dt <= 0:  # one pose: a grid of its own
        dt = 0.0
    by_time = (np.rint(np.diff(times) / dt).astype(np.int64) if dt > 0
               else np.ones(n - 1, np.int64))
    by_seq = np.diff(seqs)
    steps = np.maximum(np.maximum(by_time, by_seq), 1)
    lead = int(max(seqs[0], 0))
    trail = 0 if recorded is None else int(max(recorded - 1 - seqs[-1], 0))
    slots = lead + np.concatenate([[0], np.cumsum(steps)])
    n_slots = int(slots[-1]) + 1 + trail
    rows = np.arange(n_slots, dtype=float)
    row_times = np.interp(rows, slots.astype(float), times)
    row_times[:lead] = times[0] - (lead - rows[:lead]) * dt
    row_times[slots[-1] + 1:] = times[-1] + (rows[slots[-1] + 1:] - slots[-1]) * dt
    row_status = ["skipped"] * n_slots
    gaps: list[Gap] = []
    if lead:
        gaps.append(Gap(float(row_times[0]), float(times[0]), "skipped", lead))
    for i in np.flatnonzero(steps > 1):
        missing = int(steps[i] - 1)
        kind = "lost" if by_time[i] > by_seq[i] else "skipped"
        first = int(slots[i]) + 1
        row_status[first:first + missing] = [kind] * missing
        gaps.append(Gap(float(row_times[first]), float(times[i + 1]), kind, missing))
    if trail:
        gaps.append(Gap(float(row_times[slots[-1] + 1]), float(row_times[-1] + dt), "skipped",
                        trail))
    for i, s in zip(slots, status, strict=True):
        row_status[int(i)] = str(s)
    failed = status_runs(row_times, row_status, ("failed",), "failed", dt)
    gaps = sorted(gaps + failed, key=lambda g: (g.t_start, g.kind))
    return Timeline(slots.astype(np.int64), row_times, dt, row_status, gaps)


def gaps(t: ArrayLike, seq: ArrayLike, status: Sequence[str], *, dt: float | None = None,
         recorded: int | None = None) -> list[Gap]:
    """The stretches without poses (module docstring), in time order; arguments as
    `timeline`."""
    return timeline(t, seq, status, dt=dt, recorded=recorded).gaps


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


def left_out(t: FloatArray, seq: NDArray[np.int64] | None, status: Sequence[str]
             ) -> list[Interval]:
    """The stretches of a session range of motion leaves out, in time order.

    t (F,) s, increasing; seq (F,) the frames' numbers in the session (consecutive when none is
    missing), or None to find gaps in t alone; status (F,) STATUS_NAMES. A run of consecutive
    frames with the same unjudged status is one interval from its first frame's time to one
    frame interval after its last; missing frames between two stored frames i, i+1 are an
    interval from t[i] + dt to t[i+1] (dt the median frame interval), counting the frames that
    seq says are missing, else those the clock says (the `lost` and `skipped` gaps of
    `timeline`, which the exports use too).
    """
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    if n == 0:
        return []
    numbers = np.arange(n) if seq is None else np.asarray(seq, np.int64) - int(seq[0])
    line = timeline(t, numbers, status)  # gaps between the frames given, none before
    dt = line.dt
    gap = np.diff(line.slots) > 1  # (F − 1,) frames missing between stored frames j, j + 1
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
    for g in line.gaps:  # lost and skipped frames: the timeline's gaps (module docstring)
        if g.kind != "failed":
            out.append(Interval("missing", g.t_start, g.t_end, g.frames, g.t_end - g.t_start))
    return sorted(out, key=lambda iv: (iv.start, iv.kind))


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


__all__ = ["GAP_KINDS", "KIND_TEXT", "ROW_STATUSES", "UNJUDGED_NAMES", "Gap", "Interval",
           "Timeline", "clock", "describe", "frame_interval", "frame_step", "gaps", "left_out",
           "merged", "runs", "status_runs", "timeline"]
