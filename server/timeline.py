"""A session's timeline: where its poses are missing, defined once for every export and report.

A recording's frames come at a fixed device rate; the poses of an estimate are stored at the
frames' times (`t`, s since the first frame) with the frame's index in the recording (`seq`).
A **gap** is a stretch of the session without an estimated pose, of one of three kinds:

- `lost`: the recording has no frames there (the link dropped, the device lost frames): seen
  as a jump in `t` between consecutive poses of more than half a frame interval beyond one;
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
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimator.solver.result import STATUS_NAMES

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
GAP_KINDS = ("lost", "skipped", "failed")
#: A timeline row's status: a pose's (STATUS_NAMES, codes 0–4), or a missing frame's kind
#: (lost 5, skipped 6); the exports that hold numbers only (C3D) use the index as a code.
ROW_STATUSES = (*STATUS_NAMES, "lost", "skipped")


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


def frame_interval(t: ArrayLike) -> float:
    """The median interval (s) of increasing times (F,), F ≥ 2; 0 for fewer frames."""
    times = np.asarray(t, dtype=float)
    return float(np.median(np.diff(times))) if times.shape[0] >= 2 else 0.0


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
    dt = frame_interval(times) if dt is None else dt
    flagged = np.isin(np.asarray(list(status), dtype=object), list(names))
    out = []
    for a, b in runs(flagged):
        end = float(times[b]) if b < times.shape[0] else float(times[b - 1]) + dt
        out.append(Gap(float(times[a]), end, kind, b - a))
    return out


def timeline(t: ArrayLike, seq: ArrayLike, status: Sequence[str], *, dt: float | None = None,
             recorded: int | None = None) -> Timeline:
    """The grid and gaps of poses at times t (F,) s, recording indices seq (F,) and statuses
    (F,) STATUS_NAMES; dt the frame interval (default the median of t's steps); recorded the
    number of frames the recording holds (default: no frames after the last pose)."""
    times = np.asarray(t, dtype=float)
    seqs = np.asarray(seq, dtype=np.int64)
    n = times.shape[0]
    if seqs.shape != (n,) or len(status) != n:
        raise ValueError(f"t, seq and status must have one entry per pose ({n})")
    if n == 0:
        return Timeline(np.zeros(0, np.int64), np.zeros(0), dt or 0.0, [], [])
    dt = frame_interval(times) if dt is None else dt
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


__all__ = ["GAP_KINDS", "ROW_STATUSES", "Gap", "Timeline", "frame_interval", "gaps", "runs",
           "status_runs", "timeline"]
