"""The seeds: small valid files of every kind (rig, iron and fit calibrations, recordings,
poses) that the Hypothesis strategies and the coverage-guided fuzzer both start from, and a
workspace of them for the command line."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

from estimator.io import write_recording
from estimator.rig import DEFAULT_RIG_PATH, FINGERS, default_rig
from estimator.simulate import SimulationOptions, make_motion, simulate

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
