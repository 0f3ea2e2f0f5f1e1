"""Reference values for finger range of motion, in one place, with their sources.

Sign convention (docs/conventions.md): flexion positive, extension / hyperextension negative, degrees.

Sources:
- AAOS: American Academy of Orthopaedic Surgeons, *Joint Motion: Method of Measuring and
  Recording*, Chicago 1965 (reprinted by the British Orthopaedic Association), finger table:
  MCP flexion 90° and hyperextension 45°, PIP flexion 100° and extension 0°, DIP flexion 90°
  and hyperextension 10°. The AAOS gives no degrees for finger ab/adduction at the MCP.
- ASSH TAM: American Society for Surgery of the Hand, Committee on Tendon Injuries
  (Kleinert H.E., Verdan C., "Report of the Committee on Tendon Injuries", J Hand Surg Am
  8(5 Pt 2):794–798, 1983): total active motion = (MCP + PIP + DIP flexion) − (MCP + PIP +
  DIP extension deficits); a normal finger ≈ 260° (MCP 85° + PIP 110° + DIP 65°), graded
  against the normal: excellent = normal, good > 75 %, fair > 50 %, poor < 50 % (we take
  the bounds as inclusive: excellent ≥ 100 %, good ≥ 75 %, fair ≥ 50 %).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JointNormal:
    """Normal active range of one joint (degrees): the most extended and most flexed angle."""

    extension: float
    flexion: float
    source: str

    @property
    def arc(self) -> float:
        return self.flexion - self.extension


AAOS = "AAOS, Joint Motion: Method of Measuring and Recording (1965)"
ASSH = ("ASSH Committee on Tendon Injuries, total active motion (Kleinert & Verdan, "
        "J Hand Surg Am 8:794, 1983)")

#: Per joint (mcp, pip, dip) of the fingers index to little; ab/adduction has no AAOS value.
JOINT_NORMALS: dict[str, JointNormal] = {
    "mcp": JointNormal(-45.0, 90.0, AAOS),
    "pip": JointNormal(0.0, 100.0, AAOS),
    "dip": JointNormal(-10.0, 90.0, AAOS),
}

#: The normal TAM of a finger (degrees) and the ASSH grades as fractions of it (lower bounds).
TAM_NORMAL = 260.0
TAM_GRADES: tuple[tuple[str, float], ...] = (("excellent", 1.0), ("good", 0.75), ("fair", 0.5),
                                             ("poor", 0.0))


def tam_grade(tam: float, normal: float = TAM_NORMAL) -> str:
    """The ASSH grade of a TAM (degrees): excellent ≥ normal, good ≥ 75 %, fair ≥ 50 %, poor."""
    share = tam / normal
    return next(name for name, floor in TAM_GRADES if share >= floor)
