"""The tendon-glide recording (docs/formats.md): where its held poses are, and which pose each is.

The exercise holds straight → hook fist → straight → full fist → straight → tabletop →
straight, twice. A hold is a stretch of at least HOLD_MIN_S where every sensor's readings stay
within noise; the holds alternate straight and bent, the bent ones in the protocol's order.
The poses are nominal: a real hand reaches each within about ±20°, so the fit uses them only
as loose priors (fit.py), and only the curled ones: the gesture's rest shows the open hand.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimator.calibration.iron import IronCalibration
from estimator.calibration.selfcal import Priors
from estimator.errors import InputError
from estimator.frontend import measurements
from estimator.io.recording import Recording
from estimator.model import Geometry
from estimator.rig import Rig

FloatArray = NDArray[np.float64]
#: nominal (θ_MCP, θ_PIP) in degrees of the held poses
POSES_DEG = {"straight": (0.0, 0.0), "hook fist": (0.0, 90.0), "full fist": (85.0, 100.0),
             "tabletop": (90.0, 0.0)}
ORDER = ("hook fist", "full fist", "tabletop")
HOLD_MIN_S = 0.8
WINDOW_S = 0.4  # readings within ±WINDOW_S/2 of a held frame stay within noise
TRIM_S = 0.15  # the ends of a hold are still settling
#: frames of each held bent pose in the fit, and the nominal poses' prior σ (degrees)
FRAMES_PER_HOLD = 12
GLIDE_SD_DEG = 20.0


@dataclass(frozen=True)
class Hold:
    """Frames [start, end) holding the pose `name` (a key of POSES_DEG)."""

    start: int
    end: int
    name: str


def segment_glide(t: FloatArray, y: FloatArray, usable: NDArray[np.bool_], noise_ut: float,
                  source: str) -> list[Hold]:
    """The held poses of a glide recording: t (F,) s, y (F, N, 3) µT iron-corrected readings,
    usable (F, N, 3). InputError (naming `source`) when the holds do not match the exercise."""
    ok = np.where(usable, y, np.nan)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    half = max(1, round(WINDOW_S / 2 / dt))
    spread = np.full(t.size, np.inf)  # the largest sd of a reading over the window centred there
    if t.size > 2 * half:
        windows = np.lib.stride_tricks.sliding_window_view(ok, 2 * half + 1, axis=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            spread[half:t.size - half] = np.nanmax(np.nanstd(windows, axis=-1), axis=(1, 2))
    # a window where no reading is usable (every sensor clipped: a fist close over a single
    # row of sensors) is not moving as far as anyone can tell, and it is no straight hand
    blind = np.isnan(spread)
    still = (spread < max(3.0 * noise_ut, 1.0)) | blind
    runs: list[tuple[int, int]] = []
    f = 0
    while f < t.size:
        if still[f]:
            g = f
            while g < t.size and still[g]:
                g += 1
            if t[g - 1] - t[f] >= HOLD_MIN_S:
                trim = round(TRIM_S / dt)
                runs.append((f + trim, g - trim))
            f = g
        else:
            f += 1
    if len(runs) < 2:
        raise InputError(source, f"found {len(runs)} held pose(s): the tendon glide holds each "
                         "pose about 2 s (straight, hook fist, straight, full fist, straight, "
                         "tabletop, straight, twice)")
    with warnings.catch_warnings():  # a sensor saturated through a whole hold stays NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        means = np.array([np.nanmean(ok[a:b], axis=0) for a, b in runs])  # (H, N, 3)
    far = np.nanmax(np.linalg.norm(np.nan_to_num(means - means[0]), axis=-1), axis=1)  # µT
    far[np.all(np.isnan(means), axis=(1, 2))] = np.inf  # every reading clipped: bent
    # The exercise is its first 2·len(ORDER)·cycles + 1 holds; whatever the hand holds after
    # its last straight (the wearer relaxing before Finish is pressed, or starting over, as
    # the simulated glove does once its take has played) is no part of it. Two cycles if
    # they are there and alternate, else one.
    for cycles in (2, 1):
        n = 2 * len(ORDER) * cycles + 1
        if len(runs) >= n and all(far[i] < min(far[i - 1], far[i + 1])
                                  for i in range(2, n - 1, 2)):
            return [Hold(a, b, "straight" if i % 2 == 0 else ORDER[(i // 2) % len(ORDER)])
                    for i, (a, b) in enumerate(runs[:n])]
    raise InputError(source, f"found {len(runs)} held poses that do not alternate straight "
                     "and bent as the tendon glide does (straight, hook fist, straight, full "
                     "fist, straight, tabletop, straight; once or twice)")


@dataclass(frozen=True)
class GlideFrames:
    """The held frames the fit uses: readings (F, N, 3) µT and usable (F, N, 3) of the fit's
    sensors, nominal states (F, K, 3) rad (the priors' centres and the starting point), prior
    widths (F, K, 3) rad, and a summary for fit.json."""

    readings: FloatArray
    usable: NDArray[np.bool_]
    states: FloatArray
    widths: FloatArray
    summary: dict[str, object]


def glide_frames(rig: Rig, rec: Recording, geom_all: Geometry, alive: NDArray[np.intp],
                 iron: IronCalibration | None, noise_ut: float, priors: Priors) -> GlideFrames:
    """Up to FRAMES_PER_HOLD frames of every held bent pose, with their nominal states."""
    meas = measurements(rig, rec, geom_all, iron)
    y, usable = meas.y[:, alive], meas.usable[:, alive]
    holds = segment_glide(rec.t, y, usable, noise_ut, rec.source)
    k = geom_all.n_fingers
    picked, states, widths = [], [], []
    sd = np.array([np.radians(GLIDE_SD_DEG), np.radians(GLIDE_SD_DEG), priors.abd_rad])
    for hold in holds:
        if hold.name == "straight":
            continue  # the gesture's rest already shows the open hand
        seen = hold.start + np.flatnonzero(usable[hold.start:hold.end].any(axis=(1, 2)))
        if seen.size == 0:
            continue  # every sensor clipped throughout: nothing for the fit
        n = min(FRAMES_PER_HOLD, seen.size)
        frames = seen[np.unique(np.linspace(0, seen.size - 1, n).astype(int))]
        mcp, pip = np.radians(POSES_DEG[hold.name])
        picked.append(frames)
        states.append(np.broadcast_to([mcp, pip, 0.0], (frames.size, k, 3)))
        widths.append(np.broadcast_to(sd, (frames.size, k, 3)))
    if not picked:
        raise InputError(rec.source, "every sensor is clipped through every bent pose: the "
                         "glide leaves nothing to fit")
    rows = np.concatenate(picked)
    summary: dict[str, object] = {
        "source": rec.source, "prior_sd_deg": GLIDE_SD_DEG,
        "holds": [{"pose": h.name, "t": [round(float(rec.t[h.start]), 3),
                                          round(float(rec.t[h.end - 1]), 3)]} for h in holds]}
    return GlideFrames(y[rows], usable[rows], np.concatenate(states).copy(),
                       np.concatenate(widths).copy(), summary)
