"""Latency and error of the live (streaming) estimator, next to the offline pipeline.

    .venv/bin/python bench/live.py [--seeds 0] [--seconds 30] [--no-samples] [--cases 4/8-clinical]

Simulated gloves with issue 3's imperfections (bench/pipeline.py: iron from a figure-eight, a
self-calibration fit from a fitting gesture) for K/N = 4/8, 4/4 and 1/4 (the latter turning,
with IMU quaternions); then ../shared/data/sample-real4x8 and sample-real1 when present
(figure8 → iron, gesture and tendon glide → fit, test scored against truth.csv; the simulated
gloves' fits use a glide too). Each test recording is fed to
`StreamingEstimator.feed` one frame at a time: per-frame latency p50/p95/p99/max (ms, wall
clock; the CPU time of the feeding thread beside it, which other processes on the machine do
not inflate), and the mean absolute error (°) over MCP, PIP, ab/adduction against the
offline `estimate_recording` (smoother, rig refinement) on the same recording; for several
fingers also per phase (how many fingers are bent: each alone, pairs, the fist). The
baselines in the same run: the live estimator without its look-back (the causal filter
alone, estimator.solver.lookback), and with it on the fit's own rig instead of the one refined
on the tendon glide (estimator.calibration.live_rig).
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

from bench.pipeline import make_takes, scenario
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.calibration.iron import IronCalibration
from estimator.calibration.iron_fit import iron_from_figure8
from estimator.io import read_poses, read_recording
from estimator.io.recording import Recording
from estimator.pipeline import estimate_recording
from estimator.rig import Rig, load_rig
from estimator.solver import EstimateOptions
from estimator.streaming import StreamingEstimator

FloatArray = NDArray[np.float64]
SAMPLES = Path(__file__).resolve().parents[2] / "shared" / "data"
GOAL_P95_MS = 3.0


@dataclass(frozen=True)
class Case:
    """A calibrated glove and a test recording with its true angles (F, K, 4) degrees."""

    name: str
    rig: Rig
    iron: IronCalibration | None
    fit: FitCalibration | None
    test: Recording
    truth: FloatArray


@dataclass(frozen=True)
class Run:
    wall_ms: FloatArray  # (F,)
    cpu_ms: FloatArray
    error: FloatArray  # (F, K, 3) degrees, MCP, PIP, ab/ad; NaN where not estimated
    background: str


def simulated(name: str, seed: int, seconds: float) -> Case:
    takes = make_takes(scenario(name), seed, seconds, glide=True)
    sim = takes.test
    return Case(f"{name} seed {seed}", takes.measured_rig, takes.iron,
                takes.glide_fit or takes.fit, sim.recording, sim.truth.angles)


def sample(folder: Path) -> Case:
    rig = load_rig(folder / "rig.json")
    figure8 = read_recording(folder / "figure8.csv", rig)
    iron, _ = iron_from_figure8(figure8, rig)
    glide = folder / "glide.csv"
    fit = calibrate_fit(rig, read_recording(folder / "gesture.csv", rig), iron,
                        glide=read_recording(glide, rig) if glide.is_file() else None)
    return Case(folder.name, rig, iron, fit, read_recording(folder / "test.csv", rig),
                read_poses(folder / "truth.csv").angles)


def live(case: Case, look_back: bool = True, live_rig: bool = True) -> Run:
    """Feed the test recording frame by frame, timing each call; without `live_rig`, on the
    fit's own rig rather than the one refined on the glide (estimator.calibration.live_rig)."""
    rec = case.test
    fit = case.fit if live_rig or case.fit is None else replace(case.fit, live=None)
    est = StreamingEstimator(case.rig, rec.sensor_ids, iron=case.iron, fit=fit,
                             look_back=look_back)
    q = rec.quaternions
    wall, cpu, angles = [], [], []
    for f in range(rec.n_frames):
        w0, c0 = time.perf_counter(), time.thread_time()
        pose = est.feed(float(rec.t[f]), rec.raw[f], None if q is None else q[f])
        wall.append(time.perf_counter() - w0)
        cpu.append(time.thread_time() - c0)
        angles.append(pose.angles_deg)
    error = np.abs(np.array(angles) - case.truth)[:, :, [0, 1, 3]]
    return Run(1e3 * np.array(wall), 1e3 * np.array(cpu), error, est.background)


def offline(case: Case) -> tuple[FloatArray, str, float]:
    """The offline pipeline's error (F, K, 3), its background mode and its seconds."""
    start = time.perf_counter()
    result = estimate_recording(case.rig, case.test, EstimateOptions(), iron=case.iron,
                                fit=case.fit)
    error = np.abs(result.poses().angles - case.truth)[:, :, [0, 1, 3]]
    return error, result.background, time.perf_counter() - start


def errors(e: FloatArray) -> str:
    """'mean MCP PIP abd' (°) over the estimated frames."""
    per = np.nanmean(e.reshape(-1, 3), axis=0)
    return f"{np.nanmean(e):5.2f} {per[0]:5.2f} {per[1]:5.2f} {per[2]:5.2f}"


PHASES = ("open hand", "one finger", "two fingers", "three fingers", "all four")


def phase_rows(truth: FloatArray, live_err: FloatArray, off_err: FloatArray,
               alone_err: FloatArray, own_err: FloatArray) -> list[str]:
    """Mean error live/offline (and the baselines) per phase of the truth: how
    many fingers are bent (MCP or PIP above 10°) — each finger alone, pairs, the fist — over
    every finger of those frames."""
    bent = np.sum(np.any(truth[:, :, :2] > 10.0, axis=2), axis=1)
    rows = []
    for count, label in enumerate(PHASES[:truth.shape[1] + 1]):
        frames = bent == count
        if frames.any():
            rows.append(f"    {label:14s} {int(frames.sum()):5d} frames  live "
                        f"{np.nanmean(live_err[frames]):5.2f}  offline "
                        f"{np.nanmean(off_err[frames]):5.2f}  (without the look-back "
                        f"{np.nanmean(alone_err[frames]):5.2f}, on the fit's own rig "
                        f"{np.nanmean(own_err[frames]):5.2f})")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated test length")
    parser.add_argument("--no-samples", action="store_true", help="skip ../shared/data")
    parser.add_argument("--cases", nargs="+", default=["4/8-still", "4/4-still", "1/4-turning-imu"],
                        help="bench/pipeline.py scenarios to simulate (e.g. 4/8-clinical)")
    args = parser.parse_args()
    cases = [simulated(name, seed, args.seconds) for name in args.cases for seed in args.seeds]
    if not args.no_samples:
        cases += [sample(SAMPLES / n) for n in ("sample-real4x8", "sample-real1")
                  if (SAMPLES / n).is_dir()]
    print(f"{'case':22} {'frames':>6} {'wall p50/p95/p99/max ms':>25} {'cpu p95':>7} "
          f"{'live mean MCP PIP abd':>22} {'offline mean MCP PIP abd':>25} {'bg':>11}  goal")
    for case in cases:
        run = live(case)
        alone = live(case, look_back=False)  # the baselines: the causal filter alone,
        own = live(case, live_rig=False)  # and the look-back on the fit's own rig
        off, off_bg, _ = offline(case)
        p = np.percentile(run.wall_ms, [50, 95, 99])
        cpu95 = float(np.percentile(run.cpu_ms, 95))
        verdict = "ok" if p[1] < GOAL_P95_MS else "MISSED"
        print(f"{case.name:22} {case.test.n_frames:6d} "
              f"{p[0]:5.2f}/{p[1]:5.2f}/{p[2]:5.2f}/{run.wall_ms.max():6.1f} {cpu95:7.2f} "
              f"{errors(run.error):>22} {errors(off):>25} {run.background + '/' + off_bg:>11}  "
              f"p95<{GOAL_P95_MS:g} {verdict}")
        q = np.percentile(alone.wall_ms, [95, 99])
        print(f"  {'without the look-back':20} {'':6} {'':5} {q[0]:5.2f}/{q[1]:5.2f}/"
              f"{alone.wall_ms.max():6.1f} {'':7} {errors(alone.error):>22}")
        if case.fit is not None and case.fit.live is not None:
            print(f"  {'on the fit own rig':20} {'':6} {'':25} {'':7} {errors(own.error):>22}")
        if case.truth.shape[1] > 1:
            print("\n".join(phase_rows(case.truth, run.error, off, alone.error, own.error)))


if __name__ == "__main__":
    main()
