"""The full pipeline on simulated gloves: calibrate iron → calibrate fit → estimate.

    .venv/bin/python bench/pipeline.py [--seeds 0 1 2] [--scenario 1/4-still ...] [--glide]

Each scenario simulates one glove per seed (issue 3's imperfections: 0.5 µT noise, 0.16 µT
quantisation, hard iron ±40 µT, soft iron ±3 %, caliper errors ±3 mm on bones and joint
centres and ±0.5 mm on sensors, magnets 3 mm off axis with 4 % lower remanence, earth field
48 µT) and records a figure-eight, a fitting gesture and a test motion with it. The
calibration files are made from the first two and the test motion is estimated with each
calibration choice; the table gives mean and p95 absolute joint error (degrees) per joint
kind, and the share of frames estimated, against the issue's target. The "…-harder"
scenarios (issue 11) go beyond the estimator's model: caliper errors up to ±8 mm, each
finger's own DIP ratio (2/3 ± 0.12), magnets tilted 5° on their rings, bracket sensors turned
2°, 0.8 µT noise.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import FOUR, rig_with, toward_wrist
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.calibration.iron import IronCalibration
from estimator.calibration.iron_fit import iron_from_figure8
from estimator.errors import InputError
from estimator.io.recording import Recording
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import Simulation, SimulationOptions, make_motion, simulate
from estimator.simulate.motions import CLINICAL_PHASES, clinical_phase
from estimator.simulate.simulator import Orientation, draw_glove
from estimator.solver import EstimateOptions

FloatArray = NDArray[np.float64]

#: issue 11's harder gloves: caliper errors up to ±8 mm, each finger's own DIP ratio, magnets
#: tilted 5° on their rings, bracket sensors turned 2°, 0.8 µT noise (scenarios "…-harder")
HARDER = dict(caliper_error_mm=8.0, dip_ratio_error=0.12, magnet_tilt_deg=5.0,
              sensor_rotation_deg=2.0, noise_ut=0.8)
GLOVE = SimulationOptions(noise_ut=0.5, quantisation_ut=0.16, hard_iron_ut=40.0, soft_iron=0.03,
                          earth_field_ut=48.0, caliper_error_mm=3.0, sensor_error_mm=0.5,
                          magnet_offset_mm=3.0, remanence_scale=0.96)


@dataclass(frozen=True)
class Scenario:
    name: str
    sensors: int
    fingers: list[str]
    orientation: Orientation  # of the test motion
    imu: bool
    target_deg: float
    motion: str = "random"
    harder: bool = False  # the HARDER glove
    #: the bracket this far nearer the wrist (mm) than the example rig's, under the knuckles
    bracket_back_mm: float = 0.0


SCENARIOS = [
    Scenario("1/4-still", 4, ["index"], "still", False, 2.0),
    Scenario("4/8-still", 8, FOUR, "still", False, 3.0, "session"),
    Scenario("4/4-still", 4, FOUR, "still", False, 6.0, "session"),
    # like sample-real4x8's back row: a lone flex there barely moves the readings
    # (estimator.observability)
    Scenario("4/4-back", 4, FOUR, "still", False, 6.0, "session", bracket_back_mm=25.0),
    Scenario("1/4-turning-imu", 4, ["index"], "turning", True, 3.0),
    Scenario("1/4-turning", 4, ["index"], "turning", False, 4.0),
    Scenario("1/4-harder", 4, ["index"], "still", False, 3.0, harder=True),
    Scenario("4/8-harder", 8, FOUR, "still", False, 5.0, "session", harder=True),
    # issue 14: spread, hyperextension (MCPs to −30°, the little finger to −45°), a flexion
    # while abducted, a fist; its target is for the whole session offline
    Scenario("4/8-clinical", 8, FOUR, "still", False, 2.5, "clinical"),
]


def scenario(name: str) -> Scenario:
    """The scenario of SCENARIOS called `name`."""
    return next(s for s in SCENARIOS if s.name == name)


@dataclass(frozen=True)
class Takes:
    """One simulated glove: its caliper rig, its calibrations and its test recording."""

    measured_rig: Rig
    iron: IronCalibration
    gesture: Recording
    fit: FitCalibration | None
    thesis_fit: FitCalibration | None
    test: Simulation
    fit_error: str
    glide_fit: FitCalibration | None = None  # gesture + tendon glide (--glide)


def make_takes(scenario: Scenario, seed: int, test_seconds: float | None = None,
               glide: bool = False) -> Takes:
    rig = toward_wrist(rig_with(scenario.sensors, scenario.fingers), scenario.bracket_back_mm)
    rig = replace(rig, sensors=tuple(replace(s, range_ut=1200.0) for s in rig.sensors))
    opts = replace(GLOVE, seed=seed, imu=scenario.imu)
    if scenario.harder:
        opts = replace(opts, **HARDER)  # type: ignore[arg-type]
    figure8 = simulate(rig, make_motion("figure8", 50.0, 20.0),
                       replace(opts, orientation="figure8")).recording
    measured = draw_glove(rig, opts).measured_rig
    iron, _ = iron_from_figure8(figure8, measured)
    gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), opts).recording
    fit, thesis, error = None, None, ""
    try:
        fit = calibrate_fit(measured, gesture, iron)
        thesis = calibrate_fit(measured, gesture, iron, method="thesis")
    except InputError as exc:  # reported in the table, the other choices still run
        error = str(exc)
    glide_fit = None
    if glide and fit is not None:
        take = simulate(rig, make_motion("glide", 50.0), opts).recording
        try:
            glide_fit = calibrate_fit(measured, gesture, iron, glide=take)
        except InputError as exc:
            error = f"with the glide: {exc}"
    test = simulate(rig, make_motion(scenario.motion, 50.0, test_seconds),
                    replace(opts, orientation=scenario.orientation))
    return Takes(measured, iron, gesture, fit, thesis, test, error, glide_fit)


def errors(glove: Takes, fit: FitCalibration | None, options: EstimateOptions,
           refine: bool) -> tuple[FloatArray, str]:
    """Absolute error (F, K, 3) degrees over MCP, PIP, ab/adduction (NaN where not estimated),
    and how the background field was handled."""
    sim = glove.test
    result = estimate_recording(glove.measured_rig, sim.recording, options, iron=glove.iron,
                                fit=fit, refine=refine)
    err: FloatArray = np.abs(result.poses().angles - sim.truth.angles)[:, :, [0, 1, 3]]
    return err, result.background


@dataclass(frozen=True)
class Choice:
    """A calibration choice: which fit, which estimator options, the rig refined on the
    recording (where it applies) or not; `several` only for several magnet fingers."""

    label: str
    pick: Callable[[Takes], FitCalibration | None]
    options: EstimateOptions
    refine: bool = True
    several: bool = False


CHOICES: list[Choice] = [
    Choice("self-calibration + smoother", lambda g: g.fit, EstimateOptions()),
    Choice("  with the tendon glide", lambda g: g.glide_fit, EstimateOptions()),
    # four fingers on four sensors: the fit's own rig alone, without the median over its
    # alternatives (estimator.consensus)
    Choice("  glide, one rig (no median)", lambda g: None if g.glide_fit is None
           or not g.glide_fit.alternatives else replace(g.glide_fit, alternatives=()),
           EstimateOptions(), several=True),
    Choice("  glide, 15° Gaussian ab/ad", lambda g: g.glide_fit,  # issue 14's baseline
           EstimateOptions(neighbour_abd_deg=None), several=True),
    Choice("  without refinement on test", lambda g: g.fit, EstimateOptions(), refine=False,
           several=True),
    Choice("  without ab/ad prior", lambda g: g.fit, EstimateOptions(abd_prior_deg=None),
           several=True),
    Choice("self-calibration, no prior", lambda g: g.fit, EstimateOptions(prior="none")),
    Choice("thesis scale factors + smoother", lambda g: g.thesis_fit, EstimateOptions()),
]


#: issue 14's targets per phase of the clinical session (degrees)
PHASE_TARGETS = {"spread": 1.5, "hyperextension": 3.0}


def phase_means(gloves: list[Takes], errs: list[FloatArray]) -> str:
    """Mean error per phase of the clinical session over the gloves, with issue 14's targets."""
    labels = np.concatenate([clinical_phase(g.test.recording.t) for g in gloves])
    e = np.concatenate([x.reshape(x.shape[0], -1) for x in errs])
    parts = []
    for name, _ in CLINICAL_PHASES:
        mean = float(np.nanmean(e[labels == name]))
        target = PHASE_TARGETS.get(name)
        mark = "" if target is None else f" (≤{target:g}° {'ok' if mean <= target else 'MISSED'})"
        parts.append(f"{name} {mean:.2f}{mark}")
    return "; ".join(parts)


#: an MCP extended further than this (degrees, negative) is deep hyperextension
DEEP_EXTENSION_DEG = -20.0


def deep_extension(gloves: list[Takes], errs: list[FloatArray]) -> str:
    """Each finger's mean MCP error over the frames its true MCP is extended past
    DEEP_EXTENSION_DEG: the phase mean can meet its target while one finger's hyperextension
    is read at half its depth (the middle and ring: see
    docs/notes/2026-12-22-estimator-choices.md, "Hyperextension")."""
    deep = np.concatenate([g.test.truth.angles[:, :, 0] for g in gloves]) < DEEP_EXTENSION_DEG
    mcp_error = np.concatenate(errs)[:, :, 0]  # (F, K)
    parts = [f"{name} {np.nanmean(mcp_error[deep[:, k], k]):.1f}"
             for k, name in enumerate(gloves[0].test.truth.fingers) if deep[:, k].any()]
    return f"MCP error past {DEEP_EXTENSION_DEG:g}°: " + ", ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--scenario", nargs="+", help="names (default: all)")
    parser.add_argument("--seconds", type=float, help="test motion length (default: its own)")
    parser.add_argument("--glide", action="store_true",
                        help="also fit each glove with a tendon-glide recording")
    args = parser.parse_args()
    chosen = [s for s in SCENARIOS if not args.scenario or s.name in args.scenario]
    print(f"{'scenario':18} {'choice':30} {'mean':>5} {'MCP':>11} {'PIP':>11} {'abd':>11} "
          f"{'frames':>7}  target")
    print(f"{'':18} {'':30} {'':>5} {'mean/p95':>11} {'mean/p95':>11} {'mean/p95':>11}")
    for scenario in chosen:
        start = time.perf_counter()
        gloves = [make_takes(scenario, seed, args.seconds, args.glide) for seed in args.seeds]
        for g, seed in zip(gloves, args.seeds, strict=True):
            if g.fit_error:
                print(f"{scenario.name:18} seed {seed}: fit rejected: {g.fit_error}")
        modes: set[str] = set()
        for choice in CHOICES:
            if choice.several and len(scenario.fingers) == 1:
                continue
            runs = [errors(g, choice.pick(g), choice.options, choice.refine) for g in gloves
                    if choice.pick(g) is not None]
            if not runs:
                continue
            if not modes:  # the first choice: the default pipeline
                modes = {mode for _, mode in runs}
            e = np.concatenate([x.reshape(-1, 3) for x, _ in runs])
            frames = np.mean(np.isfinite(e[:, 0]))
            per = [f"{np.nanmean(e[:, j]):5.2f}/{np.nanpercentile(e[:, j], 95):5.2f}"
                   for j in range(3)]
            mean = float(np.nanmean(e))
            verdict = "ok" if mean <= scenario.target_deg and frames >= 0.99 else "MISSED"
            print(f"{scenario.name:18} {choice.label:30} {mean:5.2f} {per[0]:>11} {per[1]:>11} "
                  f"{per[2]:>11} {100 * frames:6.1f}%  ≤{scenario.target_deg:g}° {verdict}")
            if scenario.motion == "clinical":
                picked = [g for g in gloves if choice.pick(g) is not None]
                picked_errs = [x for x, _ in runs]
                print(f"{'':18} {'':30} {phase_means(picked, picked_errs)}")
                print(f"{'':18} {'':30} {deep_extension(picked, picked_errs)}")
        print(f"{'':18} (background field: {', '.join(sorted(modes))}; "
              f"{time.perf_counter() - start:.0f} s for {len(gloves)} gloves)")


if __name__ == "__main__":
    main()
