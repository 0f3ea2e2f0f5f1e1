"""Range-of-motion reports: per session (min, max, arc per finger and joint, each with its
uncertainty, TAM, what was left out and why, range per marked phase, the change since the
previous session) and a patient's progress across sessions.

- **Extremes** are held levels (server/rom.py: the max and min over time of a 0.5 s moving
  median of the judged frames), each with its standard uncertainty `*_sd` (degrees, from the
  stored per-angle sd; null when the estimate judged none: "uncertainty unknown").
- **Left out**: frames failed, misfit or disturbed, and missing frames (server/timeline.py),
  counted in seconds and listed with their times.
- **Past straight** (MCP, PIP, DIP): a hyperextension or an extension deficit is stated only
  when the held min lies beyond `K_SD` (2) standard uncertainties of 0°, the 95 % interval of
  a normal error; otherwise the joint "reaches straight: 0° (±2.4°)". Without an uncertainty
  the min is stated as it is, and said to be of unknown uncertainty.
- **Ab/adduction** in clinical words: radial and ulnar deviation (the hand frame's +y is
  radial on a right hand, ulnar on a left one: docs/conventions.md).
- **DIP** is derived (2/3 of PIP in the estimator's finger model), and said so wherever it
  appears.

Normal ranges: server/normals.py.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import datetime
from itertools import pairwise
from typing import Any

import numpy as np

from estimator.errors import InputError
from estimator.io.poses import JOINTS
from estimator.rig import FINGERS
from server.exports.model import FloatArray, SessionData
from server.normals import ASSH, JOINT_NORMALS, TAM_NORMAL, tam_grade
from server.rom import HOLD_S, Extremes, held_extremes, hold_frames
from server.timeline import KIND_TEXT, UNJUDGED_NAMES, clock, describe, frame_step, left_out
from server.timeline import merged as merged_intervals

#: a hyperextension or extension deficit is stated when beyond K_SD standard uncertainties
K_SD = 2.0
FLEXION_JOINTS = ("mcp", "pip", "dip")
DIP_DERIVED = ("derived: θ_DIP = 2/3 θ_PIP in the estimator's finger model, not measured on "
               "its own")


def sign_convention(hand: str) -> str:
    """The angles' signs in clinical words, for a right or a left hand (docs/conventions.md:
    ab/adduction is positive towards the hand frame's +y, the thumb's side of a right hand)."""
    radial, ulnar = "radial deviation (towards the thumb)", "ulnar deviation (towards the little finger)"
    positive, negative = (radial, ulnar) if hand == "right" else (ulnar, radial)
    return ("flexion positive, extension negative (a negative MCP, PIP or DIP angle is "
            f"hyperextension, past straight); ab/adduction: positive = {positive}, negative = "
            f"{negative}")


def judged_angles(data: SessionData) -> FloatArray:
    """(F, K, 4) degrees, NaN for every value the range of motion leaves out: a frame failed,
    misfit or disturbed (estimator.solver.result.UNJUDGED), or an angle not estimated."""
    angles = np.array(data.poses.angles, dtype=float)
    angles[np.isin(np.asarray(data.status), sorted(UNJUDGED_NAMES))] = np.nan
    return angles


def _num(value: float) -> float | None:
    return None if not np.isfinite(value) else round(float(value), 2)


def _pm(sd: float) -> str:
    """'±2.4°' (the 95 % interval, K_SD sd), or 'uncertainty unknown'."""
    return f"±{K_SD * sd:.1f}°" if np.isfinite(sd) else "uncertainty unknown"


def _straight(low: float, low_sd: float) -> dict[str, Any]:
    """hyperextension / extension_deficit (positive degrees, 0 when not stated) of a flexion
    joint from its held min and that min's sd, with the statement a clinician reads."""
    if not np.isfinite(low):
        return {"hyperextension": None, "extension_deficit": None, "past_straight": None,
                "statement": "not estimated"}
    known = bool(np.isfinite(low_sd))
    bound = K_SD * low_sd if known else 0.0
    if low < -bound:
        kind, hyper, deficit = "hyperextension", -low, 0.0
        text = f"hyperextends {-low:.1f}° ({_pm(low_sd)})"
    elif low > bound:
        kind, hyper, deficit = "extension_deficit", 0.0, low
        text = f"extension deficit {low:.1f}° ({_pm(low_sd)})"
    else:
        kind, hyper, deficit = "straight", 0.0, 0.0
        text = f"reaches straight: 0° ({_pm(low_sd)})"
    return {"hyperextension": _num(hyper), "extension_deficit": _num(deficit),
            "past_straight": kind, "statement": text}


def _deviation(low: float, high: float, low_sd: float, high_sd: float,
               hand: str) -> dict[str, Any]:
    """Ab/adduction as radial and ulnar deviation reached (positive degrees) with their sd."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return {"radial": None, "ulnar": None, "radial_sd": None, "ulnar_sd": None,
                "statement": "not estimated"}
    plus, minus = (max(0.0, high), high_sd), (max(0.0, -low), low_sd)
    radial, ulnar = (plus, minus) if hand == "right" else (minus, plus)
    return {"radial": _num(radial[0]), "ulnar": _num(ulnar[0]), "radial_sd": _num(radial[1]),
            "ulnar_sd": _num(ulnar[1]),
            "statement": f"radial deviation {radial[0]:.1f}° ({_pm(radial[1])}), ulnar "
                         f"deviation {ulnar[0]:.1f}° ({_pm(ulnar[1])})"}


def _joint(ext: Extremes, k: int, i: int, joint: str, hand: str) -> dict[str, Any]:
    """One joint's entry: held extremes, arc, each with sd and time, and what they mean."""
    low, high = float(ext.min[k, i]), float(ext.max[k, i])
    low_sd, high_sd = float(ext.min_sd[k, i]), float(ext.max_sd[k, i])
    entry: dict[str, Any] = {
        "min": _num(low), "max": _num(high), "arc": _num(high - low),
        "min_sd": _num(low_sd), "max_sd": _num(high_sd),
        "arc_sd": _num(float(np.hypot(low_sd, high_sd))),
        "min_t": _num(float(ext.min_t[k, i])), "max_t": _num(float(ext.max_t[k, i])),
        "derived": DIP_DERIVED if joint == "dip" else None}
    if joint in FLEXION_JOINTS:
        entry.update(_straight(low, low_sd))
        entry["flexion_statement"] = (f"flexes to {high:.1f}° ({_pm(high_sd)})"
                                      if np.isfinite(high) else "not estimated")
    else:
        entry.update(_deviation(low, high, low_sd, high_sd, hand))
    normal = JOINT_NORMALS.get(joint)
    entry["normal"] = None if normal is None else {
        "extension": normal.extension, "flexion": normal.flexion, "arc": normal.arc,
        "source": normal.source}
    return entry


def _tam(joints: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """ASSH TAM of one finger from its joints' held extremes and stated deficits (None if a
    joint has none), with its sd: the MCP's and the PIP + DIP's (DIP derived from PIP, so their
    errors add linearly) combined in quadrature, each stated deficit's likewise."""
    entries = [joints[j] for j in FLEXION_JOINTS]
    if any(e["max"] is None for e in entries):
        return {"value": None, "sd": None, "flexion": None, "extension_deficit": None,
                "normal": TAM_NORMAL, "percent_of_normal": None, "grade": None, "source": ASSH,
                "dip_derived": True}
    flexion = sum(float(e["max"]) for e in entries)
    deficit = sum(float(e["extension_deficit"]) for e in entries)
    value = flexion - deficit
    mcp, pip, dip = entries
    terms = [mcp["max_sd"], _sum_or_none(pip["max_sd"], dip["max_sd"])]
    if mcp["extension_deficit"]:
        terms.append(mcp["min_sd"])
    stated = [e["min_sd"] for e in (pip, dip) if e["extension_deficit"]]
    if stated:  # PIP and DIP deficits err together (DIP is derived)
        terms.append(None if None in stated else sum(stated))
    sd = (None if any(x is None for x in terms)
          else round(float(np.sqrt(sum(float(x) ** 2 for x in terms if x is not None))), 2))
    return {"value": round(value, 2), "sd": sd, "flexion": round(flexion, 2),
            "extension_deficit": round(deficit, 2), "normal": TAM_NORMAL,
            "percent_of_normal": round(100.0 * value / TAM_NORMAL, 1),
            "grade": tam_grade(value), "source": ASSH, "dip_derived": True}


def _sum_or_none(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a + b


def finger_rom(t: FloatArray, angles: FloatArray, sd: FloatArray | None,
               fingers: Sequence[str], hand: str) -> dict[str, Any]:
    """Per finger: judged frames, joints (held extremes with sd) and TAM, of angles (F, K, 4)
    degrees NaN where left out, sd the same shape (or None), at times t (F,) s."""
    ext = held_extremes(t, angles, sd)
    out: dict[str, Any] = {}
    for k, name in enumerate(fingers):
        joints = {j: _joint(ext, k, i, j, hand) for i, j in enumerate(JOINTS)}
        estimated = int(np.sum(np.all(np.isfinite(angles[:, k]), axis=1)))
        out[name] = {"n_estimated": estimated, "joints": joints, "tam": _tam(joints)}
    return out


def _left_out_json(t: FloatArray, seq: Any, status: Sequence[str]) -> dict[str, Any]:
    """Left-out seconds and frames, the stretches (merged when less than 1 s apart) with
    their times, and the sentence a clinician reads."""
    found = left_out(t, seq, status)
    listed = merged_intervals(found)
    by_kind: dict[str, float] = {}
    for iv in found:
        by_kind[iv.kind] = round(by_kind.get(iv.kind, 0.0) + iv.seconds, 2)
    return {"seconds": round(sum(iv.seconds for iv in found), 2),
            "frames": sum(iv.frames for iv in found if iv.kind != "missing"),
            "missing_frames": sum(iv.frames for iv in found if iv.kind == "missing"),
            "by_kind": by_kind,
            "intervals": [{"kind": iv.kind, "what": KIND_TEXT.get(iv.kind, iv.kind),
                           "start": round(iv.start, 2), "end": round(iv.end, 2),
                           "seconds": round(iv.seconds, 2), "frames": iv.frames,
                           "at": f"{clock(iv.start)}–{clock(iv.end)}"} for iv in listed],
            "text": describe(listed)}


def _phases(data: SessionData, angles: FloatArray, sd: FloatArray | None, seq: Any,
            marks: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Range of motion between each two consecutive marks (in time order)."""
    t = np.asarray(data.poses.t, dtype=float)
    ordered = sorted(marks, key=lambda m: float(m["t"]))
    out = []
    for a, b in pairwise(ordered):
        t0, t1 = float(a["t"]), float(b["t"])
        inside = (t >= t0) & (t < t1)
        entry: dict[str, Any] = {"label": f"{a['label']} → {b['label']}", "from": a["label"],
                                 "to": b["label"], "start": round(t0, 2), "end": round(t1, 2),
                                 "at": f"{clock(t0)}–{clock(t1)}", "seconds": round(t1 - t0, 2)}
        if np.count_nonzero(inside) < 2:
            entry.update(left_out_s=None, fingers=None)
        else:
            status = [s for s, keep in zip(data.status, inside, strict=True) if keep]
            entry["left_out_s"] = _left_out_json(
                t[inside], None if seq is None else seq[inside], status)["seconds"]
            entry["fingers"] = finger_rom(t[inside], angles[inside],
                                          None if sd is None else sd[inside], data.fingers,
                                          data.hand)
        out.append(entry)
    return out


def session_report(data: SessionData, *, sd: FloatArray | None = None, seq: Any = None,
                   marks: Sequence[Mapping[str, Any]] = (), notes: str = "") -> dict[str, Any]:
    """The range-of-motion report of one session (a JSON-ready dict, docs/api.md).

    data: the session; sd (F, K, 4) degrees, each stored angle's standard uncertainty (NaN or
    None where unknown); seq (F,) the frames' numbers (gaps = missing frames; None: gaps in
    the clock alone); marks: {"t" (s), "label", ...} in any order (ROM per phase between two
    consecutive marks); notes: the session's notes.
    """
    t = np.asarray(data.poses.t, dtype=float)
    if sd is not None and np.shape(sd) != np.shape(data.poses.angles):
        raise InputError("report", f"sd has shape {np.shape(sd)}, expected "
                         f"{np.shape(data.poses.angles)} (the poses' angles)")
    seq_arr = None if seq is None else np.asarray(seq, dtype=np.int64)
    angles = judged_angles(data)
    dt = frame_step(t)
    gone = _left_out_json(t, seq_arr, data.status)
    known = sd is not None and bool(np.any(np.isfinite(np.asarray(sd)[np.isfinite(angles)])))
    return {
        "session_id": data.session_id,
        "patient_id": data.patient_id,
        "hand": data.hand,
        "started_at": data.started_at.isoformat().replace("+00:00", "Z"),
        "poses": data.which,
        "units": "deg",
        "sign_convention": sign_convention(data.hand),
        "n_frames": data.n_frames,
        "duration_s": round(float(t[-1] - t[0] + dt), 2) if t.size else 0.0,
        "duration": clock(float(t[-1] - t[0] + dt)) if t.size else clock(0.0),
        "left_out": gone,
        "uncertainty": "per-angle sd of the estimate" if known else "unknown",
        "method": {
            "extremes": "max and min over time of a centred moving median of the judged "
                        "frames: the level held for at least half of some hold_s stretch",
            "hold_s": HOLD_S,
            "hold_frames": hold_frames(t),
            "uncertainty": "each extreme's sd is the median stored per-angle sd over the "
                           "frames that gave it; arc sd = √(min sd² + max sd²); ± on the "
                           f"page is {K_SD:g} sd (95 %)",
            "stated_when": f"hyperextension or extension deficit stated when the held min is "
                           f"beyond {K_SD:g} sd of 0°, else 'reaches straight: 0° (±…)'",
            "left_out": "frames failed, misfit or disturbed, and missing frames",
            "tam": "(MCP + PIP + DIP max flexion) − (their stated extension deficits; "
                   "hyperextension counts as no deficit), ASSH",
            "dip": DIP_DERIVED,
        },
        "fingers": finger_rom(t, angles, sd, data.fingers, data.hand),
        "marks": [dict(m) for m in marks],
        "phases": _phases(data, angles, sd, seq_arr, marks),
        "notes": notes,
    }


def _change(now: float | None, now_sd: float | None, then: float | None,
            then_sd: float | None) -> dict[str, Any]:
    """now − then with its sd (quadrature) and whether it is beyond K_SD of it (None when an
    sd is unknown)."""
    if now is None or then is None:
        return {"change": None, "change_sd": None, "beyond_uncertainty": None}
    change = round(now - then, 2)
    if now_sd is None or then_sd is None:
        return {"change": change, "change_sd": None, "beyond_uncertainty": None}
    sd = round(float(np.hypot(now_sd, then_sd)), 2)
    return {"change": change, "change_sd": sd, "beyond_uncertainty": abs(change) > K_SD * sd}


def compare(report: Mapping[str, Any], previous: Mapping[str, Any] | None
            ) -> dict[str, Any] | None:
    """The change of each joint's arc, max and min and of TAM since the previous session's
    report (None when there is none), each with its uncertainty."""
    if previous is None:
        return None
    fingers: dict[str, Any] = {}
    for name, now in report["fingers"].items():
        then = previous.get("fingers", {}).get(name)
        if then is None:
            continue
        joints = {}
        for joint, j_now in now["joints"].items():
            j_then = then["joints"][joint]
            joints[joint] = {"previous": {k: j_then.get(k) for k in ("min", "max", "arc",
                                                                       "min_sd", "max_sd",
                                                                       "arc_sd")},
                             **{key: _change(j_now[key], j_now.get(f"{key}_sd"), j_then[key],
                                             j_then.get(f"{key}_sd"))
                                for key in ("arc", "max", "min")}}
        tam = _change(now["tam"]["value"], now["tam"].get("sd"), then["tam"]["value"],
                      then["tam"].get("sd"))
        fingers[name] = {"joints": joints, "tam": {"previous": then["tam"]["value"], **tam}}
    return {"session_id": previous["session_id"], "started_at": previous["started_at"],
            "poses": previous["poses"], "duration_s": previous.get("duration_s"),
            "fingers": fingers}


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


def _since_last(values: list[float | None]) -> list[float | None]:
    """Change of each value from the session before it that has one (None for the first)."""
    out: list[float | None] = []
    last: float | None = None
    for v in values:
        out.append(None if v is None or last is None else round(v - last, 2))
        last = v if v is not None else last
    return out


def _finger_progress(per: list[Mapping[str, Any] | None]) -> dict[str, Any]:
    """One finger's values per session (None where a session did not estimate it)."""
    joints: dict[str, Any] = {}
    for joint in JOINTS:
        series = {key: [None if p is None else p["joints"][joint].get(key) for p in per]
                  for key in ("min", "max", "arc", "min_sd", "max_sd", "arc_sd")}
        joints[joint] = {**series, "arc_change": _changes(series["arc"]),
                         "arc_change_since_last": _since_last(series["arc"])}
    tam = [None if p is None else p["tam"]["value"] for p in per]
    tam_sd = [None if p is None else p["tam"].get("sd") for p in per]
    return {"joints": joints, "tam": {"value": tam, "sd": tam_sd, "change": _changes(tam),
                                      "change_since_last": _since_last(tam)}}


def progress_report(reports: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One patient's session reports (session_report's dicts, any order) side by side in date
    order: per finger and joint the min, max and arc per session with their sd, the arc's
    change from the first session that measured it and since the one before; the same for
    TAM."""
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
                     "poses": r["poses"], "duration_s": r.get("duration_s"),
                     "left_out_s": r.get("left_out", {}).get("seconds")} for r in ordered]
    except (KeyError, TypeError) as exc:
        raise InputError("progress", f"a report lacks key {exc} (expected session_report's "
                         "dicts)") from None
    return {
        "patient_id": ordered[0]["patient_id"],
        "hand": ordered[0]["hand"],
        "units": "deg",
        "sign_convention": sign_convention(str(ordered[0]["hand"])),
        "sessions": sessions,
        "fingers": fingers,
    }
