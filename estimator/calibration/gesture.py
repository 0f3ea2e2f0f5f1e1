"""The fitting gesture (MCP-90°): segmentation, checks, the fit file it produces, and the
fit's corrected rig (its backgrounds are applied by estimator.frontend).

The gesture: hand still, fingers straight for about 2 s, then the magnet-wearing fingers bend
at the knuckles to about 90° (PIP and DIP straight) and back, twice. From it come the static
background field and the rig corrections (estimator.calibration.selfcal).

fit.json keys (version 1):
- "method": "selfcal" (rig self-calibration) or "thesis" (per-sensor, per-axis scale factors,
  caliper rig, gain 1); "noise_uT": σ of the gesture's readings;
- "gain": common factor on the magnets' field (effective remanence × sensor gain);
- "background_H_uT": the uniform background (earth) field in the hand frame while still;
- "earth_field_world_uT" (only when the gesture had IMU quaternions): the same field in the world;
- "sensors": {id: {"background_uT": [x, y, z], "scale": [x, y, z], "position_mm": [x, y, z]}}
  — the background in each sensor's axes, (method "thesis" only) the factors applied to its
  background-free readings, and (method "selfcal") its corrected position in the hand frame;
- "sensor_background": "uniform" (R_nᵀ background_H: one finger) or "rest" (several fingers:
  each sensor's rest reading minus the fitted model's open hand);
- "fingers": {name: {"mcp_mm": [...], "bones_mm": [...], "magnet_offset_mm": [...],
  "magnet_tilt_deg": [lateral, dorsal] (when not 0)}} — the corrected hand dimensions, magnet
  mounting offsets and magnet axis tilts (as in the rig file);
- "identifiability": {parameter: {"value", "sd", "prior_sd"}}; "residual_uT";
- "segments": {"rest": [t0, t1], "bends": [[t0, t1], ...]};
- "live" (optional; a self-calibration from a gesture and a tendon glide, several fingers):
  {"source", "gain", "sensors", "fingers"} — the rig refined on the glide, which the live
  estimator runs on (estimator.calibration.live_rig); its keys mean what the fit's own do;
- "alternatives" (optional; four fingers on four sensors with a tendon glide): a list of
  {"source", "gain", "sensors", "fingers"}, other rigs that fit the recordings, whose estimates
  the offline estimate takes the median of with the fit's own (estimator.consensus).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError
from estimator.io.recording import check_field_ut
from estimator.jsonfile import number_array, read_json_object
from estimator.kinematics import axis_tilt
from estimator.model import Geometry, magnet_axes
from estimator.rig import Finger, Rig, check_finger_mm, read_tilt_deg, tilt_deg

FloatArray = NDArray[np.float64]

FIT_VERSION = 1  # the fit.json layout this program writes and reads
#: the keys of fit.json's "live" object: what the glide-refined rig changes
LIVE_KEYS = ("gain", "sensors", "fingers")
MIN_REST_S = 1.0
MAX_REST_SPREAD_UT = 3.0  # sd of a sensor's readings while the hand should be still


@dataclass(frozen=True)
class Segments:
    """Frame ranges (half-open) of the rest phase and of each bend (flexion and extension)."""

    rest: tuple[int, int]
    bends: list[tuple[int, int]]


def segment_gesture(t: FloatArray, y: FloatArray, usable: NDArray[np.bool_],
                    source: str) -> Segments:
    """Find the rest phase and the bends from the change of the readings (F, N, 3) against
    the first frames; a bad take raises InputError with the reason."""
    ok: NDArray[np.bool_] = np.all(usable, axis=-1)
    n0 = max(5, int(np.searchsorted(t, t[0] + 0.5)))
    base = np.nanmedian(np.where(ok[:n0, :, None], y[:n0], np.nan), axis=0)
    change = np.nanmean(np.linalg.norm(np.where(ok[..., None], y - base, np.nan), axis=-1), axis=1)
    change = np.nan_to_num(change, nan=0.0)
    peak = float(np.max(change))
    if peak < 5.0:
        raise InputError(source, "no flexion found: the readings hardly change (did the fingers "
                         "with magnets bend?)")
    moving = change > 0.2 * peak
    # the end of the rest phase: the change leaves what noise gives (σ per axis from the
    # first half second's frame-to-frame steps, which a slow turn of the hand does not raise;
    # 0.8 µT already averages 1.3 µT of change, and its peaks passed a fixed 2 µT)
    steps = np.diff(np.where(ok[:n0, :, None], y[:n0], np.nan), axis=0)
    sigma = float(1.4826 * np.nanmedian(np.abs(steps)) / np.sqrt(2.0)) if n0 > 1 else 0.0
    first = int(np.argmax(change > max(2.0, 4.0 * np.nan_to_num(sigma), 0.02 * peak)))
    rest = (0, first)
    if t[first] - t[0] < MIN_REST_S:
        raise InputError(source, f"the hand was still for only {t[first] - t[0]:.1f} s at the "
                         f"start; hold it still with straight fingers for about 2 s")
    spread = np.nanstd(np.where(ok[:first, :, None], y[:first], np.nan), axis=0)
    if np.nanmax(spread) > MAX_REST_SPREAD_UT:
        raise InputError(source, f"the hand moved during the rest phase (readings varied by "
                             f"{np.nanmax(spread):.1f} µT); keep the hand still")
    high = change > 0.5 * peak
    bends: list[tuple[int, int]] = []
    i = first
    while i < len(change):
        if high[i]:
            j = i
            while j < len(change) and moving[j]:
                j += 1
            start = i
            while start > first and moving[start - 1]:
                start -= 1
            bends.append((start, j))
            i = j
        else:
            i += 1
    return Segments(rest, bends)


@dataclass(frozen=True)
class FitCalibration:
    """What estimate needs from the gesture (see the module docstring for the file keys)."""

    gain: float
    background_h_ut: FloatArray
    sensor_background_ut: dict[str, FloatArray]
    fingers: dict[str, Finger]  # the corrected dimensions (SI, as in the rig)
    earth_field_world_ut: FloatArray | None
    extra: dict[str, Any]
    method: str = "selfcal"
    sensor_scale: dict[str, FloatArray] = field(default_factory=dict)
    sensor_positions: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # m
    sensor_background: str = "uniform"  # or "rest": anchored at each sensor's rest reading
    live: FitCalibration | None = None  # the rig refined on the tendon glide, for live use
    #: other rigs the recordings could not tell apart, for the offline median
    alternatives: tuple[FitCalibration, ...] = ()

    def for_live(self) -> FitCalibration:
        """What the live estimator runs on: the glide-refined fit where there is one
        (estimator.calibration.live_rig), else this fit."""
        return self.live or self

    def to_dict(self) -> dict[str, Any]:
        sensors: dict[str, dict[str, list[float]]] = {
            sid: {"background_uT": [round(float(v), 4) for v in b]}
            for sid, b in self.sensor_background_ut.items()}
        for sid, scale in self.sensor_scale.items():
            sensors[sid]["scale"] = [round(float(v), 6) for v in scale]
        for sid, position in self.sensor_positions.items():
            sensors[sid]["position_mm"] = _mm(position)
        out: dict[str, Any] = {"version": FIT_VERSION, "method": self.method, **self.extra,
                               "sensor_background": self.sensor_background,
                               "gain": round(self.gain, 6),
                               "background_H_uT": [round(float(v), 4) for v in self.background_h_ut],
                               "sensors": sensors,
                               "fingers": {name: _finger_entry(f)
                                           for name, f in self.fingers.items()}}
        if self.earth_field_world_ut is not None:
            out["earth_field_world_uT"] = [round(float(v), 4) for v in self.earth_field_world_ut]
        if self.live is not None:
            out["live"] = self.live._nested("live_source")
        if self.alternatives:
            out["alternatives"] = [a._nested("alternative_source") for a in self.alternatives]
        return out

    def _nested(self, about: str) -> dict[str, Any]:
        """This fit as a "live" or "alternatives" entry: its source and the keys it changes."""
        full = replace(self, live=None, alternatives=()).to_dict()
        return {"source": self.extra.get(about, ""), **{key: full[key] for key in LIVE_KEYS}}


def _finger_entry(f: Finger) -> dict[str, list[float]]:
    entry = {"mcp_mm": _mm(f.mcp), "bones_mm": _mm(f.bones),
             "magnet_offset_mm": _mm(f.magnet_offset)}
    if any(f.magnet_tilt):
        entry["magnet_tilt_deg"] = tilt_deg(f.magnet_tilt)
    return entry


def _mm(metres: tuple[float, float, float]) -> list[float]:
    return [round(1e3 * v, 3) for v in metres]


def save_fit(path: str | Path, fit: FitCalibration) -> None:
    Path(path).write_text(json.dumps(fit.to_dict(), indent=2) + "\n", encoding="utf-8")


def load_fit(path: str | Path, sensor_ids: list[str], fingers: list[str]) -> FitCalibration:
    """Read a fit file; every named sensor needs a background, every finger is optional."""
    return fit_from_dict(read_json_object(path, "fit calibration"), str(path), sensor_ids, fingers)


def fit_from_dict(data: dict[str, Any], source: str, sensor_ids: list[str],
                  fingers: list[str]) -> FitCalibration:
    """Validate a fit calibration given as parsed JSON (see load_fit)."""
    version = data.get("version")
    if version != FIT_VERSION or isinstance(version, bool):
        raise InputError(source, f"key 'version' must be {FIT_VERSION} (this program's fit "
                         f"files), not {version!r}" if version is not None
                         else "missing key 'version': not a fit calibration of this program")
    gain = data.get("gain", 1.0)
    if not isinstance(gain, int | float) or isinstance(gain, bool) or not 0.2 < gain < 5:
        raise InputError(source, "key 'gain' must be a number between 0.2 and 5")
    background = number_array(data.get("background_H_uT"), (3,), "background_H_uT", source)
    check_field_ut(background, "background_H_uT", source)
    sensors_raw = data.get("sensors")
    if not isinstance(sensors_raw, dict):
        raise InputError(source, "key 'sensors' must be an object with one entry per sensor")
    backgrounds: dict[str, FloatArray] = {}
    scales: dict[str, FloatArray] = {}
    positions: dict[str, tuple[float, float, float]] = {}
    for sid in sensor_ids:
        entry = sensors_raw.get(sid)
        if not isinstance(entry, dict):
            raise InputError(source, f"no background for sensor '{sid}' in key 'sensors'")
        backgrounds[sid] = number_array(entry.get("background_uT"), (3,),
                                        f"sensors.{sid}.background_uT", source)
        check_field_ut(backgrounds[sid], f"sensors.{sid}.background_uT", source)
        if "scale" in entry:
            scales[sid] = number_array(entry["scale"], (3,), f"sensors.{sid}.scale", source)
            if np.any(scales[sid] <= 0.1) or np.any(scales[sid] >= 10):
                raise InputError(source, f"key 'sensors.{sid}.scale' must hold factors "
                                 "between 0.1 and 10")
        if "position_mm" in entry:
            pos = number_array(entry["position_mm"], (3,), f"sensors.{sid}.position_mm", source)
            if np.any(np.abs(pos) > 500):
                raise InputError(source, f"key 'sensors.{sid}.position_mm' must be within "
                                 "±500 mm")
            positions[sid] = (pos[0] / 1e3, pos[1] / 1e3, pos[2] / 1e3)
    fingers_raw = data.get("fingers", {})
    if not isinstance(fingers_raw, dict):
        raise InputError(source, "key 'fingers' must be an object")
    dims: dict[str, Finger] = {}
    for name in fingers:
        if name in fingers_raw:
            entry = fingers_raw[name]
            if not isinstance(entry, dict):
                raise InputError(source, f"key 'fingers.{name}' must be an object")
            mcp = number_array(entry.get("mcp_mm"), (3,), f"fingers.{name}.mcp_mm", source)
            bones = number_array(entry.get("bones_mm"), (3,), f"fingers.{name}.bones_mm", source)
            check_finger_mm(mcp.tolist(), bones.tolist(), f"fingers.{name}", source)
            offset = np.zeros(3)
            if "magnet_offset_mm" in entry:
                offset = number_array(entry["magnet_offset_mm"], (3,),
                                      f"fingers.{name}.magnet_offset_mm", source)
                if np.any(np.abs(offset) > 30):
                    raise InputError(source, f"key 'fingers.{name}.magnet_offset_mm' must be "
                                     "within ±30 mm")
            tilt = read_tilt_deg(entry, f"fingers.{name}", source)
            mcp, bones, offset = mcp / 1e3, bones / 1e3, offset / 1e3
            dims[name] = Finger(name, (mcp[0], mcp[1], mcp[2]), (bones[0], bones[1], bones[2]),
                                (offset[0], offset[1], offset[2]), tilt)
    earth = data.get("earth_field_world_uT")
    world = number_array(earth, (3,), "earth_field_world_uT", source) if earth is not None else None
    method = data.get("method", "selfcal")
    if method not in ("selfcal", "thesis"):
        raise InputError(source, f"key 'method' must be 'selfcal' or 'thesis', not {method!r}")
    anchoring = data.get("sensor_background", "uniform")
    if anchoring not in ("uniform", "rest"):
        raise InputError(source, "key 'sensor_background' must be 'uniform' or 'rest', not "
                         f"{anchoring!r}")
    kept = {k: data[k] for k in ("noise_uT", "residual_uT") if isinstance(data.get(k), int | float)}
    fit = FitCalibration(float(gain), background, backgrounds, dims, world, kept, method, scales,
                         positions, anchoring)

    def nested(entry: object, key: str, about: str) -> FitCalibration:
        # a nested rig differs from the fit only in these keys: read as a fit of its own
        if not isinstance(entry, dict) or any(k not in entry for k in LIVE_KEYS):
            raise InputError(source, f"key '{key}' must be an object with keys "
                             f"{', '.join(LIVE_KEYS)}")
        inner = {**{k: v for k, v in data.items() if k not in ("live", "alternatives")},
                 **{k: entry[k] for k in LIVE_KEYS}}
        parsed = fit_from_dict(inner, f"{source}, key '{key}'", sensor_ids, fingers)
        return replace(parsed, extra={**parsed.extra, about: str(entry.get("source", ""))})

    if "live" in data:
        fit = replace(fit, live=nested(data["live"], "live", "live_source"))
    others = data.get("alternatives", [])
    if not isinstance(others, list):
        raise InputError(source, "key 'alternatives' must be a list of objects")
    return replace(fit, alternatives=tuple(nested(entry, f"alternatives[{i}]", "alternative_source")
                                           for i, entry in enumerate(others)))


def fingers_of(geom: Geometry) -> dict[str, Finger]:
    """The hand dimensions and magnet offsets (SI) of a corrected geometry, as a fit keeps
    them: the inverse of apply_fit_to_rig for the fingers."""
    tilt = axis_tilt(magnet_axes(geom))
    return {name: Finger(name, triple(geom.mcp[i]), triple(geom.bones[i]),
                         triple(geom.magnet_offset[i]), (float(tilt[i, 0]), float(tilt[i, 1])))
            for i, name in enumerate(geom.fingers)}


def triple(v: FloatArray) -> tuple[float, float, float]:
    """A 3-vector as the plain floats the rig's and the fit's records hold."""
    return (float(v[0]), float(v[1]), float(v[2]))


def apply_fit_to_rig(rig: Rig, fit: FitCalibration) -> Rig:
    """The rig with the fitted hand dimensions and sensor positions, and the gain folded
    into the remanence."""
    fingers = dict(rig.fingers)
    fingers.update({name: f for name, f in fit.fingers.items() if name in fingers})
    magnet = replace(rig.magnet, remanence=rig.magnet.remanence * fit.gain)
    sensors = tuple(replace(s, position=fit.sensor_positions.get(s.id, s.position))
                    for s in rig.sensors)
    return replace(rig, fingers=fingers, magnet=magnet, sensors=sensors)
