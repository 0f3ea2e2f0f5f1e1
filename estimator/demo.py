"""Offline demo (`make demo`), no server needed: simulate recordings with the example
rig, estimate them, and print the joint-angle error against the truth."""

from __future__ import annotations

import time

import numpy as np

from estimator.pipeline import estimate_recording
from estimator.rig import default_rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.solver import EstimateOptions


def main() -> None:
    rig = default_rig()
    cases = [
        ("index, 4 sensors, thesis pattern, 0.5 µT noise", ["index"], "thesis", 0.5),
        ("4 fingers, 4 sensors, individual movements, no noise", None, "individual", 0.0),
        ("4 fingers, 4 sensors, fist, no noise", None, "fist", 0.0),
    ]
    print("MagHand offline demo: simulated glove → estimator → error against the truth")
    for label, fingers, motion_name, noise in cases:
        sim = simulate(rig, make_motion(motion_name), SimulationOptions(noise_ut=noise, seed=1))
        start = time.perf_counter()
        result = estimate_recording(rig, sim.recording, EstimateOptions(), fingers)
        elapsed = time.perf_counter() - start
        truth = sim.truth.angles[:, [sim.truth.fingers.index(f) for f in result.fingers]]
        error = np.abs(result.poses().angles - truth)[:, :, [0, 1, 3]]
        print(f"- {label}: mean error {np.nanmean(error):.3f}°, p95 {np.nanpercentile(error, 95):.3f}°"
              f", {result.n_frames / elapsed:.0f} frames/s")


if __name__ == "__main__":
    main()
