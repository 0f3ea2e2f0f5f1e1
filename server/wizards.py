"""The calibration wizards' logic: live progress while a take records, and its result.

- iron: the figure-eight with the magnets off; progress is the share of field directions each
  sensor has seen (the iron fit needs MIN_COVERAGE).
- gesture: the MCP-90° fitting gesture (rest 2 s, flex, extend, twice); live checks on the rest
  and on how far the readings moved.
- glide: the tendon-glide exercise (docs/formats.md), stored for the fit.
- check: the hand held still for 2 s; its field against the calibrations (a steel table or a
  phone nearby is reported).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import MAX_REST_SPREAD_UT, FitCalibration, apply_fit_to_rig
from estimator.calibration.gesture_trace import knuckle_trace
from estimator.calibration.glide import segment_glide
from estimator.calibration.iron import IronCalibration, apply_iron
from estimator.calibration.iron_fit import (
    DIRECTION_CELLS,
    MIN_COVERAGE,
    iron_from_figure8,
    visited_cells,
)
from estimator.errors import InputError
from estimator.frontend import usable_readings
from estimator.io.recording import Recording
from estimator.model import geometry, predict_readings
from estimator.rig import Rig
from estimator.simulate.motions import GLIDE_POSES_DEG
from estimator.solver.noise import estimate_noise

FloatArray = NDArray[np.float64]
#: nominal step plans (name, seconds): what the wearer is asked to do, in order
GESTURE_STEPS = (("rest: hand still, fingers straight", 2.0), ("flex the knuckles to 90°", 3.0),
                 ("extend", 3.0), ("flex the knuckles to 90°", 3.0), ("extend", 3.0))
GLIDE_NAMES = ("hook fist", "full fist", "tabletop")
GLIDE_STEPS = (("rest: hand still, fingers straight", 2.0),
               *((f"{name}, hold", 3.5) if i % 2 == 0 else ("straight, hold", 3.5)
                 for _ in range(2) for name in GLIDE_NAMES for i in range(2)))
CHECK_STEPS = (("hold the hand still, fingers straight", 2.0),)
STEPS = {"gesture": GESTURE_STEPS, "glide": GLIDE_STEPS, "check": CHECK_STEPS,
         "iron": (("magnets off: turn the hand through a figure-eight in every direction", 20.0),)}
#: environment check: a still hand's field may differ this much from the calibration's
CHECK_FIELD_UT = 5.0
CHECK_NOISE_FACTOR = 3.0
assert len(GLIDE_POSES_DEG) == len(GLIDE_NAMES)


@dataclass(frozen=True)
class Result:
    """A finished take: the calibration file's content and its quality, or a rejection."""

    data: dict[str, Any] | None
    quality: dict[str, Any]
    rejected: str = ""
    #: a tendon glide's refit with the profile's gesture: the new fit calibration and quality
    refit: tuple[dict[str, Any], dict[str, Any]] | None = None


def steps_progress(kind: str, elapsed: float) -> dict[str, Any]:
    plan = STEPS[kind]
    ends = np.cumsum([s for _, s in plan])
    current = int(np.searchsorted(ends, elapsed, side="right"))
    return {"steps": [{"instruction": name, "seconds": s, "done": bool(i < current)}
                      for i, (name, s) in enumerate(plan)],
            "current_step": min(current, len(plan) - 1), "complete": bool(current >= len(plan)),
            "elapsed_s": round(elapsed, 2), "nominal_s": float(ends[-1])}


def live_progress(kind: str, rec: Recording, rig: Rig | None,
                  iron: IronCalibration | None) -> dict[str, Any]:
    """What the wizard shows while recording."""
    elapsed = float(rec.t[-1] - rec.t[0]) if rec.n_frames else 0.0
    out = steps_progress(kind, elapsed)
    out["frames"] = rec.n_frames
    if rec.n_frames < 10:
        return out
    if kind == "iron":
        out["coverage"], out["directions"] = {}, {}
        for n, sid in enumerate(rec.sensor_ids):
            b = rec.raw[:, n][np.all(np.isfinite(rec.raw[:, n]), axis=1)]
            cells = np.zeros((0, 3))
            if len(b) >= 10:
                centre = 0.5 * (b.max(axis=0) + b.min(axis=0))  # the thesis' min/max offset
                cells = visited_cells(b - centre)
            out["coverage"][sid] = round(cells.shape[0] / DIRECTION_CELLS, 3)
            out["directions"][sid] = np.round(cells, 3).tolist()  # for the coverage spheres
        out["direction_cells"] = DIRECTION_CELLS
        out["required_coverage"] = MIN_COVERAGE
        out["ready"] = bool(min(out["coverage"].values()) >= MIN_COVERAGE)
    elif kind in ("gesture", "glide", "check"):
        y = _calibrated(rec, rig, iron)
        n0 = max(5, int(np.searchsorted(rec.t, rec.t[0] + 0.5)))
        base = np.nanmedian(y[:n0], axis=0)
        change = np.nanmean(np.linalg.norm(y - base, axis=-1), axis=1)
        rest_end = int(np.searchsorted(rec.t, rec.t[0] + 2.0))
        spread = float(np.nanmax(np.nanstd(y[:max(rest_end, 2)], axis=0)))
        out["checks"] = {"rest_spread_uT": round(spread, 2),
                         "rest_still": bool(spread <= MAX_REST_SPREAD_UT),
                         "peak_change_uT": round(float(np.nanmax(change)), 1)}
        if kind == "glide":  # the wizard's trace: how far the readings moved, ~10 a second
            out["motion"] = motion_trace(rec.t - rec.t[0], change)
        if kind == "gesture":
            out["checks"]["bent"] = bool(np.nanmax(change) >= 5.0)
            if rig is not None:  # the wearer's feedback: how far the knuckles bend now
                trace = knuckle_trace(rec.t, y, rec.sensor_ids, rig)
                out["knuckle"] = {"t": np.round(trace.t, 2).tolist(),
                                  "mcp_deg": [None if not np.isfinite(v) else float(v)
                                              for v in trace.mcp_deg],
                                  "target_deg": 90.0}
    return out


#: points per second of the glide wizard's live trace
TRACE_HZ = 10.0


def motion_trace(t: FloatArray, change: FloatArray) -> dict[str, list[float | None]]:
    """The mean change of the readings from rest (µT) over time (s), thinned to TRACE_HZ: a
    held pose is flat, a move a ramp (a frame with no usable reading: None)."""
    frame_s = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    step = max(1, round(1.0 / (TRACE_HZ * frame_s)))
    return {"t": np.round(t[::step], 2).tolist(),
            "change_uT": [None if not np.isfinite(v) else round(float(v), 1)
                          for v in change[::step]]}


def _calibrated(rec: Recording, rig: Rig | None, iron: IronCalibration | None) -> FloatArray:
    usable = usable_readings(rig, rec, rec.sensor_ids) if rig else np.isfinite(rec.raw)
    if iron is None:
        return np.where(usable, rec.raw, np.nan)
    y, ok, _ = apply_iron(rec.raw, usable, rec.sensor_ids, iron)
    return np.where(ok, y, np.nan)


def finish(kind: str, rec: Recording, rig: Rig | None, iron: IronCalibration | None,
           fit: FitCalibration | None, other: Recording | None = None) -> Result:
    """The take's result; a bad take is rejected with the reason and what to do. `other`:
    for a gesture the profile's latest tendon glide, for a glide its latest gesture; the fit
    then uses both."""
    if rec.n_frames < 20:
        return Result(None, {}, "the take is too short: record until the steps are complete")
    try:
        if kind == "iron":
            cal, report = iron_from_figure8(rec, rig, source="the figure-eight")
            return Result(cal.to_dict(), {"coverage": report.coverage, "spread": report.spread,
                                          "missing_sensors": report.missing,
                                          "axes_turned_deg": cal.extra.get("axes_turned_deg", {}),
                                          "field_uT": cal.field_ut})
        assert rig is not None
        if kind == "gesture":
            return _fit_result(*_fit(rig, rec, iron, other))
        if kind == "glide":
            return _glide(rec, rig, iron, other)
        return _check(rec, rig, iron, fit)
    except InputError as exc:
        return Result(None, {}, exc.problem)


def _fit(rig: Rig, gesture: Recording, iron: IronCalibration | None,
         glide: Recording | None) -> tuple[FitCalibration, str]:
    """The gesture's fit, with the glide when one is given and usable; why it was left out."""
    if glide is not None:
        try:
            return calibrate_fit(rig, gesture, iron, glide=glide), ""
        except InputError as exc:
            if exc.source != glide.source:
                raise
            return calibrate_fit(rig, gesture, iron), f"the tendon glide was not used: {exc.problem}"
    return calibrate_fit(rig, gesture, iron), ""


def _fit_result(fitted: FitCalibration, note: str) -> Result:
    data = fitted.to_dict()
    quality: dict[str, Any] = {k: data[k] for k in ("residual_uT", "noise_uT", "gain")
                               if k in data}
    glide = data.get("glide")
    quality["with_glide"] = bool(isinstance(glide, dict) and glide.get("used"))
    if isinstance(glide, dict) and not glide.get("used"):
        note = note or f"the tendon glide was not used: {glide.get('reason')}"
    pairs = (data.get("observability") or {}).get("ambiguous") or []
    if pairs:  # estimator.observability: the layout, not the take, is what to change
        told = ", ".join(f"{a} from {b}" for a, b in pairs)
        quality["barely_told_apart"] = told
        note = "; ".join(filter(None, [note, f"the sensors barely tell a lone flex of {told}; "
                                             "a bracket nearer the knuckles sees each finger "
                                             "more clearly"]))
    if note:
        quality["note"] = note
    return Result(data, quality)


def _glide(rec: Recording, rig: Rig, iron: IronCalibration | None,
           gesture: Recording | None) -> Result:
    """The glide is stored; with the profile's gesture, the fit is made again from both."""
    nominal = sum(s for _, s in GLIDE_STEPS)
    duration = float(rec.t[-1] - rec.t[0])
    if duration < 0.8 * nominal:
        return Result(None, {}, f"the take lasted {duration:.0f} s; the exercise takes about "
                      f"{nominal:.0f} s: do every pose twice")
    y = _calibrated(rec, rig, iron)
    usable = np.isfinite(y)
    noise = estimate_noise(np.where(usable, y, 0.0).reshape(rec.n_frames, -1),
                           usable.reshape(rec.n_frames, -1))
    holds = segment_glide(rec.t, y, usable, noise, "the tendon glide")
    quality: dict[str, Any] = {"duration_s": round(duration, 2),
                               "holds": sum(h.name != "straight" for h in holds)}
    refit = None
    if gesture is not None:
        fitted, note = _fit(rig, gesture, iron, rec)
        if note:
            return Result(None, {}, note)
        made = _fit_result(fitted, "")
        if made.quality["with_glide"] and made.data is not None:
            refit = (made.data, made.quality)
        quality["refit"] = refit is not None
        if "note" in made.quality:
            quality["note"] = made.quality["note"]
    return Result({"version": 1, "kind": "tendon-glide", "frames": rec.n_frames,
                   "duration_s": round(duration, 2), "poses": list(GLIDE_NAMES),
                   "holds": [{"pose": h.name, "t": [round(float(rec.t[h.start] - rec.t[0]), 2),
                                                    round(float(rec.t[h.end - 1] - rec.t[0]), 2)]}
                             for h in holds]}, quality, refit=refit)


def _check(rec: Recording, rig: Rig, iron: IronCalibration | None,
           fit: FitCalibration | None) -> Result:
    if iron is None:
        return Result(None, {}, "no iron calibration yet: do the figure-eight first")
    y = _calibrated(rec, rig, iron)
    mean = np.nanmean(y, axis=0)  # (N, 3)
    noise = float(np.nanmedian(np.nanstd(y, axis=0)))
    if fit is not None:  # the rest reading the fitting gesture saw
        fitted = apply_fit_to_rig(rig, fit)
        geom = geometry(fitted, sensors=rec.sensor_ids)
        expected = predict_readings(geom, np.zeros((geom.n_fingers, 3))) + np.array(
            [fit.sensor_background_ut.get(s, np.zeros(3)) for s in rec.sensor_ids])
        deviation = np.linalg.norm(mean - expected, axis=1)
        against = "the fitting gesture's rest reading"
        reference_noise = float(fit.extra.get("noise_uT", 0.5) or 0.5)
    else:  # magnets off: every sensor should see the earth's field alone
        deviation = np.abs(np.linalg.norm(mean, axis=1) - iron.field_ut)
        against = f"the figure-eight's field magnitude ({iron.field_ut:.1f} µT)"
        reference_noise = 0.5
    worst = int(np.nanargmax(deviation))
    quality = {"deviation_uT": {s: round(float(d), 2) for s, d in zip(rec.sensor_ids, deviation,
                                                                      strict=True)},
               "noise_uT": round(noise, 3), "reference_noise_uT": round(reference_noise, 3),
               "against": against}
    problems = []
    if deviation[worst] > CHECK_FIELD_UT:
        problems.append(f"the field at sensor '{rec.sensor_ids[worst]}' differs from {against} "
                        f"by {deviation[worst]:.1f} µT: steel (a table, a chair) or a magnet is "
                        "near the hand; move away from it")
    if noise > CHECK_NOISE_FACTOR * reference_noise:
        problems.append(f"the readings are noisy ({noise:.2f} µT against "
                        f"{reference_noise:.2f} µT): a phone, a motor or a power supply is near")
    quality["ok"] = not problems
    return Result({"version": 1, "kind": "environment-check", **quality},
                  quality, "; ".join(problems))
