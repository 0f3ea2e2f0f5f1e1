"""Built-in finger motions and hand orientations, as smooth joint trajectories.

Each motion gives states (F, 4, 3) rad for index, middle, ring, pinky (θ_MCP, θ_PIP, φ_MCP)
and, for the figure-eight, a hand orientation per frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimator.rig import FINGERS

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Motion:
    """t (F,) s; states (F, 4, 3) rad, one row per finger of FINGERS; magnets: whether the
    magnets are worn (False for the figure-eight iron calibration)."""

    t: FloatArray
    states: FloatArray
    magnets: bool = True


def _ramp(t: FloatArray, start: float, duration: float) -> FloatArray:
    """Smooth 0 → 1 → 0 bump over [start, start + duration] (raised cosine)."""
    u = np.clip((t - start) / duration, 0.0, 1.0)
    bump: FloatArray = 0.5 * (1.0 - np.cos(2.0 * np.pi * u))
    return bump


def _times(duration: float, rate: float) -> FloatArray:
    return np.arange(round(duration * rate)) / rate


def thesis(rate: float, duration: float | None = None) -> Motion:
    """The thesis' single-finger pattern on the index (~71 s): MCP alone, PIP alone, a small
    PIP/DIP change, all three joints together, then ab/adduction."""
    t = _times(duration or 71.0, rate)
    x = np.zeros((t.size, 4, 3))
    deg = np.radians
    x[:, 0, 0] = deg(85) * (_ramp(t, 1, 9) + _ramp(t, 10, 9))
    x[:, 0, 1] = deg(95) * (_ramp(t, 20, 9) + _ramp(t, 29, 9)) + 0.26 * _ramp(t, 38, 4)
    together = _ramp(t, 42, 9) + _ramp(t, 51, 9)
    x[:, 0, 0] += deg(60) * together
    x[:, 0, 1] += deg(75) * together
    x[:, 0, 2] = deg(8) * together + deg(20) * np.sin(2 * np.pi * np.clip(t - 61, 0, 9) / 9)
    return Motion(t, x)


def individual(rate: float, duration: float | None = None) -> Motion:
    """Each finger in turn flexes (MCP, PIP, a little ab/adduction) and returns."""
    t = _times(duration or 22.0, rate)
    x = np.zeros((t.size, 4, 3))
    slot = t[-1] / 4.0 if t.size > 1 else 1.0
    for k in range(4):
        bump = _ramp(t, k * slot + 0.1 * slot, 0.8 * slot)
        x[:, k, 0] = np.radians(65) * bump
        x[:, k, 1] = np.radians(45) * bump
        x[:, k, 2] = np.radians(6) * np.sin(2 * np.pi * np.clip((t - k * slot) / slot, 0, 1))
    return Motion(t, x)


def fist(rate: float, duration: float | None = None) -> Motion:
    """All fingers close to a fist together and open again, twice."""
    t = _times(duration or 10.0, rate)
    half = t[-1] / 2.0 if t.size > 1 else 1.0
    bump = _ramp(t, 0.05 * half, 0.9 * half) + _ramp(t, 1.05 * half, 0.9 * half)
    x = np.zeros((t.size, 4, 3))
    x[:, :, 0] = np.radians(80) * bump[:, None]
    x[:, :, 1] = np.radians(95) * bump[:, None]
    return Motion(t, x)


def _in_turn(parts: list[Motion], rate: float) -> Motion:
    """The motions one after another, on one clock."""
    t = [parts[0].t]
    for part in parts[1:]:
        t.append(t[-1][-1] + 1.0 / rate + part.t)
    return Motion(np.concatenate(t), np.concatenate([p.states for p in parts]))


def session(rate: float, duration: float | None = None) -> Motion:
    """A range-of-motion session: each finger in turn (`individual`, 5/7 of the time), then a
    fist twice (the rest), as in the four-finger sample recording (35 s)."""
    total = duration or 35.0
    return _in_turn([individual(rate, total * 5.0 / 7.0), fist(rate, total * 2.0 / 7.0)], rate)


def spread(rate: float, duration: float | None = None,
           angles_deg: tuple[float, float, float, float] = (15.0, 3.0, -10.0, -18.0)) -> Motion:
    """Fingers spread apart (ab/adduction per finger, default index +15°, middle +3°, ring −10°,
    pinky −18°) and close again, twice, with straight fingers."""
    t = _times(duration or 8.0, rate)
    half = t[-1] / 2.0 if t.size > 1 else 1.0
    bump = _ramp(t, 0.05 * half, 0.9 * half) + _ramp(t, 1.05 * half, 0.9 * half)
    x = np.zeros((t.size, 4, 3))
    x[:, :, 2] = np.radians(angles_deg)[None, :] * bump[:, None]
    return Motion(t, x)


def therapy(rate: float, duration: float | None = None) -> Motion:
    """What the simulated glove does in a live session: each finger in turn, a fist twice, then
    the fingers spread twice (about 40 s)."""
    total = duration or 40.0
    return _in_turn([individual(rate, total * 0.55), fist(rate, total * 0.25),
                     spread(rate, total * 0.2)], rate)


def hyperextension(rate: float, duration: float | None = None) -> Motion:
    """Past straight (extension is negative): every MCP to −30° with the PIPs to −8°, back, then
    the little finger alone to −45° (the Beighton test's) and back (about 10 s)."""
    t = _times(duration or 10.0, rate)
    span = t[-1] if t.size > 1 else 1.0
    together = _ramp(t, 0.05 * span, 0.45 * span)
    alone = _ramp(t, 0.55 * span, 0.4 * span)
    x = np.zeros((t.size, 4, 3))
    x[:, :, 0] = np.radians(-30) * together[:, None]
    x[:, :, 1] = np.radians(-8) * together[:, None]
    x[:, 3, 0] += np.radians(-45) * alone
    return Motion(t, x)


def abducted_flexion(rate: float, duration: float | None = None) -> Motion:
    """The index abducted 18° flexes (MCP 60°, PIP 45°) and returns, the others still (6 s)."""
    t = _times(duration or 6.0, rate)
    span = t[-1] if t.size > 1 else 1.0
    x = np.zeros((t.size, 4, 3))
    x[:, 0, 2] = np.radians(18) * _ramp(t, 0.0, span)
    flex = _ramp(t, 0.25 * span, 0.5 * span)
    x[:, 0, 0] = np.radians(60) * flex
    x[:, 0, 1] = np.radians(45) * flex
    return Motion(t, x)


#: The clinical session's phases in order, with their shares of its length.
CLINICAL_PHASES: tuple[tuple[str, float], ...] = (
    ("spread", 0.2), ("hyperextension", 0.35), ("abducted flexion", 0.2), ("fist", 0.25))


def clinical(rate: float, duration: float | None = None) -> Motion:
    """A clinical range-of-motion session (issue 14), CLINICAL_PHASES in turn: a wide spread
    (index +22°, pinky −26°), hyperextension of every MCP and of the little finger alone, a
    flexion while abducted, a fist (about 30 s)."""
    total = duration or 30.0
    share = dict(CLINICAL_PHASES)
    wide = spread(rate, total * share["spread"], (22.0, 4.0, -14.0, -26.0))
    return _in_turn([wide, hyperextension(rate, total * share["hyperextension"]),
                     abducted_flexion(rate, total * share["abducted flexion"]),
                     fist(rate, total * share["fist"])], rate)


def clinical_phase(t: FloatArray) -> list[str]:
    """The clinical phase of each time (F,) s of a session that starts at t[0]."""
    span = t - t[0]
    ends = np.cumsum([share for _, share in CLINICAL_PHASES]) * (span[-1] if span.size else 0.0)
    index = np.minimum(np.searchsorted(ends, span, side="left"), len(CLINICAL_PHASES) - 1)
    return [CLINICAL_PHASES[i][0] for i in index]


def gesture(rate: float, duration: float | None = None) -> Motion:
    """The fitting gesture: still and straight for 2 s, then MCP to 90° (PIP, DIP straight)
    and back, twice."""
    t = _times(duration or 14.0, rate)
    span = (t[-1] - 2.0) / 2.0 if t.size > 1 else 1.0
    bump = _ramp(t, 2.0, span) + _ramp(t, 2.0 + span, span)
    x = np.zeros((t.size, 4, 3))
    x[:, :, 0] = np.radians(90) * bump[:, None]
    return Motion(t, x)


#: The tendon-glide poses (θ_MCP, θ_PIP degrees): hook fist, full fist, tabletop (docs/formats.md).
GLIDE_POSES_DEG: tuple[tuple[float, float], ...] = ((0.0, 90.0), (85.0, 100.0), (90.0, 0.0))


def glide(rate: float, duration: float | None = None) -> Motion:
    """The tendon-glide exercise: still and straight for 2 s, then straight → hook fist →
    straight → full fist → straight → tabletop → straight, twice; each pose held 2 s with
    1.5 s moves (about 44 s). Fingers reach each pose a little differently and a little late,
    as a real hand does (up to ±8° and 0.2 s, the same every run)."""
    hold, move = 2.0, 1.5
    t = _times(duration or 2.0 + 2 * len(GLIDE_POSES_DEG) * 2 * (hold + move), rate)
    rng = np.random.default_rng(7)
    x = np.zeros((t.size, 4, 3))
    start = 2.0
    for _ in range(2):
        for mcp, pip in GLIDE_POSES_DEG:
            for k in range(4):
                late = rng.uniform(0.0, 0.2)
                up = np.clip((t - start - late) / move, 0.0, 1.0)
                down = np.clip((t - start - late - move - hold) / move, 0.0, 1.0)
                level = 0.5 * (1 - np.cos(np.pi * up)) - 0.5 * (1 - np.cos(np.pi * down))
                reach = np.radians([mcp, pip]) + np.radians(rng.uniform(-8, 8, 2))
                x[:, k, 0] += np.clip(reach[0], 0, None) * level
                x[:, k, 1] += np.clip(reach[1], 0, None) * level
            start += 2 * (hold + move)
    return Motion(t, x)


def still(rate: float, duration: float | None = None) -> Motion:
    """The open hand held still."""
    t = _times(duration or 10.0, rate)
    return Motion(t, np.zeros((t.size, 4, 3)))


def random_motion(rate: float, duration: float | None = None, seed: int = 0) -> Motion:
    """Smooth random motion of every joint inside its range (sums of slow sinusoids)."""
    t = _times(duration or 30.0, rate)
    rng = np.random.default_rng(seed)
    x = np.zeros((t.size, 4, 3))
    centre = np.radians([40.0, 45.0, 0.0])
    amplitude = np.radians([35.0, 40.0, 12.0])
    for k in range(4):
        for j in range(3):
            freqs = rng.uniform(0.1, 0.6, 3)
            phases = rng.uniform(0, 2 * np.pi, 3)
            wave = sum(np.sin(2 * np.pi * f * t + p) for f, p in zip(freqs, phases, strict=True))
            x[:, k, j] = centre[j] + amplitude[j] * wave / 3.0
    # start from the open hand, as a session does
    envelope = np.clip(t / 2.0, 0.0, 1.0)
    x *= (0.5 - 0.5 * np.cos(np.pi * envelope))[:, None, None]
    return Motion(t, x)


def figure8(rate: float, duration: float | None = None) -> Motion:
    """Magnets off, fingers at rest: the hand is turned through all orientations (the
    orientation itself comes from `figure8_orientation`)."""
    t = _times(duration or 20.0, rate)
    return Motion(t, np.zeros((t.size, 4, 3)), magnets=False)


MOTIONS: dict[str, Callable[[float, float | None], Motion]] = {
    "thesis": thesis,
    "individual": individual,
    "fist": fist,
    "session": session,
    "gesture": gesture,
    "random": random_motion,
    "figure8": figure8,
    "glide": glide,
    "still": still,
    "spread": spread,
    "therapy": therapy,
    "hyperextension": hyperextension,
    "abducted_flexion": abducted_flexion,
    "clinical": clinical,
}


def make_motion(name: str, rate: float = 50.0, duration: float | None = None) -> Motion:
    return MOTIONS[name](rate, duration)


def figure8_orientation(t: FloatArray) -> FloatArray:
    """Euler angles xyz (F, 3) rad that sweep the sphere of orientations: roll swings through
    ±180°, pitch rocks nine times and yaw turns three times over the recording (about two
    thirds of the field directions are visited, as a careful figure-eight would)."""
    period = max(float(t[-1]), 1.0) if t.size else 1.0
    u = 2 * np.pi * t / period
    yaw = 3.0 * u
    pitch = 1.4 * np.sin(9 * u)
    roll = np.pi * np.sin(u)
    return np.stack([roll, pitch, yaw], axis=-1)


def turning_orientation(t: FloatArray, amplitude_deg: float) -> FloatArray:
    """Rotation vectors (F, 3) rad of a hand turning smoothly by ±amplitude about all axes."""
    a = np.radians(amplitude_deg)
    return np.stack([a * np.sin(2 * np.pi * 0.13 * t), a * np.sin(2 * np.pi * 0.07 * t + 1.0),
                     a * np.sin(2 * np.pi * 0.05 * t + 2.0)], axis=-1)


__all__ = ["FINGERS", "MOTIONS", "Motion", "figure8_orientation", "make_motion",
           "turning_orientation"]
