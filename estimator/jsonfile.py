"""Reading the project's JSON files (rig, iron, fit) with messages that name file and key."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError

FloatArray = NDArray[np.float64]
#: no rig, iron or fit file comes near this; a larger one is not one of them
MAX_JSON_BYTES = 10_000_000


def read_json(path: str | Path, what: str) -> Any:
    """The parsed content of a JSON file; `what` names it in the error ("rig file", ...)."""
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(source, f"cannot read {what} ({exc.strerror})") from None
    if len(data) > MAX_JSON_BYTES:
        raise InputError(source, f"{len(data):,} bytes is too large for a {what} "
                         f"(at most {MAX_JSON_BYTES:,})")
    try:
        text = data.decode("utf-8-sig")  # a byte-order mark, as some editors write, is fine
    except UnicodeDecodeError as exc:
        raise InputError(source, f"not a UTF-8 text file (byte {exc.start}): a {what} is "
                         "JSON text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(source, f"not valid JSON (line {exc.lineno}: {exc.msg})") from None
    except RecursionError:
        raise InputError(source, f"not a {what}: its JSON is nested too deeply") from None
    except ValueError as exc:  # an integer of thousands of digits
        raise InputError(source, f"not a {what}: {exc}") from None


def read_json_object(path: str | Path, what: str) -> dict[str, Any]:
    """Like read_json, and the top level must be an object."""
    data = read_json(path, what)
    if not isinstance(data, dict):
        raise InputError(str(path), f"{'an' if what[0] in 'aeiou' else 'a'} {what} must be a "
                         "JSON object")
    return data


def number_array(value: Any, shape: tuple[int, ...], key: str, source: str) -> FloatArray:
    """value as a finite float array of the given shape, else InputError naming the key."""
    if value is None:
        raise InputError(source, f"missing key '{key}'")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        arr = None
    if arr is None or arr.shape != shape or not all(math.isfinite(v) for v in arr.ravel()):
        what = "three numbers" if shape == (3,) else "a 3×3 matrix of numbers"
        raise InputError(source, f"key '{key}' must be {what}")
    return arr
