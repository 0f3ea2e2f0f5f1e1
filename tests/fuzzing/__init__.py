"""The invariant of issue 12, "bad input never costs data", as checks that the Hypothesis
tests (tests/estimator/test_fuzz_readers.py) and the coverage-guided fuzzer (bench/fuzz.py)
share, with the valid seed files both start from.

For every input, a reader returns a sound result or raises InputError whose message starts
with the file's path; the command line exits 0 with complete outputs or exits 2 with one line
naming the file or option. Neither raises anything else, hangs, changes an input file or
leaves a partial output behind. A check returns a Violation (what broke, and where) instead
of raising, so that a fuzzer can count and keep going.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import io
import json
import math
import os
import pickle
import resource
import select
import signal
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import numpy as np
from hypothesis import strategies as st

from estimator.calibration.gesture import FitCalibration, load_fit
from estimator.calibration.iron import IronCalibration, load_iron
from estimator.cli import main as cli_main
from estimator.errors import InputError
from estimator.io import Poses, Recording, read_poses, read_recording, write_recording
from estimator.io.csvtable import read_table
from estimator.jsonfile import read_json
from estimator.rig import DEFAULT_RIG_PATH, FINGERS, Rig, default_rig, load_rig
from estimator.simulate import SimulationOptions, make_motion, simulate

#: A reader gets this long for one small file (it takes milliseconds).
READ_LIMIT_S = 2.0
#: A command gets this long on the fuzzers' small inputs (estimate ≈ 0.1 s, calibrate fit ≈ 2 s).
CLI_LIMIT_S = 20.0
ROOT = Path(__file__).resolve().parents[2]


class Hang(BaseException):
    """Raised by time_limit; a BaseException so that no `except Exception` swallows it."""


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise Hang in the main thread after `seconds` of wall time (SIGALRM)."""

    def alarm(signum: int, frame: FrameType | None) -> None:
        raise Hang(f"still running after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def environment(**values: str) -> Iterator[None]:
    """Set environment variables for the block only."""
    before = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in before.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@dataclass(frozen=True)
class Violation:
    """One broken promise: which target, what kind, the details, and the innermost project
    frame (or the message's shape) that tells distinct failures apart."""

    target: str
    kind: str  # exception, hang, slow, message, exit code, changed input, partial output, ...
    detail: str
    where: str = ""

    @property
    def key(self) -> str:
        """Same key, same failure: for counting distinct findings."""
        return f"{self.target}|{self.kind}|{self.where}"

    def __str__(self) -> str:
        at = f" at {self.where}" if self.where else ""
        return f"[{self.target}] {self.kind}{at}: {self.detail}"


def innermost_frame(tb: TracebackType | None) -> str:
    """'estimator/x.py:12 func' of the deepest traceback frame inside this project."""
    where = ""
    for frame in traceback.extract_tb(tb):
        path = Path(frame.filename)
        if ROOT in path.parents and "tests" not in path.relative_to(ROOT).parts[:1]:
            where = f"{path.relative_to(ROOT)}:{frame.lineno} {frame.name}"
    return where


def exception_violation(target: str, exc: BaseException) -> Violation:
    detail = f"{type(exc).__name__}: {str(exc)[:300]}"
    where = f"{type(exc).__name__} {innermost_frame(exc.__traceback__)}"
    return Violation(target, "exception", detail, where)


# --- seeds: small valid files of every kind ------------------------------------------------

SENSOR_IDS = ["s0", "s1", "s2", "s3"]
FINGER_NAMES = list(FINGERS)


def seed_rig() -> dict[str, Any]:
    """The example rig of docs/formats.md as parsed JSON."""
    data: dict[str, Any] = json.loads(DEFAULT_RIG_PATH.read_text(encoding="utf-8"))
    return data


def seed_iron() -> dict[str, Any]:
    """An iron calibration of the example rig's sensors."""
    return {"method": "ellipsoid", "field_uT": 48.0,
            "sensors": {sid: {"offset_uT": [10.0 * i, -5.0, 2.5],
                              "soft_iron_inv": [[1.01, 0.0, 0.002], [0.0, 0.99, 0.0],
                                                [0.002, 0.0, 1.0]]}
                        for i, sid in enumerate(SENSOR_IDS)},
            "missing_sensors": []}


def seed_fit() -> dict[str, Any]:
    """A fit calibration of the example rig (no background, unit gain, caliper hand)."""
    rig = seed_rig()
    return {"version": 1, "method": "selfcal", "noise_uT": 0.3, "residual_uT": 0.4,
            "sensor_background": "uniform", "gain": 1.0, "background_H_uT": [0.0, 0.0, 0.0],
            "earth_field_world_uT": [20.0, 0.0, -43.0],
            "sensors": {sid: {"background_uT": [0.0, 0.0, 0.0],
                              "position_mm": rig["sensors"][i]["position_mm"]}
                        for i, sid in enumerate(SENSOR_IDS)},
            "fingers": {name: {**dims, "magnet_offset_mm": [0.0, 0.0, 0.0]}
                        for name, dims in rig["fingers"].items()}}


def seed_table(frames: int = 4, quaternions: bool = True) -> list[list[str]]:
    """A recording of the example rig's sensors as rows of cells (header first)."""
    header = ["t", *[f"{sid}_{a}" for sid in SENSOR_IDS for a in "xyz"]]
    if quaternions:
        header += ["qw", "qx", "qy", "qz"]
    rows = [header]
    for f in range(frames):
        cells = [f"{0.02 * f:.5f}", *[f"{100.0 - 7.5 * i + f:.5f}" for i in range(12)]]
        if quaternions:
            cells += ["0.9659258", "0.0000000", "0.0000000", "0.2588190"]
        rows.append(cells)
    return rows


def seed_pose_table(frames: int = 4) -> list[list[str]]:
    """A pose file of two fingers as rows of cells (header first)."""
    header = ["t", *[f"{f}_{j}" for f in ("index", "middle") for j in ("mcp", "pip", "dip", "abd")]]
    return [header, *[[f"{0.02 * f:.4f}", *[f"{5.0 * j + f:.4f}" for j in range(8)]]
                      for f in range(frames)]]


def csv_text(rows: list[list[str]], sep: str = ",", newline: str = "\n") -> str:
    return "".join(sep.join(row) + newline for row in rows)


def json_bytes(data: Any) -> bytes:
    return (json.dumps(data, indent=2) + "\n").encode("utf-8")


@cache
def simulated_takes() -> dict[str, bytes]:
    """Recordings the command line accepts, made once per process: a short test take with IMU
    (`rec`), a figure-eight (`figure8`) and a fitting gesture (`gesture`), as file bytes."""
    rig = default_rig()
    takes = {
        "rec": simulate(rig, make_motion("individual", 50.0, 0.3),
                        SimulationOptions(noise_ut=0.3, earth_field_ut=40.0, imu=True, seed=1)),
        "figure8": simulate(rig, make_motion("figure8", 50.0, 2.0),
                            SimulationOptions(noise_ut=0.3, earth_field_ut=48.0,
                                              hard_iron_ut=20.0, orientation="figure8", seed=2)),
        "gesture": simulate(rig, make_motion("gesture", 20.0, 8.0),
                            SimulationOptions(noise_ut=0.3, seed=3)),
    }
    out: dict[str, bytes] = {}
    with _scratch() as folder:
        for name, sim in takes.items():
            write_recording(folder / f"{name}.csv", sim.recording)
            out[name] = (folder / f"{name}.csv").read_bytes()
    return out


@contextlib.contextmanager
def _scratch() -> Iterator[Path]:
    import tempfile

    with tempfile.TemporaryDirectory(prefix="maghand-fuzz-") as name:
        yield Path(name)


def seed_files() -> dict[str, bytes]:
    """Every input slot of the command line and its valid content."""
    return {"rig": json_bytes(seed_rig()), "iron": json_bytes(seed_iron()),
            "fit": json_bytes(seed_fit()), **simulated_takes()}


SLOT_NAMES = {"rig": "rig.json", "iron": "iron.json", "fit": "fit.json", "rec": "rec.csv",
              "figure8": "figure8.csv", "gesture": "gesture.csv"}


def write_workspace(folder: Path, overrides: dict[str, bytes] | None = None) -> dict[str, Path]:
    """The seed files (some replaced by `overrides`) in `folder`; slot → path."""
    contents = {**seed_files(), **(overrides or {})}
    paths = {}
    for slot, name in SLOT_NAMES.items():
        paths[slot] = folder / name
        paths[slot].write_bytes(contents[slot])
    return paths


# --- strategies: valid files damaged the ways real files get damaged ---------------------

#: JSON text that stands where a value was: wrong types, extreme numbers, deep nesting.
#: JSON values that break readers: wrong types, extreme numbers, odd strings (plain lists:
#: bench/fuzz.py's structure-aware mutator draws from them too).
JSON_TOKENS = ["NaN", "Infinity", "-Infinity", "1e999", "-1e999", "1e308", "-1e308", "0", "-0", "-1",
               "-1e-9", "1e-320", "true", "false", "null", '""', '"x"', '"\\u0000"', '"é µT ☃"',
               '"\\ud800"', "[]", "{}", "[1, 2]", "[1, 2, 3, 4]", '["1", "2", "3"]', "[[1, 2, 3]]",
               "[true, false, true]", "[1e308, 1e308, 1e308]", "[NaN, 0, 0]", '{"a": 1}']
#: Cells that break numeric tables.
CELL_TOKENS = ["", " ", "nan", "NaN", "inf", "-inf", "Infinity", "1e999", "-1e999", "1e308",
               "-1e308", "1e200", "-1e200", "1e-200", "1e-400", "-0", "0", "-1", "1_0", "0x1F",
               "1,5", "1;5", '"', '"1"', '"1', "\x00", "é", "µT", "１", "١٢", "+", "-", ".",
               "1.2.3", "1e", "\ufeff1", "\n", "\r", "1 2"]

#: JSON text that stands where a value was: the tokens, huge integers, deep nesting, any value.
RAW_JSON_VALUES = st.one_of(
    st.sampled_from(JSON_TOKENS),
    st.integers(min_value=310, max_value=5000).map(lambda n: "9" * n),  # huge integer literal
    st.integers(min_value=2, max_value=3000).map(lambda d: "[" * d + "1" + "]" * d),
    st.integers(min_value=2, max_value=3000).map(lambda d: '{"a": ' * d + "1" + "}" * d),
    st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
                 lambda inner: st.lists(inner, max_size=4)
                 | st.dictionaries(st.text(max_size=6), inner, max_size=3),
                 max_leaves=8).map(json.dumps),
)
KEYS = st.sampled_from(["hand", "fingers", "sensors", "magnet", "magnets_on", "id", "position_mm",
                        "rotation", "range_uT", "offset_uT", "soft_iron_inv", "gain",
                        "background_uT", "scale", "method", "missing_sensors", "index", "s0"]) \
    | st.text(max_size=6)

#: What a cell of a CSV file may hold instead of a number.
CELLS = st.one_of(
    st.sampled_from(CELL_TOKENS),
    st.floats().map(repr),
    st.integers().map(str),
    st.text(max_size=6),
)
BOM = b"\xef\xbb\xbf"
#: An integer literal too large for a float (JSON has no limit; Python's float() has).
HUGE = "1" + "0" * 400


@st.composite
def byte_damage(draw: st.DrawFn, data: bytes) -> bytes:
    """The file's bytes as saved, copied or cut short: often untouched."""
    how = draw(st.sampled_from(["none", "none", "none", "bom", "truncate", "insert", "replace",
                                "utf16", "latin1", "nul", "crlf", "cr"]))
    at = draw(st.integers(min_value=0, max_value=len(data)))
    if how == "bom":
        return BOM + data
    if how == "truncate":
        return data[:at]
    if how == "insert":
        return data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
    if how == "replace" and data:
        return data[:at] + draw(st.binary(min_size=1, max_size=1)) + data[at + 1:]
    if how == "utf16":
        return data.decode("utf-8", "surrogatepass").encode("utf-16", "surrogatepass")
    if how == "latin1":
        return data.replace(b"0", b"\xb5", 1)
    if how == "nul":
        return data[:at] + b"\x00" + data[at:]
    if how == "crlf":
        return data.replace(b"\n", b"\r\n")
    if how == "cr":
        return data.replace(b"\n", b"\r")
    return data


def with_raw(doc: Any, path: tuple[str | int, ...], raw: str) -> bytes:
    """The document as JSON with the value at `path` replaced by the raw text `raw` (which
    json.dumps cannot write: a 400-digit integer, deep nesting)."""
    doc = copy.deepcopy(doc)
    container = doc
    for key in path[:-1]:
        container = container[key]
    container[path[-1]] = "@@raw@@"
    return json.dumps(doc).replace('"@@raw@@"', raw).encode()


def slots_of(value: Any) -> list[tuple[Any, Any]]:
    """Every (container, key or index) in a parsed JSON document."""
    out: list[tuple[Any, Any]] = []
    if isinstance(value, dict):
        for key, item in value.items():
            out.append((value, key))
            out.extend(slots_of(item))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out.append((value, i))
            out.extend(slots_of(item))
    return out


@st.composite
def mutated_json(draw: st.DrawFn, seed: dict[str, Any]) -> bytes:
    """A valid JSON document with 1-3 values replaced, keys deleted or added, then maybe
    damaged as bytes."""
    doc = copy.deepcopy(seed)
    raw: dict[str, str] = {}
    whole = None
    for i in range(draw(st.integers(min_value=1, max_value=3))):
        token = f"@@{i}@@"
        raw[json.dumps(token)] = draw(RAW_JSON_VALUES)
        slots = slots_of(doc)
        op = draw(st.sampled_from(["replace", "replace", "delete", "add", "root"]))
        if op == "root" or not slots:
            whole = raw[json.dumps(token)]
            break
        container, key = draw(st.sampled_from(slots))
        if op == "delete":
            del container[key]
        elif op == "add" and isinstance(container, dict):
            container[draw(KEYS)] = token
        elif op == "add":
            container.append(token)
        else:
            container[key] = token
    text = whole if whole is not None else json.dumps(doc, indent=draw(st.sampled_from([None, 2])))
    for token, value in raw.items():
        text = text.replace(token, value)
    return draw(byte_damage(text.encode("utf-8", "surrogatepass")))


@st.composite
def mutated_csv(draw: st.DrawFn, seed: list[list[str]]) -> bytes:
    """A valid table (header first) with 1-4 cells, rows or columns changed, written with a
    separator and line ending that may not be ',' and '\\n', then maybe damaged as bytes."""
    rows = [list(row) for row in seed]
    for _ in range(draw(st.integers(min_value=1, max_value=4))):
        op = draw(st.sampled_from(["cell", "cell", "cell", "header", "drop_row", "dup_row",
                                   "short_row", "long_row", "blank", "drop_col", "swap_rows",
                                   "quaternion"]))
        r = draw(st.integers(min_value=1, max_value=max(1, len(rows) - 1)))
        c = draw(st.integers(min_value=0, max_value=len(rows[0]) - 1))
        if op == "cell" and r < len(rows) and c < len(rows[r]):
            rows[r][c] = draw(CELLS)
        elif op == "header":
            rows[0][c] = draw(st.sampled_from([rows[0][0], rows[0][c].upper(), rows[0][c] + " ",
                                               "\ufeff" + rows[0][c], "", "qw", "t"]) | CELLS)
        elif op == "drop_row" and len(rows) > 1:
            del rows[min(r, len(rows) - 1)]
        elif op == "dup_row" and r < len(rows):
            rows.insert(r, list(rows[r]))
        elif op == "short_row" and r < len(rows):
            rows[r] = rows[r][:c]
        elif op == "long_row" and r < len(rows):
            rows[r] = [*rows[r], draw(CELLS)]
        elif op == "blank":
            rows.insert(r, [draw(st.sampled_from(["", " ", "\t"]))])
        elif op == "drop_col":
            rows = [row[:c] + row[c + 1:] for row in rows]
        elif op == "swap_rows" and len(rows) > 2:
            rows[1], rows[-1] = rows[-1], rows[1]
        elif op == "quaternion" and r < len(rows) and "qw" in rows[0]:
            q = rows[0].index("qw")
            rows[r][q:q + 4] = [repr(draw(st.floats(allow_nan=False, allow_infinity=False)))
                                for _ in range(4)]
    sep = draw(st.sampled_from([",", ",", ",", ";", "\t"]))
    text = csv_text(rows, sep, draw(st.sampled_from(["\n", "\n", "\r\n", "\r"])))
    return draw(byte_damage(text.encode("utf-8", "surrogatepass")))



# --- readers ----------------------------------------------------------------------------------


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


# --- the command line -------------------------------------------------------------------------


#: placeholder → (path, kind) of a command's outputs
Outputs = dict[str, tuple[Path, str]]


@dataclass(frozen=True)
class Command:
    """An argv template ({slot} = a workspace file, {out}... = an output) and how to check
    each output of a successful run."""

    argv: tuple[str, ...]
    outputs: dict[str, str]  # placeholder → kind (poses, recording, truth, iron, fit, rig)
    limit_s: float = CLI_LIMIT_S


COMMANDS: dict[str, Command] = {
    "estimate": Command(("estimate", "{rec}", "--rig", "{rig}", "--iron", "{iron}", "--fit",
                         "{fit}", "-o", "{out}", "--quiet"), {"out": "poses"}),
    "calibrate_iron": Command(("calibrate", "iron", "{figure8}", "--rig", "{rig}", "-o", "{out}",
                               "--min-coverage", "0", "--quiet"), {"out": "iron"}),
    "calibrate_fit": Command(("calibrate", "fit", "{gesture}", "--rig", "{rig}", "-o", "{out}",
                              "--quiet"), {"out": "fit"}),
    "simulate": Command(("simulate", "--rig", "{rig}", "--duration", "0.2", "-o", "{out}",
                         "--truth", "{truth}", "--measured-rig", "{measured}", "--true-iron",
                         "{true_iron}"),
                        {"out": "recording", "truth": "truth", "measured": "rig",
                         "true_iron": "iron"}),
}


def command_argv(folder: Path, files: dict[str, Path], template: tuple[str, ...] | list[str],
                 extra: list[str] | None = None,
                 outputs: dict[str, Path] | None = None) -> list[str]:
    """Fill a template: {slot} → a workspace file, any other {name} → folder/out-name (or the
    path given in `outputs`)."""
    argv = []
    for token in [*template, *(extra or [])]:
        if token.startswith("{") and token.endswith("}"):
            name = token[1:-1]
            if outputs and name in outputs:
                token = str(outputs[name])
            elif name in files:
                token = str(files[name])
            else:
                token = str(folder / f"out-{name}{'.json' if name in ('measured', 'true_iron') else '.csv'}")
        argv.append(token)
    return argv


def _snapshot(folder: Path) -> dict[str, str]:
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def check_cli(argv: list[str], folder: Path, outputs: Outputs | None = None,
              target: str = "cli", limit_s: float = CLI_LIMIT_S,
              rec_path: Path | None = None) -> Violation | None:
    """Run `maghand argv` in-process with every file it may touch inside `folder` and check
    the invariant. `outputs` (placeholder → (path, kind)) are checked for completeness after
    exit 0; without it only the rest of the invariant is checked. Files in `folder` before the
    run are inputs: none may change (unless argv names it only as an output), and after a
    failure no new file may remain. The command runs in `folder`, so that relative paths land
    there too."""
    before = _snapshot(folder)
    stderr = io.StringIO()
    argparse_exit = False
    try:
        with (time_limit(limit_s), environment(MAGHAND_NO_PROGRESS="1"), contextlib.chdir(folder),
              contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO())):
            code: object = cli_main(argv)
    except SystemExit as exc:  # argparse: usage and a message
        code, argparse_exit = exc.code, True
    except Hang as exc:
        return Violation(target, "hang", f"{exc}; argv {argv}")
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # any other exception is the bug looked for
        return exception_violation(target, exc)
    after = _snapshot(folder)
    changed = [p for p, digest in before.items()
               if after.get(p) != digest and not _named_only_as_output(p, argv)]
    if changed:
        return Violation(target, "changed input", f"{', '.join(changed)} changed (exit {code}); "
                         f"argv {argv}", _role(changed[0], argv))
    lines = stderr.getvalue().strip().split("\n")  # line breaks a terminal shows
    if code == 0:
        if argparse_exit or outputs is None:
            return None
        for name, (path, kind) in outputs.items():
            try:
                OUTPUT_CHECKS[kind](path, outputs, rec_path)
            except Exception as exc:  # an unreadable output is the finding
                return Violation(target, "incomplete output", f"exit 0 but {name} ({path}): "
                                 f"{type(exc).__name__}: {str(exc)[:200]}; argv {argv}", kind)
        return None
    if code != 2:
        return Violation(target, "exit code", f"exit {code!r}; stderr {lines[-3:]}; argv {argv}",
                         str(code))
    new = sorted(set(after) - set(before))
    if new:
        return Violation(target, "partial output", f"exit 2 left {', '.join(new)} behind "
                         f"(stderr {lines[-1:] if lines else []}); argv {argv}",
                         _role(new[0], argv))
    if argparse_exit:
        if not lines or not (lines[-1].startswith("maghand") and ": error: " in lines[-1]):
            return Violation(target, "message", f"argparse said {lines[-2:]}", "argparse")
        return None
    if len(lines) != 1 or not lines[0].startswith("maghand: error: "):
        return Violation(target, "message", f"stderr is not one 'maghand: error:' line: "
                         f"{lines[:4]}; argv {argv}", f"{len(lines)} lines")
    if not _names_file_or_option(lines[0], argv, folder):
        return Violation(target, "message", f"names no file or option: {lines[0]!r}; argv {argv}",
                         lines[0].split(": ")[2][:30] if lines[0].count(": ") > 1 else "")
    return None


#: Options whose value the command writes.
OUTPUT_OPTIONS = ("-o", "--output", "--truth", "--measured-rig", "--true-iron")


def _named_only_as_output(path: str, argv: list[str]) -> bool:
    """The file is given only as the value of output options: overwriting it was asked for."""
    named = [i for i, token in enumerate(argv)
             if token == path or any(token == f"{o}={path}" for o in OUTPUT_OPTIONS)]
    return bool(named) and all(argv[i] != path or (i and argv[i - 1] in OUTPUT_OPTIONS)
                               for i in named)


def _role(path: str, argv: list[str]) -> str:
    """The option that gave this path ('--rig'), or 'positional'/'derived'."""
    for i, token in enumerate(argv):
        if token == path:
            return argv[i - 1] if i and argv[i - 1].startswith("-") else "positional"
    return "derived"


#: the short options of the command line, with the long name its messages use
SHORT_OPTIONS = {"-o": "--output"}


def _names_file_or_option(line: str, argv: list[str], folder: Path) -> bool:
    text = line.removeprefix("maghand: error: ")
    if str(folder) in text:
        return True
    for token in argv:
        if token.startswith("--") and (token in text or token[2:].replace("-", "_") in text):
            return True
        if token and not token.startswith("-") and text.startswith(f"{token}: "):
            return True  # a file named as given, relative or not
        if token in SHORT_OPTIONS and text.startswith(f"{SHORT_OPTIONS[token]}: "):
            return True  # -o given, --output named
    return False


def _check_poses(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    """Complete poses: readable, one row per frame of the recording estimated."""
    poses = read_poses(path)
    if rec_path is not None and poses.t.size != read_recording(rec_path).n_frames:
        raise AssertionError(f"{poses.t.size} pose rows for "
                             f"{read_recording(rec_path).n_frames} frames")


def _check_recording(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    """A complete simulation: the recording and its true poses, frame for frame."""
    truth = outputs.get("truth", (path.with_name(path.stem + ".truth.csv"), "truth"))[0]
    rec, poses = read_recording(path), read_poses(truth)
    if rec.n_frames != poses.t.size:
        raise AssertionError(f"{rec.n_frames} frames, {poses.t.size} true poses")


def _check_truth(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    read_poses(path)


def _check_iron(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    load_iron(path)


def _check_fit(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    load_fit(path, SENSOR_IDS, [])


def _check_rig(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    load_rig(path)


OUTPUT_CHECKS: dict[str, Callable[[Path, Outputs, Path | None], None]] = {
    "poses": _check_poses, "recording": _check_recording, "truth": _check_truth,
    "iron": _check_iron, "fit": _check_fit, "rig": _check_rig,
}


def run_command(name: str, folder: Path, files: dict[str, Path], extra: list[str] | None = None,
                outputs: dict[str, Path] | None = None) -> Violation | None:
    """Run one of COMMANDS in a workspace (`files` from write_workspace) and check it."""
    command = COMMANDS[name]
    argv = command_argv(folder, files, command.argv, extra, outputs)
    filled = {}
    for placeholder, kind in command.outputs.items():
        path = (outputs or {}).get(placeholder) or Path(
            command_argv(folder, files, ["{" + placeholder + "}"])[0])
        filled[placeholder] = (path, kind)
    rec = files["rec"] if name == "estimate" else None
    if outputs and rec is not None and any(p == rec for p in outputs.values()):
        rec = None  # the output is the recording itself: only its readability is checked
    return check_cli(argv, folder, filled, name, command.limit_s, rec)


# --- isolation: a forked child with a memory cap, for inputs that may blow up ----------------


def isolated(fn: Callable[[], Violation | None], target: str, limit_s: float,
             memory_bytes: int = 3 << 30) -> Violation | None:
    """fn() in a forked child whose address space may grow by `memory_bytes` at most and that
    is killed after limit_s + 5 s; a child that dies or is killed is a Violation too."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        code = 0
        try:
            os.close(read_end)
            status = Path("/proc/self/status").read_text()
            used = int(status.split("VmSize:")[1].split()[0]) * 1024
            resource.setrlimit(resource.RLIMIT_AS, (used + memory_bytes, used + memory_bytes))
            result = fn()
            with os.fdopen(write_end, "wb") as out:
                pickle.dump(result, out)
        except BaseException:  # the parent reports a silent child
            code = 70
        os._exit(code)
    os.close(write_end)
    chunks: list[bytes] = []
    deadline = time.monotonic() + limit_s + 5.0
    with os.fdopen(read_end, "rb") as pipe:
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return Violation(target, "hang", f"killed after {limit_s + 5:g} s")
            ready, _, _ = select.select([pipe], [], [], remaining)
            if ready:
                chunk = os.read(pipe.fileno(), 1 << 16)
                if not chunk:
                    break
                chunks.append(chunk)
    _, wait_status = os.waitpid(pid, 0)
    if not chunks:
        return Violation(target, "crash", f"the child ended with status {wait_status} and no answer")
    answer: Violation | None = pickle.loads(b"".join(chunks))
    return answer


