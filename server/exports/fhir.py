"""FHIR R4 export of a session's range of motion: a Bundle (type collection) with the Patient
and one Observation per finger and joint (active arc in degrees, min and max as components),
plus one per finger for its TAM.

Codes: the Observation.code is from the project's own CodeSystem (`CODE_SYSTEM`): we found no
LOINC term for the active range of a single finger's MCP, PIP or DIP joint (LOINC's
"active range of motion" terms cover the major joints, e.g. 41387-2 for shoulder external
rotation), and a made-up LOINC code would be worse than a local one. The category is
observation-category `exam`. bodySite names the finger with its SNOMED CT structure code and the
joint: the MCP with SNOMED CT 70420003 (metacarpophalangeal joint structure); the PIP and DIP
with the project's joint CodeSystem (`JOINT_SYSTEM`), as we could not verify SNOMED CT codes for
"proximal/distal interphalangeal joint of finger" here. Units: UCUM `deg`. Status `final` for
the offline re-estimate, `preliminary` for the live poses.

The session's timeline is in every Observation's note (the time without poses, per kind of
gap, and the time flagged disturbed: the range of motion is of the rest), and each event mark
is an Observation of its own (code `session-mark`, effectiveDateTime = the session's start +
the mark's time, valueString = its label).
"""

from __future__ import annotations

import uuid
from collections.abc import Mapping
from datetime import timedelta
from typing import Any

from estimator.errors import InputError
from server.exports.model import SIGN_CONVENTION, SessionData
from server.timeline import status_runs

#: The project's base for its FHIR identifiers and code systems; a site may use its own URL.
FHIR_BASE = "urn:maghand:fhir"
CODE_SYSTEM = f"{FHIR_BASE}:CodeSystem:range-of-motion"
JOINT_SYSTEM = f"{FHIR_BASE}:CodeSystem:finger-joint"
SNOMED = "http://snomed.info/sct"
UCUM = "http://unitsofmeasure.org"
CATEGORY_SYSTEM = "http://terminology.hl7.org/CodeSystem/observation-category"
ABSENT_SYSTEM = "http://terminology.hl7.org/CodeSystem/data-absent-reason"
_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_URL, FHIR_BASE)

#: SNOMED CT body structures of the fingers (the thumb is not modelled).
FINGER_SITES: dict[str, tuple[str, str]] = {
    "index": ("83738005", "Index finger structure"),
    "middle": ("65531009", "Middle finger structure"),
    "ring": ("82002001", "Ring finger structure"),
    "pinky": ("12406000", "Little finger structure"),
}
#: Joint codings: (system, code, display); ab/adduction happens at the MCP.
JOINT_SITES: dict[str, tuple[str, str, str]] = {
    "mcp": (SNOMED, "70420003", "Metacarpophalangeal joint structure"),
    "pip": (JOINT_SYSTEM, "pip", "Proximal interphalangeal joint of finger"),
    "dip": (JOINT_SYSTEM, "dip", "Distal interphalangeal joint of finger"),
    "abd": (SNOMED, "70420003", "Metacarpophalangeal joint structure"),
}
#: Observation codes in CODE_SYSTEM: (code, display).
MEASURES: dict[str, tuple[str, str]] = {
    "mcp": ("mcp-flexion-arom", "MCP flexion/extension active range of motion"),
    "pip": ("pip-flexion-arom", "PIP flexion/extension active range of motion"),
    "dip": ("dip-flexion-arom", "DIP flexion/extension active range of motion (derived: 2/3 PIP)"),
    "abd": ("mcp-abduction-arom", "MCP abduction/adduction active range of motion"),
    "tam": ("total-active-motion", "Total active motion of a finger (ASSH)"),
    "mark": ("session-mark", "Event marked during the session"),
}
#: How a note names each kind of gap (server.timeline.GAP_KINDS).
GAP_WORDS = {"lost": "link lost", "skipped": "not estimated", "failed": "estimate failed"}
COMPONENTS = {"min": "Most extended angle (extension negative)",
              "max": "Most flexed angle (flexion positive)"}


def _urn(*parts: str) -> str:
    return f"urn:uuid:{uuid.uuid5(_NAMESPACE, '/'.join(parts))}"


def _degrees(value: float) -> dict[str, Any]:
    return {"value": value, "unit": "deg", "system": UCUM, "code": "deg"}


def _value(target: dict[str, Any], value: float | None) -> None:
    """valueQuantity in degrees, or a dataAbsentReason when there is no value."""
    if value is None:
        target["dataAbsentReason"] = {"coding": [{"system": ABSENT_SYSTEM, "code": "unknown"}]}
    else:
        target["valueQuantity"] = _degrees(value)


def _when(data: SessionData, seconds: float = 0.0) -> str:
    return (data.started_at + timedelta(seconds=seconds)).isoformat().replace("+00:00", "Z")


def timeline_note(data: SessionData) -> str:
    """The session's time without poses per kind of gap, and its disturbed time, in words."""
    line = data.timeline
    parts = []
    for kind, words in GAP_WORDS.items():
        spans = [g for g in line.gaps if g.kind == kind]
        if spans:
            total = sum(g.t_end - g.t_start for g in spans)
            parts.append(f"{total:.1f} s {words} ({len(spans)} stretch"
                         f"{'es' if len(spans) > 1 else ''})")
    flagged = status_runs(line.times, line.row_status, ("disturbed", "misfit"), "disturbed",
                          line.dt)
    if flagged:
        parts.append(f"{sum(g.t_end - g.t_start for g in flagged):.1f} s magnetically "
                     "disturbed")
    duration = line.n_slots * line.dt
    return (f"Session of {duration:.1f} s; " + ("without poses or flagged: " + "; ".join(parts)
            if parts else "no gap") + ".")


def _observation(data: SessionData, patient: str, finger: str, measure: str,
                 value: float | None) -> dict[str, Any]:
    code, display = MEASURES[measure]
    site, site_name = FINGER_SITES[finger]
    body = [{"system": SNOMED, "code": site, "display": site_name}]
    text = f"{data.hand.capitalize()} {site_name.removesuffix(' structure').lower()}"
    if measure in JOINT_SITES:
        system, joint_code, joint_name = JOINT_SITES[measure]
        body.append({"system": system, "code": joint_code, "display": joint_name})
        text += f", {measure.upper() if measure != 'abd' else 'MCP'} joint"
    resource: dict[str, Any] = {
        "resourceType": "Observation",
        "status": "final" if data.which == "final" else "preliminary",
        "category": [{"coding": [{"system": CATEGORY_SYSTEM, "code": "exam", "display": "Exam"}]}],
        "code": {"coding": [{"system": CODE_SYSTEM, "code": code, "display": display}],
                 "text": f"{text}: {display}"},
        "subject": {"reference": patient, "display": data.patient_name},
        "effectiveDateTime": _when(data),
        "bodySite": {"coding": body, "text": text},
        "note": [{"text": f"MagHand session {data.session_id}, {data.which} poses; "
                          f"{SIGN_CONVENTION}."}, {"text": timeline_note(data)}],
    }
    _value(resource, value)
    return resource


def to_fhir(data: SessionData, report: Mapping[str, Any]) -> dict[str, Any]:
    """The FHIR R4 Bundle (a JSON-ready dict) of the session's report (server.reports)."""
    if report.get("session_id") != data.session_id or "fingers" not in report:
        raise InputError("report", f"not the report of session {data.session_id!r} "
                         "(expected server.reports.session_report of the same session)")
    patient = _urn("patient", data.patient_id)
    person: dict[str, Any] = {
        "resourceType": "Patient",
        "identifier": [{"system": f"{FHIR_BASE}:patient-id", "value": data.patient_id}]}
    if data.patient_name:
        person["name"] = [{"text": data.patient_name}]
    entries: list[dict[str, Any]] = [{"fullUrl": patient, "resource": person}]
    for finger, entry in report["fingers"].items():
        for joint, values in entry["joints"].items():
            obs = _observation(data, patient, finger, joint, values["arc"])
            obs["component"] = []
            for key, display in COMPONENTS.items():
                component: dict[str, Any] = {"code": {"coding": [
                    {"system": CODE_SYSTEM, "code": key, "display": display}]}}
                _value(component, values[key])
                obs["component"].append(component)
            entries.append({"fullUrl": _urn(data.session_id, finger, joint), "resource": obs})
        tam = _observation(data, patient, finger, "tam", entry["tam"]["value"])
        if entry["tam"]["grade"] is not None:
            tam["interpretation"] = [{"text": f"ASSH grade {entry['tam']['grade']} "
                                              f"({entry['tam']['percent_of_normal']} % of "
                                              f"{entry['tam']['normal']:g}°)"}]
        entries.append({"fullUrl": _urn(data.session_id, finger, "tam"), "resource": tam})
    for number, mark in enumerate(data.marks):
        code, display = MEASURES["mark"]
        entries.append({"fullUrl": _urn(data.session_id, "mark", str(number)), "resource": {
            "resourceType": "Observation",
            "status": "final",
            "code": {"coding": [{"system": CODE_SYSTEM, "code": code, "display": display}],
                     "text": display},
            "subject": {"reference": patient, "display": data.patient_name},
            "effectiveDateTime": _when(data, mark.t),
            "valueString": mark.label,
            "note": [{"text": f"MagHand session {data.session_id}, {mark.t:.3f} s from its "
                              "first frame"}]}})
    return {
        "resourceType": "Bundle",
        "identifier": {"system": f"{FHIR_BASE}:session-id", "value": data.session_id},
        "type": "collection",
        "entry": entries,
    }
