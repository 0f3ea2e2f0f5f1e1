"""The report's held extremes against the truth: the figures of docs/notes/2026-12-24-report.md.

    .venv/bin/python bench/report_rom.py [--seed 5] [--no-shared]

1. The simulated glove's therapy motion (motions.therapy, 50 Hz, 40 s; fist 80° / 95°, never
   past straight) as truth, with and without white noise: the fist peak and the least flexion
   read by the report's rule (max/min of a 0.5 s moving median), by the held-without-a-break
   rule (max over time of a 0.5 s moving minimum) and by the old rule (0.2 s moving median).
2. That session estimated offline on the bench's four-finger, eight-sensor glove from its own
   iron and fit (gesture + glide): per finger the MCP/PIP least flexion and peak by the old
   and the new rule, with the report's statement (its uncertainty when the estimator gives
   one).
3. ../shared/data/gloves/clinic4x8-* (real hyperextension, MCP −30…−45°): per finger the MCP's
   least flexion, truth and report, and the report's statement.
4. (--speed) the time session_report takes on a 9-minute session at 100 Hz with sd and three
   marks (the size of the issue's session).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import FOUR
from bench.live import sample
from bench.pipeline import Scenario, make_takes
from estimator.io.poses import Poses
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import make_motion
from estimator.solver import EstimateOptions
from estimator.solver.result import STATUS_NAMES, EstimateResult
from server.exports.model import SessionData
from server.reports import session_report
from server.rom import held_extremes

SHARED = Path(os.environ.get("MAGHAND_SHARED", Path(__file__).resolve().parents[2] / "shared"))
THERAPY = Scenario("4/8-therapy", 8, FOUR, "still", False, 3.0, "therapy")


def moving_min_max(values: np.ndarray, width: int) -> float:
    """Max over time of the moving minimum (the level held without a break for `width`)."""
    return float(sliding_window_view(values, width).min(axis=1).max())


def truth_rules(seed: int) -> None:
    motion = make_motion("therapy", 50.0, 40.0)
    t, x = motion.t, np.degrees(motion.states)  # (F, 4, 3): MCP, PIP, ab/ad
    rng = np.random.default_rng(seed)
    print("1. therapy truth (fist MCP 80°, PIP 95°): peak − truth and least flexion, mean of 4 fingers")
    print(f"{'noise sd':>9} {'rule':<26} {'MCP peak':>9} {'PIP peak':>9} {'MCP min':>8} {'PIP min':>8}")
    for sigma in (0.0, 1.0, 2.0):
        y = x + rng.normal(0.0, sigma, x.shape)
        for name, hold in (("0.5 s median (report)", 0.5), ("0.2 s median (old)", 0.2)):
            e = held_extremes(t, y, None, hold)
            print(f"{sigma:>9.1f} {name:<26} {np.mean(e.max[:, 0]) - 80:>+9.2f} "
                  f"{np.mean(e.max[:, 1]) - 95:>+9.2f} {np.mean(e.min[:, 0]):>+8.2f} "
                  f"{np.mean(e.min[:, 1]):>+8.2f}")
        peaks = [moving_min_max(y[:, k, j], 25) for k in range(4) for j in (0, 1)]
        lows = [-moving_min_max(-y[:, k, j], 25) for k in range(4) for j in (0, 1)]
        print(f"{sigma:>9.1f} {'0.5 s moving min':<26} {np.mean(peaks[0::2]) - 80:>+9.2f} "
              f"{np.mean(peaks[1::2]) - 95:>+9.2f} {np.mean(lows[0::2]):>+8.2f} "
              f"{np.mean(lows[1::2]):>+8.2f}")


def as_session(rig: Rig, result: EstimateResult, name: str) -> SessionData:
    poses = result.poses()
    return SessionData(name, "pat", "bench", "right", datetime(2026, 12, 24, tzinfo=UTC), rig,
                       Poses(poses.t, poses.fingers, poses.angles),
                       [STATUS_NAMES[s] for s in result.status], result.residual_ut, "final")


def report_rows(data: SessionData, sd: np.ndarray | None, truth: np.ndarray,
                joints: tuple[str, ...]) -> None:
    old = held_extremes(data.poses.t, data.poses.angles, None, 0.2)
    report = session_report(data, sd=sd)
    print(f"   uncertainty: {report['uncertainty']}")
    for k, (finger, entry) in enumerate(report["fingers"].items()):
        for i, joint in enumerate(("mcp", "pip")):
            if joint not in joints:
                continue
            j = entry["joints"][joint]
            print(f"   {finger:<7}{joint.upper():<4} truth {np.min(truth[:, k, i]):>+6.1f}…"
                  f"{np.max(truth[:, k, i]):>5.1f}  old {old.min[k, i]:>+6.1f}…{old.max[k, i]:>5.1f}"
                  f"  report {j['min']:>+6.1f}…{j['max']:>5.1f}  {j['statement']}")


def estimated_therapy(seed: int) -> None:
    print(f"\n2. therapy session estimated offline (4/8 glove, seed {seed}, 40 s)")
    takes = make_takes(THERAPY, seed, 40.0, glide=True)
    result = estimate_recording(takes.measured_rig, takes.test.recording, EstimateOptions(),
                                iron=takes.iron, fit=takes.glide_fit or takes.fit)
    report_rows(as_session(takes.measured_rig, result, "therapy"), result.sd_deg,
                takes.test.truth.angles, ("mcp", "pip"))


def clinic_gloves() -> None:
    for folder in sorted((SHARED / "data" / "gloves").glob("clinic4x8-*")):
        print(f"\n3. {folder.name} (real hyperextension)")
        case = sample(folder)
        result = estimate_recording(case.rig, case.test, EstimateOptions(), iron=case.iron,
                                    fit=case.fit)
        report_rows(as_session(case.rig, result, folder.name), result.sd_deg, case.truth,
                    ("mcp",))


def speed() -> None:
    t = np.arange(0.0, 540.0, 0.01)
    motion = make_motion("therapy", 100.0, 540.0)
    angles = np.zeros((t.size, 4, 4))
    angles[:, :, [0, 1, 3]] = np.degrees(motion.states[: t.size])
    angles[:, :, 2] = 2.0 / 3.0 * angles[:, :, 1]
    rig = make_takes(THERAPY, 0, 1.0).measured_rig
    data = SessionData("speed", "pat", "bench", "right", datetime(2026, 12, 24, tzinfo=UTC), rig,
                       Poses(t, FOUR, angles), ["converged"] * t.size, np.zeros(t.size), "final")
    marks = [{"t": 60.0, "label": "a"}, {"t": 300.0, "label": "b"}, {"t": 500.0, "label": "c"}]
    start = time.perf_counter()
    session_report(data, sd=np.ones_like(angles), seq=np.arange(t.size), marks=marks)
    print(f"\n4. session_report of {t.size} frames (9 min at 100 Hz), sd, 3 marks: "
          f"{time.perf_counter() - start:.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--no-shared", action="store_true")
    parser.add_argument("--speed", action="store_true", help="only the report's speed")
    args = parser.parse_args()
    if args.speed:
        speed()
        return
    truth_rules(args.seed)
    estimated_therapy(args.seed)
    if not args.no_shared:
        clinic_gloves()


if __name__ == "__main__":
    main()
