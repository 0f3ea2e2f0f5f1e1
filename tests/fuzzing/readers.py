"""The readers: each reader of the project by name, its seed file, and check_reader, the
invariant for one file: a sound result (result_problem) or InputError naming the file on one
line; nothing else raised, no hang, the file unchanged."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from estimator.calibration.gesture import FitCalibration, load_fit
from estimator.calibration.iron import IronCalibration, load_iron
from estimator.errors import InputError
from estimator.io import Poses, Recording, read_poses, read_recording
from estimator.io.csvtable import read_table
from estimator.jsonfile import read_json
from estimator.rig import Rig, default_rig, load_rig
from tests.fuzzing.base import Hang, Violation, exception_violation, time_limit
from tests.fuzzing.seeds import (
    FINGER_NAMES,
    SENSOR_IDS,
    csv_text,
    json_bytes,
    seed_fit,
    seed_iron,
    seed_pose_table,
    seed_rig,
    seed_table,
)

#: A reader gets this long for one small file (it takes milliseconds).
READ_LIMIT_S = 2.0


def _readers() -> dict[str, Callable[[Path], object]]:
    rig = default_rig()
    return {
        "read_table": lambda p: read_table(p, ["t"]),
        "read_recording": lambda p: read_recording(p),
        "read_recording_rig": lambda p: read_recording(p, rig),
        "read_poses": read_poses,
        "load_rig": load_rig,
        "load_iron": lambda p: load_iron(p, SENSOR_IDS),
        "load_fit": lambda p: load_fit(p, SENSOR_IDS, FINGER_NAMES),
        "read_json": lambda p: read_json(p, "JSON file"),
    }


READERS = _readers()
#: The seed content of each reader's file.
READER_SEEDS: dict[str, Callable[[], bytes]] = {
    "read_table": lambda: csv_text(seed_table()).encode(),
    "read_recording": lambda: csv_text(seed_table()).encode(),
    "read_recording_rig": lambda: csv_text(seed_table()).encode(),
    "read_poses": lambda: csv_text(seed_pose_table()).encode(),
    "load_rig": lambda: json_bytes(seed_rig()),
    "load_iron": lambda: json_bytes(seed_iron()),
    "load_fit": lambda: json_bytes(seed_fit()),
    "read_json": lambda: json_bytes(seed_fit()),
}


def _finite_or_nan(a: Any) -> bool:
    arr = np.asarray(a, dtype=float)
    return not np.any(np.isinf(arr))


def result_problem(result: object) -> str:
    """What is unsound in a reader's result ('' when nothing): readers promise finite numbers
    (NaN only for empty cells), increasing time and unit quaternions."""
    if isinstance(result, Recording):
        t = result.t
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
            return "time is not finite and increasing"
        if not _finite_or_nan(result.raw):
            return "readings hold inf"
        if result.raw.shape != (t.size, len(result.sensor_ids), 3):
            return f"readings have shape {result.raw.shape}"
        if result.quaternions is not None:
            q = result.quaternions
            norms = np.linalg.norm(q[np.all(np.isfinite(q), axis=1)], axis=1)
            if q.shape != (t.size, 4) or not np.allclose(norms, 1.0, atol=1e-6):
                bad = q[np.all(np.isfinite(q), axis=1)][~np.isclose(norms, 1.0, atol=1e-6)]
                return f"quaternions are not unit length: {bad[:1].tolist()}"
    elif isinstance(result, Poses):
        if not (np.all(np.isfinite(result.t)) and np.all(np.diff(result.t) > 0)):
            return "time is not finite and increasing"
        if not _finite_or_nan(result.angles):
            return "angles hold inf"
    elif isinstance(result, Rig):
        try:
            numbers = _numbers(result.to_dict())
        except Exception as exc:  # the rig cannot be written back
            return f"Rig.to_dict fails: {type(exc).__name__}: {exc}"
        if not all(math.isfinite(v) for v in numbers):
            return "rig holds a non-finite number"
    elif isinstance(result, IronCalibration):
        for sid, s in result.sensors.items():
            if not (np.all(np.isfinite(s.offset_ut)) and np.all(np.isfinite(s.soft_iron_inv))):
                return f"sensor {sid!r} holds a non-finite number"
    elif isinstance(result, FitCalibration):
        arrays = [result.background_h_ut, *result.sensor_background_ut.values(),
                  *result.sensor_scale.values()]
        if result.earth_field_world_ut is not None:
            arrays.append(result.earth_field_world_ut)
        if not (math.isfinite(result.gain) and all(np.all(np.isfinite(a)) for a in arrays)):
            return "fit holds a non-finite number"
    elif isinstance(result, tuple) and len(result) == 2:  # read_table
        header, values = result
        if not (values.ndim == 2 and values.shape[1] == len(header) and _finite_or_nan(values)):
            return "table holds inf or has the wrong shape"
    return ""


def _numbers(value: Any) -> list[float]:
    if isinstance(value, bool):
        return []
    if isinstance(value, int | float):
        return [float(value)]
    if isinstance(value, dict):
        return [v for item in value.values() for v in _numbers(item)]
    if isinstance(value, list | tuple):
        return [v for item in value for v in _numbers(item)]
    return []


def check_reader(name: str, path: Path, limit_s: float = READ_LIMIT_S) -> Violation | None:
    """Run reader `name` on the file at `path` and check the invariant."""
    before = path.read_bytes()
    start = time.perf_counter()
    result: object = None
    try:
        with time_limit(limit_s):
            result = READERS[name](path)
    except InputError as exc:
        message = str(exc)
        if not message.startswith(f"{path}: "):
            return Violation(name, "message", f"does not start with the path: {message[:300]!r}",
                             "no path")
        if "\n" in message or "\r" in message:
            return Violation(name, "message", f"spans lines: {message[:300]!r}", "line break")
    except Hang as exc:
        return Violation(name, "hang", str(exc))
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:  # any other exception is the bug looked for
        return exception_violation(name, exc)
    elapsed = time.perf_counter() - start
    if elapsed > limit_s:
        return Violation(name, "slow", f"took {elapsed:.2f} s")
    if path.read_bytes() != before:
        return Violation(name, "changed input", "the reader changed its file")
    if result is not None:
        problem = result_problem(result)
        if problem:
            return Violation(name, "unsound result", problem, problem.split(":")[0])
    return None
