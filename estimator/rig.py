"""The rig: hand dimensions, sensor layout and magnets (docs/formats.md), in SI units.

`Rig` is immutable; `load_rig` / `rig_from_dict` validate a rig file once, with messages that
name the file and key, and `Rig.to_dict` writes it back in the file's units (mm).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError
from estimator.jsonfile import read_json

FINGERS: tuple[str, ...] = ("index", "middle", "ring", "pinky")
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Finger:
    """One finger: MCP joint centre (m, hand frame), bone lengths l1, l2, l3 (m), the
    magnet's mounting offset (m) from the fingertip point in the distal bone's frame (along,
    lateral, dorsal; kinematics.distal_frame), and its axis' tilt on the ring (rad, towards the
    lateral and the dorsal side; kinematics.tilted_axis)."""

    name: str
    mcp: tuple[float, float, float]
    bones: tuple[float, float, float]
    magnet_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    magnet_tilt: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class Sensor:
    """One magnetometer: position (m), axes as matrix columns, saturation range (µT or None)."""

    id: str
    position: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                        (0.0, 0.0, 1.0))
    range_ut: float | None = None

    @property
    def rotation_matrix(self) -> FloatArray:
        return np.array(self.rotation, dtype=float)


@dataclass(frozen=True)
class Magnet:
    """The fingertip magnet: an axially magnetised cylinder (m, T)."""

    length: float = 0.015
    diameter: float = 0.005
    remanence: float = 1.29
    polarity: int = 1


@dataclass(frozen=True)
class Rig:
    """Everything the physical model needs to know about one hand and its bracket."""

    hand: str
    fingers: dict[str, Finger]
    sensors: tuple[Sensor, ...]
    magnet: Magnet
    magnets_on: tuple[str, ...]
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def sensor_ids(self) -> list[str]:
        return [s.id for s in self.sensors]

    @property
    def sensor_rotations(self) -> dict[str, FloatArray]:
        """Per sensor id, its rotation matrix (columns: its axes in the hand frame)."""
        return {s.id: s.rotation_matrix for s in self.sensors}

    def sensor_index(self, sensor_id: str) -> int:
        return self.sensor_ids.index(sensor_id)

    def with_sensors(self, ids: list[str]) -> Rig:
        """A rig that keeps only the named sensors, in the given order."""
        by_id = {s.id: s for s in self.sensors}
        return replace(self, sensors=tuple(by_id[i] for i in ids))

    def to_dict(self) -> dict[str, Any]:
        """The rig file's JSON structure, in mm."""
        out: dict[str, Any] = dict(self.extra)
        out["hand"] = self.hand
        out["fingers"] = {}
        for f in self.fingers.values():
            dims: dict[str, list[float]] = {"mcp_mm": [_mm(v) for v in f.mcp],
                                            "bones_mm": [_mm(v) for v in f.bones]}
            if any(f.magnet_offset):
                dims["magnet_offset_mm"] = [_mm(v) for v in f.magnet_offset]
            if any(f.magnet_tilt):
                dims["magnet_tilt_deg"] = tilt_deg(f.magnet_tilt)
            out["fingers"][f.name] = dims
        sensors = []
        for s in self.sensors:
            entry: dict[str, Any] = {"id": s.id, "position_mm": [_mm(v) for v in s.position]}
            if not np.allclose(s.rotation_matrix, np.eye(3)):
                entry["rotation"] = [list(r) for r in s.rotation]
            if s.range_ut is not None:
                entry["range_uT"] = s.range_ut
            sensors.append(entry)
        out["sensors"] = sensors
        out["magnet"] = {
            "length_mm": _mm(self.magnet.length),
            "diameter_mm": _mm(self.magnet.diameter),
            "remanence_T": self.magnet.remanence,
            "polarity": self.magnet.polarity,
        }
        out["magnets_on"] = list(self.magnets_on)
        return out


def _mm(metres: float) -> float:
    return round(metres * 1000.0, 6)


DEFAULT_RIG_PATH = Path(__file__).parent / "data" / "default_rig.json"


#: plausibility bounds (docs/formats.md: never a silent guess): a finger bone is at most 120 mm, a
#: joint centre or sensor within 300 mm of the bracket, a fingertip magnet at most 30 mm long
#: and no permanent magnet's remanence above 2 T
MAX_BONE_MM = 120.0
MAX_POSITION_MM = 300.0
MAX_MAGNET_MM = 30.0
MAX_REMANENCE_T = 2.0


def default_rig() -> Rig:
    """The example rig of docs/formats.md: four fingers, four sensors in a row."""
    return load_rig(DEFAULT_RIG_PATH)


def load_rig(path: str | Path) -> Rig:
    """Read and validate a rig file; raises InputError naming the file and key."""
    return rig_from_dict(read_json(path, "rig file"), str(path))


def check_finger_mm(mcp_mm: Sequence[float], bones_mm: Sequence[float], key: str,
                    source: str) -> None:
    """A finger's MCP centre and bones (mm) within what a hand can be (MAX_POSITION_MM,
    MAX_BONE_MM), else InputError naming the coordinate or bone under `key`."""
    for i, v in enumerate(mcp_mm):
        if abs(v) > MAX_POSITION_MM:
            raise InputError(source, f"key '{key}.mcp_mm[{i}]' must be within "
                             f"±{MAX_POSITION_MM:g} mm of the bracket, not {v:g}")
    for i, v in enumerate(bones_mm):
        if not 0 < v <= MAX_BONE_MM:
            raise InputError(source, f"key '{key}.bones_mm[{i}]': {v:g} mm is outside the "
                             f"0–{MAX_BONE_MM:g} mm a finger bone can be")


def rig_from_dict(data: Any, source: str = "rig") -> Rig:
    """Validate a rig given as parsed JSON (mm, docs/formats.md) and convert it to SI."""
    if not isinstance(data, dict):
        raise InputError(source, "a rig must be a JSON object")
    hand = data.get("hand", "right")
    if hand not in ("right", "left"):
        raise InputError(source, f"key 'hand' must be 'right' or 'left', not {hand!r}")

    fingers_raw = _require(data, "fingers", dict, source)
    fingers: dict[str, Finger] = {}
    for name, entry in fingers_raw.items():
        key = f"fingers.{name}"
        if name not in FINGERS:
            raise InputError(source, f"unknown finger '{name}' (expected one of {', '.join(FINGERS)})")
        if not isinstance(entry, dict):
            raise InputError(source, f"key '{key}' must be an object")
        mcp = _vector(entry.get("mcp_mm"), f"{key}.mcp_mm", source)
        bones = _vector(entry.get("bones_mm"), f"{key}.bones_mm", source)
        check_finger_mm(mcp, bones, key, source)
        offset = (0.0, 0.0, 0.0)
        if "magnet_offset_mm" in entry:
            offset = _vector(entry["magnet_offset_mm"], f"{key}.magnet_offset_mm", source)
            if max(abs(v) for v in offset) > 30.0:
                raise InputError(source, f"key '{key}.magnet_offset_mm' must be within ±30 mm")
        tilt = read_tilt_deg(entry, key, source)
        fingers[name] = Finger(name, _si(mcp), _si(bones), _si(offset), tilt)
    fingers = {n: fingers[n] for n in FINGERS if n in fingers}

    sensors_raw = _require(data, "sensors", list, source)
    if not sensors_raw:
        raise InputError(source, "key 'sensors' must list at least one sensor")
    sensors: list[Sensor] = []
    for i, entry in enumerate(sensors_raw):
        sensors.append(_sensor(entry, f"sensors[{i}]", source))
    ids = [s.id for s in sensors]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise InputError(source, f"key 'sensors': duplicate sensor id {dup[0]!r}")

    # never a silent guess: the magnet and who wears it decide every field the model predicts
    magnet = _magnet(_require(data, "magnet", dict, source), source)
    magnets_on = _require(data, "magnets_on", list, source)
    if not magnets_on:
        raise InputError(source, "key 'magnets_on' must name at least one finger")
    if not isinstance(magnets_on, list) or not all(isinstance(m, str) for m in magnets_on):
        raise InputError(source, "key 'magnets_on' must be a list of finger names")
    for m in magnets_on:
        if m not in fingers:
            raise InputError(source, f"key 'magnets_on' names '{m}', which is not in 'fingers'")
    known = {"hand", "fingers", "sensors", "magnet", "magnets_on"}
    extra = {k: v for k, v in data.items() if k not in known}
    for k, v in extra.items():
        if not _finite(v):  # kept and written back with the rig: JSON has no NaN or infinity
            raise InputError(source, f"key '{k}' holds a number that is not finite or too large")
    ordered_on = tuple(n for n in FINGERS if n in magnets_on)
    return Rig(hand, fingers, tuple(sensors), magnet, ordered_on, extra)


def _finite(value: Any) -> bool:
    """No NaN, infinity or number past a float's range anywhere in a parsed JSON value."""
    if isinstance(value, int | float):
        try:
            return math.isfinite(float(value))
        except OverflowError:
            return False
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    return True


def _require(data: dict[str, Any], key: str, kind: type, source: str) -> Any:
    if key not in data:
        raise InputError(source, f"missing key '{key}'")
    value = data[key]
    if not isinstance(value, kind):
        raise InputError(source, f"key '{key}' must be a JSON {'object' if kind is dict else 'list'}")
    return value


def _number(value: Any, key: str, source: str) -> float:
    if not isinstance(value, bool) and isinstance(value, int | float):
        try:
            number = float(value)  # an integer of hundreds of digits does not fit
        except OverflowError:
            number = math.inf
        if math.isfinite(number):
            return number
    shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:37] + "..."
    raise InputError(source, f"key '{key}' must be a finite number, not {shown}")


def _vector(value: Any, key: str, source: str) -> tuple[float, float, float]:
    if value is None:
        raise InputError(source, f"missing key '{key}'")
    if not isinstance(value, list) or len(value) != 3:
        raise InputError(source, f"key '{key}' must be a list of three numbers")
    x, y, z = (_number(v, key, source) for v in value)
    return (x, y, z)


#: the largest magnet tilt a rig or fit file may give (degrees)
MAX_TILT_DEG = 30.0


def tilt_deg(tilt: tuple[float, float]) -> list[float]:
    """A magnet tilt (rad) as the files write it: degrees, lateral then dorsal."""
    return [round(math.degrees(v), 3) for v in tilt]


def read_tilt_deg(entry: dict[str, Any], key: str, source: str) -> tuple[float, float]:
    """The optional 'magnet_tilt_deg' [lateral, dorsal] of a finger entry, in rad."""
    if "magnet_tilt_deg" not in entry:
        return (0.0, 0.0)
    raw = entry["magnet_tilt_deg"]
    if not isinstance(raw, list) or len(raw) != 2 or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in raw):
        raise InputError(source, f"key '{key}.magnet_tilt_deg' must be two numbers "
                         "(lateral, dorsal degrees)")
    if max(abs(v) for v in raw) > MAX_TILT_DEG:
        raise InputError(source, f"key '{key}.magnet_tilt_deg' must be within "
                         f"±{MAX_TILT_DEG:g}°")
    return (math.radians(raw[0]), math.radians(raw[1]))


def _si(mm: tuple[float, float, float]) -> tuple[float, float, float]:
    return (mm[0] / 1000.0, mm[1] / 1000.0, mm[2] / 1000.0)


def _sensor(entry: Any, key: str, source: str) -> Sensor:
    if not isinstance(entry, dict):
        raise InputError(source, f"key '{key}' must be an object")
    sid = entry.get("id")
    if not isinstance(sid, str) or not sid or not sid.replace("-", "").replace("_", "").isalnum():
        raise InputError(source, f"key '{key}.id' must be a non-empty name of letters, digits, - or _")
    position_mm = _vector(entry.get("position_mm"), f"{key}.position_mm", source)
    if max(abs(v) for v in position_mm) > MAX_POSITION_MM:
        raise InputError(source, f"key '{key}.position_mm' must be within ±{MAX_POSITION_MM:g} mm")
    position = _si(position_mm)
    rotation = entry.get("rotation")
    rot: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                    (0.0, 0.0, 1.0))
    if rotation is not None:
        if not isinstance(rotation, list) or len(rotation) != 3:
            raise InputError(source, f"key '{key}.rotation' must be a 3×3 matrix")
        rot = tuple(_vector(row, f"{key}.rotation", source) for row in rotation)
        matrix = np.array(rot)
        if not np.allclose(matrix.T @ matrix, np.eye(3), atol=1e-3) or np.linalg.det(matrix) < 0:
            raise InputError(source, f"key '{key}.rotation' is not a proper rotation matrix")
    range_ut = entry.get("range_uT")
    if range_ut is not None:
        range_ut = _number(range_ut, f"{key}.range_uT", source)
        if range_ut <= 0:
            raise InputError(source, f"key '{key}.range_uT' must be positive")
    return Sensor(sid, position, rot, range_ut)


def _magnet(entry: Any, source: str) -> Magnet:
    if not isinstance(entry, dict):
        raise InputError(source, "key 'magnet' must be an object")
    defaults = Magnet()
    length = _number(entry.get("length_mm", defaults.length * 1000), "magnet.length_mm", source)
    diameter = _number(entry.get("diameter_mm", defaults.diameter * 1000),
                       "magnet.diameter_mm", source)
    remanence = _number(entry.get("remanence_T", defaults.remanence), "magnet.remanence_T", source)
    polarity = entry.get("polarity", 1)
    if not (0 < length <= MAX_MAGNET_MM and 0 < diameter <= MAX_MAGNET_MM):
        raise InputError(source, "keys 'magnet.length_mm' and 'magnet.diameter_mm' must be "
                         f"between 0 and {MAX_MAGNET_MM:g} mm")
    if not 0 < remanence <= MAX_REMANENCE_T:
        raise InputError(source, f"key 'magnet.remanence_T' must be between 0 and "
                         f"{MAX_REMANENCE_T:g} T (NdFeB reaches about 1.45 T), not {remanence:g}")
    if polarity not in (1, -1) or isinstance(polarity, bool):
        raise InputError(source, f"key 'magnet.polarity' must be 1 or -1, not {polarity!r}")
    return Magnet(length / 1000.0, diameter / 1000.0, remanence, int(polarity))
