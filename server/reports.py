"""Range-of-motion reports: per session (min, max, arc per finger and joint, TAM) and a patient's
progress across sessions.

Extremes are taken from a centred moving median (window `WINDOW_S`, at least 3 frames) of each
angle over the estimated frames, so an extreme counts only once it is held for about half the
window: a single-frame glitch of the estimator cannot set a patient's range, while the
extremes a patient holds for a moment (as a clinician reads a goniometer) are kept. A window
needs at least half its frames estimated to give a value. Normal ranges: server/normals.py.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import datetime
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from estimator.errors import InputError
from estimator.io.poses import JOINTS
from estimator.rig import FINGERS
from server.exports.model import SIGN_CONVENTION, FloatArray, SessionData, pose_angles
from server.normals import ASSH, JOINT_NORMALS, TAM_NORMAL, tam_grade

WINDOW_S = 0.2
FLEXION_JOINTS = ("mcp", "pip", "dip")


def window_frames(t: FloatArray, window_s: float = WINDOW_S) -> int:
    """The moving median's window in frames: odd, ≥ 3, about window_s at the median rate."""
    if t.shape[0] < 2:
        return 3
    frames = round(window_s / float(np.median(np.diff(t))))
    return max(3, frames + (1 - frames % 2))


def moving_median(values: FloatArray, width: int) -> FloatArray:
    """Centred moving median along axis 0 of (F, ...) values ignoring NaN; NaN where fewer than
    half the window's frames (width odd) are finite."""
    half = width // 2
    flat = values.reshape(values.shape[0], -1)
    out = np.full(flat.shape, np.nan)
    for col in range(flat.shape[1]):  # one column at a time keeps memory at (F, width)
        padded = np.concatenate([np.full(half, np.nan), flat[:, col], np.full(half, np.nan)])
        windows = sliding_window_view(padded, width)
        enough = np.sum(np.isfinite(windows), axis=1) >= half + 1
        if np.any(enough):
            out[enough, col] = np.nanmedian(windows[enough], axis=1)
    return out.reshape(values.shape)


def _number(value: float) -> float | None:
    return None if not np.isfinite(value) else round(float(value), 2)


def _joint_range(series: FloatArray, joint: str) -> dict[str, Any]:
    """min / max / arc (degrees) of one filtered angle series, with the joint's normal."""
    finite = series[np.isfinite(series)]
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (np.nan, np.nan)
    entry: dict[str, Any] = {"min": _number(low), "max": _number(high), "arc": _number(high - low)}
    if joint in FLEXION_JOINTS:  # extension is negative: past straight is hyperextension
        entry["hyperextension"] = _number(max(0.0, -low))
        entry["extension_deficit"] = _number(max(0.0, low))
    normal = JOINT_NORMALS.get(joint)
    entry["normal"] = None if normal is None else {
        "extension": normal.extension, "flexion": normal.flexion, "arc": normal.arc,
        "source": normal.source}
    return entry


def _tam(joints: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """ASSH TAM of one finger from its joints' filtered extremes (None if a joint has none)."""
    entries = [joints[j] for j in FLEXION_JOINTS]
    if any(e["max"] is None for e in entries):
        return {"value": None, "flexion": None, "extension_deficit": None, "normal": TAM_NORMAL,
                "percent_of_normal": None, "grade": None, "source": ASSH}
    flexion = sum(float(e["max"]) for e in entries)
    deficit = sum(float(e["extension_deficit"]) for e in entries)  # hyperextension is none
    value = flexion - deficit
    return {"value": round(value, 2), "flexion": round(flexion, 2),
            "extension_deficit": round(deficit, 2), "normal": TAM_NORMAL,
            "percent_of_normal": round(100.0 * value / TAM_NORMAL, 1),
            "grade": tam_grade(value), "source": ASSH}


def session_report(data: SessionData) -> dict[str, Any]:
    """Range of motion per finger and joint (degrees, flexion positive) and TAM per finger."""
    angles = pose_angles(data)
    width = window_frames(data.poses.t)
    filtered = moving_median(angles, width)
    fingers: dict[str, Any] = {}
    for k, name in enumerate(data.fingers):
        joints = {j: _joint_range(filtered[:, k, i], j) for i, j in enumerate(JOINTS)}
        estimated = int(np.sum(np.all(np.isfinite(angles[:, k]), axis=1)))
        fingers[name] = {"n_estimated": estimated, "joints": joints, "tam": _tam(joints)}
    return {
        "session_id": data.session_id,
        "patient_id": data.patient_id,
        "hand": data.hand,
        "started_at": data.started_at.isoformat().replace("+00:00", "Z"),
        "poses": data.which,
        "units": "deg",
        "sign_convention": SIGN_CONVENTION,
        "n_frames": data.n_frames,
        "method": {
            "extremes": "min and max of a centred moving median over the estimated frames",
            "window_s": WINDOW_S,
            "window_frames": width,
            "tam": "(MCP + PIP + DIP max flexion) − (their extension deficits; hyperextension "
                   "counts as no deficit), ASSH",
            "dip": "θ_DIP is 2/3 θ_PIP in the estimator's finger model, not measured on its own",
        },
        "fingers": fingers,
    }


def _date(report: Mapping[str, Any], index: int) -> datetime:
    try:
        return datetime.fromisoformat(str(report["started_at"]).replace("Z", "+00:00"))
    except (KeyError, ValueError):
        raise InputError("progress", f"report {index}: key 'started_at' must be an ISO date and "
                         "time") from None


def _changes(values: list[float | None]) -> list[float | None]:
    """Change of each value from the first session that has one (None before it)."""
    base = next((v for v in values if v is not None), None)
    return [None if v is None or base is None else round(v - base, 2) for v in values]


def _finger_progress(per: list[Mapping[str, Any] | None]) -> dict[str, Any]:
    """One finger's values per session (None where a session did not estimate it)."""
    joints: dict[str, Any] = {}
    for joint in JOINTS:
        series = {key: [None if p is None else p["joints"][joint][key] for p in per]
                  for key in ("min", "max", "arc")}
        joints[joint] = {**series, "arc_change": _changes(series["arc"])}
    tam = [None if p is None else p["tam"]["value"] for p in per]
    return {"joints": joints, "tam": {"value": tam, "change": _changes(tam)}}


def progress_report(reports: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One patient's session reports (session_report's dicts, any order) side by side in date
    order: per finger and joint the min, max and arc per session and the arc's change from the
    first session that measured it; the same for TAM."""
    if not reports:
        raise InputError("progress", "no session reports given")
    for key in ("patient_id", "hand"):
        found = sorted({str(r.get(key)) for r in reports})
        if len(found) > 1:
            raise InputError("progress", f"key '{key}': the reports mix {', '.join(found)}")
    dated = sorted(((_date(r, i), r) for i, r in enumerate(reports)), key=lambda item: item[0])
    ordered = [r for _, r in dated]
    names = [f for f in FINGERS if any(f in r.get("fingers", {}) for r in ordered)]
    try:
        fingers = {name: _finger_progress([r.get("fingers", {}).get(name) for r in ordered])
                   for name in names}
        sessions = [{"session_id": r["session_id"], "started_at": r["started_at"],
                     "poses": r["poses"]} for r in ordered]
    except (KeyError, TypeError) as exc:
        raise InputError("progress", f"a report lacks key {exc} (expected session_report's "
                         "dicts)") from None
    return {
        "patient_id": ordered[0]["patient_id"],
        "hand": ordered[0]["hand"],
        "units": "deg",
        "sign_convention": SIGN_CONVENTION,
        "sessions": sessions,
        "fingers": fingers,
    }

