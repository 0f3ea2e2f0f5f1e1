"""Four fingers on four sensors on an independently made glove: sample-real4x8 read on one row.

    .venv/bin/python bench/rows.py [--folder ../shared/data/sample-real4x8] [--bins]

sample-real4x8's bracket holds two rows of four sensors (s0–s3 at x = 0, s4–s7 at x = −25 mm).
Its rig with one row only, and its figure-eight, gesture, tendon glide and test as they are
(the other row's columns ignored), is a 4/4 glove that the project's simulator did not make.
For each row: the test's mean absolute error (°, MCP, PIP, ab/adduction) on each rig of the
fit (the glide's, its alternatives: estimator.calibration.fit) alone, and on their median
(estimator.consensus, what `estimate` does); one of the alternatives is the gesture's fit alone.
With --bins, also each 1 s of the test: every rig's error and RMS residual, and what the truth
does there (which fingers bend): where a rig's wrong branch fits the readings as well as the
truth would, its residual stays at the noise while its error is tens of degrees.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.calibration.iron import IronCalibration
from estimator.calibration.iron_fit import iron_from_figure8
from estimator.io import read_poses, read_recording
from estimator.io.recording import Recording
from estimator.pipeline import estimate_recording
from estimator.rig import Rig, load_rig
from estimator.solver import EstimateOptions

FloatArray = NDArray[np.float64]
SAMPLE = Path(__file__).resolve().parents[2] / "shared" / "data" / "sample-real4x8"
ROWS = {"front (s0–s3)": ["s0", "s1", "s2", "s3"], "back (s4–s7)": ["s4", "s5", "s6", "s7"]}


@dataclass(frozen=True)
class Row:
    """The sample on one row of sensors, calibrated with the gesture and the glide."""

    rig: Rig
    iron: IronCalibration
    fit: FitCalibration  # gesture and glide, with its alternatives (one: the gesture alone)
    test: Recording
    truth: FloatArray  # (F, K, 4) degrees

    def estimate(self, fit: FitCalibration) -> tuple[FloatArray, FloatArray]:
        """The test estimated on fit: absolute error (F, K, 3) degrees over MCP, PIP and
        ab/adduction, and the RMS residual per used reading (F,) µT."""
        result = estimate_recording(self.rig, self.test, EstimateOptions(), iron=self.iron,
                                    fit=fit)
        return np.abs(result.poses().angles - self.truth)[:, :, [0, 1, 3]], result.residual_ut

    def error(self, fit: FitCalibration) -> float:
        """Mean absolute error (°) over MCP, PIP, ab/adduction of the test estimated on fit."""
        return float(np.nanmean(self.estimate(fit)[0]))


def one_row(folder: Path, sensors: list[str]) -> Row:
    """The sample's rig with only `sensors`, its recordings read on them, and its fit."""
    rig = load_rig(folder / "rig.json").with_sensors(sensors)
    iron, _ = iron_from_figure8(read_recording(folder / "figure8.csv", rig), rig)
    fit = calibrate_fit(rig, read_recording(folder / "gesture.csv", rig), iron,
                        glide=read_recording(folder / "glide.csv", rig))
    return Row(rig, iron, fit, read_recording(folder / "test.csv", rig),
               read_poses(folder / "truth.csv").angles)


def bins(row: Row, rigs: list[tuple[str, FitCalibration]]) -> None:
    """Per second of the test: each rig's error (°) / RMS residual (µT), and the truth's
    MCP/PIP (°) of each finger."""
    runs = [row.estimate(fit) for _, fit in rigs]
    rate_hz = 1.0 / float(np.median(np.diff(row.test.t)))
    step = round(rate_hz)
    print("      s  " + "  ".join(f"{label[:11]:>11s}" for label, _ in rigs)
          + "   truth MCP/PIP per finger")
    for start in range(0, row.truth.shape[0], step):
        part = slice(start, start + step)
        cells = [f"{np.nanmean(err[part]):5.1f}/{np.nanmean(res[part]):4.2f}" for err, res in runs]
        truth = row.truth[part].mean(axis=0)
        print(f"    {start / rate_hz:3.0f}  " + "  ".join(f"{c:>11s}" for c in cells) + "   "
              + " ".join(f"{m:3.0f}/{p:3.0f}" for m, p in truth[:, :2]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--folder", type=Path, default=SAMPLE)
    parser.add_argument("--bins", action="store_true",
                        help="also each rig's error and residual per second of the test")
    args = parser.parse_args()
    if not (args.folder / "glide.csv").is_file():
        print(f"bench/rows.py: no sample-real4x8 with a glide.csv at {args.folder}; nothing to do")
        return
    for name, sensors in ROWS.items():
        start = time.perf_counter()
        row = one_row(args.folder, sensors)
        rigs = [("the glide's rig", replace(row.fit, alternatives=()))] + [
            (str(a.extra["alternative_source"]), a) for a in row.fit.alternatives]
        print(f"{name}:")
        for label, fit in rigs:
            print(f"    {label:40s} {row.error(fit):5.2f}°")
        print(f"    {'median of the ' + str(len(rigs)) + ' (estimate)':40s} "
              f"{row.error(row.fit):5.2f}°   ({time.perf_counter() - start:.0f} s)")
        if args.bins:
            bins(row, [*rigs, ("median", row.fit)])


if __name__ == "__main__":
    main()
