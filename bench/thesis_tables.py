"""The thesis' Tables 5.1–5.4 re-run on thesis-like motions (noise-free, cylinder-made data).

    .venv/bin/python bench/thesis_tables.py [--quick]

Configurations K/N = 1/1, 1/2, 1/4, 2/4, 4/4, 4/8; dipole vs cylinder model; the thesis'
SLSQP (constrained) and BFGS (unconstrained), and this project's LM with the motion prior;
with and without ab/adduction (without: φ = 0 in the motion and pinned in the solver).
Prints mean ± sd absolute error (rad and degrees) and ms per estimate, beside the thesis.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import FOUR, rig_with
from estimator.frontend import measurements
from estimator.model import compiled_model, geometry
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.simulate.motions import Motion
from estimator.solver import EstimateOptions, estimate_sequence

# thesis Table 5.1/5.3: mean error (rad) for BFGS dipole, BFGS cylinder, SLSQP dipole, SLSQP cyl.
THESIS = {
    (1, 1, False): (0.194, 0.074, 0.367, 0.035), (1, 1, True): (0.252, 0.257, 0.570, 0.570),
    (1, 2, False): (0.124, 0.094, 0.052, 0.035), (1, 2, True): (0.071, 0.000, 0.058, 0.000),
    (1, 4, False): (0.112, 0.098, 0.040, 0.033), (1, 4, True): (0.042, 0.000, 0.038, 0.000),
    (2, 4, False): (0.119, 0.081, 0.051, 0.039), (2, 4, True): (0.114, 0.000, 0.085, 0.005),
    (4, 4, False): (0.941, 0.484, 0.314, 0.216), (4, 4, True): (1.361, 0.024, 0.223, 0.140),
    (4, 8, False): (0.543, 0.509, 0.236, 0.183), (4, 8, True): (0.494, 0.005, 0.385, 0.098),
}
CONFIGS = ((1, 1), (1, 2), (1, 4), (2, 4), (4, 4), (4, 8))


def motion_for(k: int, abduction: bool, quick: bool) -> Motion:
    """1 finger: the thesis pattern at 20 Hz (~1420 points); more: individual movements,
    10 s at 10 Hz (100 points), as in the thesis."""
    motion = (make_motion("thesis", 20.0, 30.0 if quick else None) if k == 1
              else make_motion("individual", 10.0, 10.0))
    if not abduction:
        states = motion.states.copy()
        states[:, :, 2] = 0.0
        motion = replace(motion, states=states)
    return motion


def run_case(k: int, n: int, abduction: bool, model: str, method: str,
             quick: bool) -> tuple[float, float, float]:
    fingers = FOUR[:k]
    rig = rig_with(n, fingers)
    sim = simulate(rig, motion_for(k, abduction, quick), SimulationOptions())
    geom = geometry(rig)
    if not abduction:
        upper = geom.upper.copy()
        upper[:, 2] = 0.0
        lower = geom.lower.copy()
        lower[:, 2] = 0.0
        geom = replace(geom, lower=lower, upper=upper)
    meas = measurements(rig, sim.recording, geom, None, model)
    cm = compiled_model(geom, model)  # type: ignore[arg-type]
    frames = sim.recording.n_frames
    options = EstimateOptions(model=model, method=method,  # type: ignore[arg-type]
                              prior="smoother" if method == "lm" else "none")
    start = time.perf_counter()
    result = estimate_sequence(cm, list(geom.fingers), sim.recording.t,
                               meas.y.reshape(frames, -1),
                               meas.usable.reshape(frames, -1).astype(np.uint8), options)
    ms = 1e3 * (time.perf_counter() - start) / frames
    truth = np.radians(sim.truth.angles[:, :, [0, 1, 3]])
    cols = [0, 1, 2] if abduction else [0, 1]
    error = np.abs(result.states - truth)[:, :, cols]
    return float(np.nanmean(error)), float(np.nanstd(error)), ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="a shorter single-finger motion")
    args = parser.parse_args()
    methods = [("bfgs", "dipole"), ("bfgs", "cylinder"), ("slsqp", "dipole"),
               ("slsqp", "cylinder"), ("lm", "dipole"), ("lm", "cylinder")]
    head = " | ".join(f"{m.upper()} {f}" for m, f in methods)
    print(f"| K/N | mode | {head} | thesis (BFGS dip, BFGS cyl, SLSQP dip, SLSQP cyl) |")
    print("|---|---|" + "---|" * len(methods) + "---|")
    timing = []
    for k, n in CONFIGS:
        for abduction in (False, True):
            cells = []
            for method, model in methods:
                mean, sd, ms = run_case(k, n, abduction, model, method, args.quick)
                cells.append(f"{mean:.3f} ± {sd:.3f} ({np.degrees(mean):.2f}°) {ms:.2f} ms")
                if model == "cylinder":
                    timing.append((k, n, abduction, method, ms))
            thesis = ", ".join(f"{v:.3f}" for v in THESIS[(k, n, abduction)])
            mode = "ab/ad" if abduction else "no ab/ad"
            print(f"| {k}/{n} | {mode} | " + " | ".join(cells) + f" | {thesis} |")
    print("\nTable 5.2/5.4 (cylinder, ab/ad), seconds per estimate here vs the thesis:")
    thesis_times = {(1, 4, "slsqp"): 0.148, (4, 4, "bfgs"): 8.4, (4, 4, "slsqp"): 2.68,
                    (4, 8, "bfgs"): 17.6}
    for k, n, abduction, method, ms in timing:
        ref = thesis_times.get((k, n, method))
        if abduction and (ref is not None or method == "lm"):
            note = f" (thesis {ref} s)" if ref is not None else ""
            print(f"- {k}/{n} {method}: {ms / 1e3:.5f} s{note}")


if __name__ == "__main__":
    main()
