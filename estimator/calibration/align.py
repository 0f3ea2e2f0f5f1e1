"""The sensors' axes aligned to each other on the figure-eight.

While the hand turns, every sensor of the bracket sees the same uniform field, in the hand
frame, at every frame. A sensor mounted a little turned from the rig's rotation reads it turned
by as much: 2° is 1.7 µT of a 48 µT earth field, and 10 µT of a 300 µT magnet field near a
fingertip, far above the noise and beyond anything the fit can absorb. So each sensor's turn is
estimated as the rotation that brings its calibrated readings, taken into the hand frame, onto
the mean of all sensors' (orthogonal Procrustes, alternated with the mean), and folded into its
soft-iron matrix: W⁻¹ ← Rᵀ Q R W⁻¹, with R the rig's rotation of the sensor. The readings'
magnitudes, and so the iron calibration's equalisation, are unchanged.

Only relative turns can be seen: a turn of the whole bracket turns the field of every sensor
alike. The mean turn is held at zero (the rig's). A turn below MIN_TURN_DEG is left at the
rig's: on gloves with no turned sensor the turns found are noise (0.02–0.05° on both shared
samples, up to 0.10° on the bench's simulated gloves), and applying them only perturbs the
estimates (sample-real4x8 1.98° → 2.17°). The bench's harder gloves, whose sensors are turned
by 2°, show 0.9–2.6° against the others.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from estimator.calibration.iron import IronCalibration, SensorIron

FloatArray = NDArray[np.float64]
MIN_TURN_DEG = 0.3  # three times the largest turn found where there is none
MIN_FRAMES = 20  # frames with every sensor complete, below which nothing is aligned
ROUNDS = 20  # Procrustes / mean alternations; converges in a few for turns of degrees


def procrustes(source: FloatArray, target: FloatArray) -> FloatArray:
    """The rotation Q (3, 3) minimising Σ |Q·source_t − target_t|² over rows (T, 3)."""
    u, _, vt = np.linalg.svd(source.T @ target)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return np.asarray(vt.T @ np.diag([1.0, 1.0, d]) @ u.T, dtype=float)


def mean_rotation(rotations: list[FloatArray]) -> FloatArray:
    """The rotation nearest (Frobenius) to the mean of the rotations."""
    u, _, vt = np.linalg.svd(np.sum(rotations, axis=0))
    d = np.sign(np.linalg.det(u @ vt))
    return np.asarray(u @ np.diag([1.0, 1.0, d]) @ vt, dtype=float)


def turn_deg(q: FloatArray) -> float:
    """The angle of a rotation matrix, degrees."""
    return float(np.degrees(np.arccos(np.clip((np.trace(q) - 1.0) / 2.0, -1.0, 1.0))))


def sensor_turns(hand: FloatArray) -> list[FloatArray]:
    """Per sensor, the rotation Q_n (3, 3) that best brings its readings hand (N, T, 3), in
    the hand frame, onto the others', with their mean rotation the identity."""
    turns = [np.eye(3) for _ in range(hand.shape[0])]
    for _ in range(ROUNDS):
        common = np.mean([h @ q.T for h, q in zip(hand, turns, strict=True)], axis=0)
        turns = [procrustes(h, common) for h in hand]
        mean = mean_rotation(turns)
        turns = [mean.T @ q for q in turns]
    return turns


def align_axes(cal: IronCalibration, raw: FloatArray, usable: NDArray[np.bool_],
               sensor_ids: list[str], rotations: dict[str, FloatArray]
               ) -> tuple[IronCalibration, dict[str, float]]:
    """The calibration with each sensor's turn folded into its soft-iron matrix, and the turn
    (degrees) estimated for every sensor that took part.

    raw (F, N, 3) µT figure-eight readings in sensor_ids' order, usable (F, N, 3); rotations:
    the rig's sensor → hand rotation matrices. Frames where every calibrated sensor with a
    rotation is complete take part; with fewer than two such sensors or MIN_FRAMES frames,
    the calibration is returned as it was."""
    ids = [s for s in sensor_ids if s in cal.sensors and s in rotations]
    cols = [sensor_ids.index(s) for s in ids]
    frames = np.all(usable[:, cols], axis=(1, 2)) if cols else np.zeros(0, dtype=bool)
    if len(ids) < 2 or int(np.sum(frames)) < MIN_FRAMES:
        return cal, {}
    hand = np.stack([((raw[frames, n] - cal.sensors[s].offset_ut) @ cal.sensors[s].soft_iron_inv.T)
                     @ rotations[s].T for s, n in zip(ids, cols, strict=True)])
    turns = sensor_turns(hand)
    found = {s: round(turn_deg(q), 4) for s, q in zip(ids, turns, strict=True)}
    applied = {s: a for s, a in found.items() if a >= MIN_TURN_DEG}
    sensors = dict(cal.sensors)
    for s, q in zip(ids, turns, strict=True):
        if s in applied:
            r = rotations[s]
            sensors[s] = SensorIron(cal.sensors[s].offset_ut,
                                    r.T @ q @ r @ cal.sensors[s].soft_iron_inv)
    extra = {**cal.extra, "axes_turned_deg": applied} if applied else cal.extra
    return replace(cal, sensors=sensors, extra=extra), found
