"""Iron calibration files (docs/formats.md) and their application to raw readings."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError
from estimator.io.recording import MAX_READING_UT, check_field_ut
from estimator.jsonfile import number_array, read_json_object

#: a soft-iron correction stretches or shrinks a reading by at most this factor (a sensor
#: beside a steel screw reaches about 1.5; beyond 5 the file is not an iron calibration)
MAX_SOFT_IRON = 5.0

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SensorIron:
    """Calibrated = soft_iron_inv · (raw − offset); offset in µT."""

    offset_ut: FloatArray
    soft_iron_inv: FloatArray


@dataclass(frozen=True)
class IronCalibration:
    method: str
    field_ut: float
    sensors: dict[str, SensorIron]
    extra: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.extra)
        out.update({
            "method": self.method,
            "field_uT": round(self.field_ut, 6),
            "sensors": {sid: {"offset_uT": [round(float(v), 6) for v in s.offset_ut],
                              "soft_iron_inv": [[round(float(v), 9) for v in row]
                                                for row in s.soft_iron_inv]}
                        for sid, s in self.sensors.items()},
        })
        return out


def save_iron(path: str | Path, cal: IronCalibration) -> None:
    Path(path).write_text(json.dumps(cal.to_dict(), indent=2) + "\n", encoding="utf-8")


def load_iron(path: str | Path, sensor_ids: list[str] | None = None) -> IronCalibration:
    """Read an iron calibration; with sensor_ids, every named sensor must be in it or listed
    under 'missing_sensors' (dead during the figure-eight; its readings are then unusable)."""
    return iron_from_dict(read_json_object(path, "iron calibration"), str(path), sensor_ids)


def iron_from_dict(data: dict[str, Any], source: str = "iron calibration",
                   sensor_ids: list[str] | None = None) -> IronCalibration:
    """Validate an iron calibration given as parsed JSON (see load_iron)."""
    sensors_raw = data.get("sensors")
    if not isinstance(sensors_raw, dict) or not sensors_raw:
        raise InputError(source, "key 'sensors' must be an object with one entry per sensor")
    sensors: dict[str, SensorIron] = {}
    for sid, entry in sensors_raw.items():
        key = f"sensors.{sid}"
        if not isinstance(entry, dict):
            raise InputError(source, f"key '{key}' must be an object")
        offset = number_array(entry.get("offset_uT"), (3,), f"{key}.offset_uT", source)
        check_field_ut(offset, f"{key}.offset_uT", source)
        soft = entry.get("soft_iron_inv", [[1, 0, 0], [0, 1, 0], [0, 0, 1]])
        inv = number_array(soft, (3, 3), f"{key}.soft_iron_inv", source)
        stretch = np.linalg.svd(inv, compute_uv=False)
        if stretch.min() < 1 / MAX_SOFT_IRON or stretch.max() > MAX_SOFT_IRON:
            raise InputError(source, f"key '{key}.soft_iron_inv' stretches the readings by "
                             f"{stretch.min():.3g}–{stretch.max():.3g}: a soft-iron correction "
                             f"stays within 1/{MAX_SOFT_IRON:g}–{MAX_SOFT_IRON:g}")
        sensors[sid] = SensorIron(offset, inv)
    missing = data.get("missing_sensors", [])
    if not isinstance(missing, list) or not all(isinstance(m, str) for m in missing):
        raise InputError(source, "key 'missing_sensors' must be a list of sensor ids")
    for sid in sensor_ids or []:
        if sid not in sensors and sid not in missing:
            raise InputError(source, f"no calibration for sensor '{sid}' in key 'sensors'")
    field = data.get("field_uT", math.nan)
    if not isinstance(field, int | float) or isinstance(field, bool) \
            or not ((isinstance(field, float) and math.isnan(field))
                    or abs(field) <= MAX_READING_UT):
        raise InputError(source, f"key 'field_uT' must be a number within ±{MAX_READING_UT:g} µT")
    method = data.get("method", "unknown")
    extra = {k: v for k, v in data.items() if k not in ("method", "field_uT", "sensors")}
    return IronCalibration(str(method), float(field), sensors, extra)


def apply_iron(raw: FloatArray, valid: NDArray[np.bool_], sensor_ids: list[str],
               cal: IronCalibration, clipped: NDArray[np.int8] | None = None
               ) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.int8]]:
    """Calibrate raw readings (F, N, 3) µT of the named sensors.

    A calibrated axis is usable only where every raw axis it mixes in is usable; a sensor the
    calibration does not hold (listed as missing) is not usable at all. clipped (F, N, 3): +1
    or −1 where a raw axis is at its range (the field there at least or at most the reading),
    else 0; a calibrated axis that mixes in clipped axes, all pushing it the same way, and
    otherwise usable ones is returned as clipped in that direction (its value a bound).
    """
    if clipped is None:
        clipped = np.zeros(raw.shape, dtype=np.int8)
    out = np.empty_like(raw)
    ok = np.empty_like(valid)
    direction = np.zeros(raw.shape, dtype=np.int8)
    for n, sid in enumerate(sensor_ids):
        if sid not in cal.sensors:  # dead during the figure-eight: not calibrated, not used
            out[:, n] = 0.0
            ok[:, n] = False
            continue
        s = cal.sensors[sid]
        known = valid[:, n] | (clipped[:, n] != 0)
        filled = np.where(known, raw[:, n], 0.0)
        out[:, n] = (filled - s.offset_ut) @ s.soft_iron_inv.T
        uses = np.abs(s.soft_iron_inv) > 0  # (3 calibrated, 3 raw)
        ok[:, n] = np.all(valid[:, n, None, :] | ~uses[None], axis=-1)
        # the direction each clipped raw axis pushes each calibrated one: sign(S⁻¹ · clip)
        push = np.sign(s.soft_iron_inv)[None] * clipped[:, n, None, :]  # (F, 3, 3)
        up, down = np.any(push > 0, axis=-1), np.any(push < 0, axis=-1)
        whole = np.all(known[:, None, :] | ~uses[None], axis=-1)
        direction[:, n] = np.where(~ok[:, n] & whole & (up != down), np.where(up, 1, -1), 0)
    return out, ok, direction
