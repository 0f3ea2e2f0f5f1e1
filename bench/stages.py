"""Frames per second of each stage of the offline pipeline, on stored 4-finger / 8-sensor gloves.

    .venv/bin/python bench/stages.py [--seeds 0 1] [--seconds 35] [--motions session clinical]

Each glove (bench/pipeline.py's imperfections, with a tendon glide) is calibrated — iron from
its figure-eight, fit from its gesture and glide — and its session recording, read from a CSV
file, is re-estimated with the default pipeline (smoother, repair, rig refinement on the
recording). Every stage is timed (estimator.timing) and shown as frames of its own recording
per second; the estimate's total is also shown against the recording's own length (issue 11:
at least 5× faster than it was recorded). The baseline, in the same run: the same estimate on
one thread (estimator.threads.WORKERS = 1; same poses, bit for bit). Each glove records an
ordinary session and issue 14's clinical one (spread, hyperextension, a fist), whose time
should stay within 2× of the ordinary one. sample-real4x8 is timed
too when ../shared/data is beside the clone.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import FOUR, rig_with
from bench.pipeline import GLOVE
from estimator import threads
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.iron_fit import iron_from_figure8
from estimator.io import write_recording
from estimator.io.recording import Recording, read_recording
from estimator.pipeline import estimate_recording
from estimator.rig import Rig, load_rig
from estimator.simulate import make_motion, simulate
from estimator.simulate.simulator import draw_glove
from estimator.solver import EstimateOptions, EstimateResult
from estimator.timing import Timings

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "sample-real4x8"


@dataclass(frozen=True)
class Glove:
    name: str
    rig: Rig  # the caliper rig
    figure8: Recording
    gesture: Recording
    glide: Recording
    session: Path  # the stored session recording


def simulated(seed: int, seconds: float, folder: Path, motion: str = "session") -> Glove:
    rig = rig_with(8, FOUR)
    rig = replace(rig, sensors=tuple(replace(s, range_ut=1200.0) for s in rig.sensors))
    opts = replace(GLOVE, seed=seed)
    figure8 = simulate(rig, make_motion("figure8", 50.0, 20.0),
                       replace(opts, orientation="figure8")).recording
    gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), opts).recording
    glide = simulate(rig, make_motion("glide", 50.0), opts).recording
    session = folder / f"{motion}-{seed}.csv"
    write_recording(session, simulate(rig, make_motion(motion, 50.0, seconds), opts).recording)
    return Glove(f"simulated seed {seed}, {motion}", draw_glove(rig, opts).measured_rig, figure8,
                 gesture, glide, session)


def shared() -> Glove:
    rig = load_rig(SHARED / "rig.json")
    return Glove("sample-real4x8", rig, read_recording(SHARED / "figure8.csv", rig),
                 read_recording(SHARED / "gesture.csv", rig),
                 read_recording(SHARED / "glide.csv", rig), SHARED / "test.csv")


def timed(glove: Glove, workers: int) -> tuple[dict[str, float], Timings, float,
                                               EstimateResult, int, float]:
    """Calibrate and estimate on `workers` threads: (the calibrations' seconds, the estimate's
    stage timings, its seconds, its result, the session's frames, its length in seconds)."""
    threads.WORKERS = workers
    calibrations: dict[str, float] = {}
    start = time.perf_counter()
    iron, _ = iron_from_figure8(glove.figure8, glove.rig)
    calibrations["calibrate iron (figure-eight)"] = time.perf_counter() - start
    start = time.perf_counter()
    fit = calibrate_fit(glove.rig, glove.gesture, iron, glide=glove.glide)
    calibrations["calibrate fit (gesture + glide)"] = time.perf_counter() - start
    with Timings() as timings:
        begin = time.perf_counter()
        rec = read_recording(glove.session, glove.rig)
        timings.add("read the session", time.perf_counter() - begin)
        result = estimate_recording(glove.rig, rec, EstimateOptions(), iron=iron, fit=fit)
        seconds = time.perf_counter() - begin
    return calibrations, timings, seconds, result, rec.n_frames, float(rec.t[-1] - rec.t[0])


def report(glove: Glove) -> None:
    print(f"\n{glove.name}")
    fast, base = (timed(glove, w) for w in (threads.DEFAULT_WORKERS, 1))
    calibrations, timings, seconds, result, frames, length = fast
    same = np.array_equal(result.states, base[3].states, equal_nan=True)
    print(f"  session: {frames} frames, {length:.1f} s; {threads.DEFAULT_WORKERS} threads "
          f"against 1 (baseline; same poses: {'yes' if same else 'NO'})")
    print(f"  {'stage':34s} {'runs':>4s} {'s':>7s} {'frames/s':>9s} {'1 thread s':>11s}")
    for name, s in calibrations.items():
        takes = glove.gesture.n_frames + (glove.glide.n_frames if "fit" in name else 0) \
            if "iron" not in name else glove.figure8.n_frames
        print(f"  {name:34s} {1:4d} {s:7.2f} {takes / s:9.0f} {base[0][name]:11.2f}")
    for name, s in timings.seconds.items():
        s1 = base[1].seconds.get(name, float("nan"))
        print(f"  {name:34s} {timings.runs[name]:4d} {s:7.2f} {frames / s:9.0f} {s1:11.2f}")
    other = seconds - sum(timings.seconds.values())  # the stages do not nest
    print(f"  {'rest of the estimate':34s} {'':4s} {other:7.2f}")
    print(f"  re-estimate (read + estimate): {seconds:.2f} s = {frames / seconds:.0f} frames/s, "
          f"{length / seconds:.1f}× faster than recorded (1 thread: {base[2]:.2f} s, "
          f"{length / base[2]:.1f}×; target ≥ 5×)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--seconds", type=float, default=35.0,
                        help="length of each simulated session (s)")
    parser.add_argument("--motions", nargs="+", default=["session", "clinical"],
                        help="simulated session motions (default: session clinical; issue 14: "
                        "the clinical one within 2× of the ordinary one)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        gloves = [simulated(seed, args.seconds, Path(tmp), motion) for seed in args.seeds
                  for motion in args.motions]
        if SHARED.is_dir():
            gloves.append(shared())
        for glove in gloves:
            report(glove)
    threads.WORKERS = threads.DEFAULT_WORKERS


if __name__ == "__main__":
    main()
