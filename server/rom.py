"""Held extremes of joint angles, with their uncertainty: the numbers a range-of-motion report
gives, as a goniometer reading would (the angle a patient reaches and holds, not one frame).

**Held level.** Each angle is put on a regular grid of the session's frame interval (missing
frames and left-out frames are NaN there) and filtered by a centred moving median of `HOLD_S`
(0.5 s, an odd number of frames ≥ 3). A window gives a value when at least half its frames are
judged. The session's max (min) is the max (min) over time of that median: the level the angle
stayed at or beyond for at least half of some 0.5 s stretch. Why a median of 0.5 s, not the
moving minimum of a 0.5 s window (the level held *without a break* for 0.5 s): the moving
minimum of noisy frames sits about two per-frame noise sds inside the level held, and on a
peak passed without a pause (the simulated glove's raised-cosine fist, 80° over 4.5 s) it reads
2.4° short where the median reads 0.6° short; the median cuts white noise by about 4 at 50 Hz,
so noise around 0° no longer becomes hyperextension, and one- or two-frame glitches never set a
range (docs/notes/2026-12-24-report.md has the measurements).

**Uncertainty.** An extreme's standard uncertainty is the median of the stored per-angle sd
(StoredPoses.sd, degrees) over the judged frames of the window that gave it: the estimator's
uncertainty at that pose, calibration included. It is not divided by the window's length,
because most of it (the calibration's) is the same in every frame of the window. NaN when
the estimate judged no sd (the report says "uncertainty unknown").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from server.timeline import frame_step

FloatArray = NDArray[np.float64]

HOLD_S = 0.5


@dataclass(frozen=True)
class Extremes:
    """Per column (the trailing shape of the angles given): the held min and max (degrees, NaN
    when no window had enough judged frames), their standard uncertainty (degrees, NaN when
    unknown) and the time (s) of the window centre that gave each."""

    min: FloatArray
    max: FloatArray
    min_sd: FloatArray
    max_sd: FloatArray
    min_t: FloatArray
    max_t: FloatArray


def hold_frames(t: FloatArray, hold_s: float = HOLD_S) -> int:
    """The median's window in frames: odd, ≥ 3, about hold_s at the median frame rate."""
    dt = frame_step(t)
    if dt <= 0:
        return 3
    frames = round(hold_s / dt)
    return max(3, frames + (1 - frames % 2))


def grid_slots(t: FloatArray, width: int) -> NDArray[np.int64]:
    """(F,) each frame's slot on a regular grid of the median frame interval; a gap longer
    than a window is shortened to one window plus one slot (no window spans it either way), so
    a long pause costs no memory."""
    dt = frame_step(t)
    if t.shape[0] < 2 or dt <= 0:
        return np.arange(t.shape[0], dtype=np.int64)
    steps = np.clip(np.rint(np.diff(t) / dt).astype(np.int64), 1, width + 1)
    return np.concatenate([[0], np.cumsum(steps)]).astype(np.int64)


def _window_median(windows: FloatArray, half: int) -> FloatArray:
    """(G, W) windows → (G,) median of the finite values; NaN where fewer than half + 1."""
    finite = np.isfinite(windows)
    count = finite.sum(axis=1)
    out = np.full(windows.shape[0], np.nan)
    whole = count == windows.shape[1]
    if np.any(whole):
        out[whole] = np.median(windows[whole], axis=1)
    partial = (count >= half + 1) & ~whole
    if np.any(partial):
        out[partial] = np.nanmedian(windows[partial], axis=1)
    return out


def _middle_of_run(level: FloatArray, first: int) -> int:
    """The middle of the run of equal values that starts at `first` (a held plateau gives the
    same median in many windows: its time is the plateau's middle)."""
    same = level[first:] == level[first]
    last = first + (int(np.argmin(same)) - 1 if not np.all(same) else same.size - 1)
    return (first + last) // 2


def held_extremes(t: FloatArray, angles: FloatArray, sd: FloatArray | None,
                  hold_s: float = HOLD_S) -> Extremes:
    """The held min and max of each angle column, their uncertainty and times.

    t (F,) s increasing; angles (F, ...) degrees, NaN where left out (not judged or not
    estimated); sd None or the same shape as angles (degrees, NaN where unknown). Returns
    Extremes of shape angles.shape[1:].
    """
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    shape = angles.shape[1:]
    flat = np.asarray(angles, dtype=float).reshape(n, -1)
    sds = (np.full(flat.shape, np.nan) if sd is None
           else np.asarray(sd, dtype=float).reshape(n, -1))
    cols = flat.shape[1]
    res = {key: np.full(cols, np.nan) for key in ("min", "max", "min_sd", "max_sd", "min_t",
                                                  "max_t")}
    if n:
        width = hold_frames(t, hold_s)
        half = width // 2
        slot = grid_slots(t, width)
        size = int(slot[-1]) + 1
        for c in range(cols):  # one column at a time keeps memory at (grid, width)
            grid = np.full(size + 2 * half, np.nan)
            grid[slot + half] = flat[:, c]
            level = _window_median(sliding_window_view(grid, width), half)
            if not np.any(np.isfinite(level)):
                continue
            sd_grid = np.full(size + 2 * half, np.nan)
            sd_grid[slot + half] = np.where(np.isfinite(flat[:, c]), sds[:, c], np.nan)
            for key, first in (("min", int(np.nanargmin(level))),
                               ("max", int(np.nanargmax(level)))):
                g = _middle_of_run(level, first)
                res[key][c] = level[g]
                near = sd_grid[g:g + width]
                res[f"{key}_sd"][c] = (float(np.median(near[np.isfinite(near)]))
                                       if np.any(np.isfinite(near)) else np.nan)
                res[f"{key}_t"][c] = float(np.interp(g, slot, t))
    return Extremes(**{k: v.reshape(shape) for k, v in res.items()})
