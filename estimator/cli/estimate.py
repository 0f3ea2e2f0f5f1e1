"""`maghand estimate`: poses from a recording."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

from estimator.calibration.gesture import load_fit
from estimator.calibration.iron import load_iron
from estimator.cli.common import name_list, progress_bar, read_with_progress
from estimator.cli.outputs import Outputs
from estimator.frontend import BACKGROUND_MODES
from estimator.io import write_poses
from estimator.model import FIELD_MODELS, geometry
from estimator.pipeline import estimate_recording
from estimator.rig import load_rig
from estimator.solver import EstimateOptions
from estimator.solver.options import METHODS, PRIORS


def add_parser(sub: Any) -> None:
    p = sub.add_parser("estimate", help="estimate joint angles from a recording",
                       description="Estimate finger joint angles (degrees) from raw readings.")
    p.add_argument("recording", help="recording CSV (docs/formats.md)")
    p.add_argument("--rig", required=True, help="rig JSON: hand dimensions, sensors, magnets")
    p.add_argument("--iron", help="iron calibration JSON (maghand calibrate iron)")
    p.add_argument("--fit", help="fit calibration JSON (maghand calibrate fit)")
    p.add_argument("-o", "--output", required=True, help="poses CSV to write")
    p.add_argument("--model", choices=FIELD_MODELS, default="cylinder")
    p.add_argument("--fingers", type=name_list, help="fingers to estimate, e.g. index,middle "
                   "(default: all that wear a magnet)")
    p.add_argument("--sensors", type=name_list, help="sensor ids to use (default: all)")
    p.add_argument("--method", choices=METHODS, default="lm",
                   help="lm: compiled bounded Levenberg–Marquardt (default); slsqp, bfgs: "
                   "the thesis' SciPy methods")
    p.add_argument("--prior", choices=PRIORS, default="smoother",
                   help="motion prior: none, filter (causal), smoother (default, offline)")
    p.add_argument("--noise-ut", type=float, default=None,
                   help="sensor noise σ in µT (default: estimated from the recording)")
    p.add_argument("--accel-psd", type=float, default=EstimateOptions.accel_psd,
                   help="motion prior: spectral density of angular acceleration, (rad/s²)²/Hz "
                   f"(default {EstimateOptions.accel_psd}; raise it for fast motion at low rates)")
    p.add_argument("--background", choices=BACKGROUND_MODES, default="auto",
                   help="uniform (earth) field: imu (turned by the quaternions), estimated "
                   "(3 more unknowns, slowly varying), static (the fit's rest background), or "
                   "auto (default: imu if there are quaternions, else estimated if "
                   "overdetermined, else static)")
    p.add_argument("--abd-prior-deg", type=float, default=EstimateOptions.abd_prior_deg,
                   help="σ of the prior on one finger's ab/adduction around 0° (default "
                   f"{EstimateOptions.abd_prior_deg:g}); 0 for no ab/adduction prior at all")
    sd, yield_ = EstimateOptions.neighbour_abd_deg or (0.0, 0.0)
    p.add_argument("--neighbour-abd-deg", type=float, nargs=2, metavar=("SIGMA", "YIELD"),
                   default=EstimateOptions.neighbour_abd_deg,
                   help="with several fingers, the ab/adduction prior's σ near 0° and the "
                   f"angle past which it yields (default {sd:g} {yield_:g}); 0 0 for the "
                   "one-finger Gaussian")
    p.add_argument("--no-refine", action="store_true",
                   help="keep the fit's rig as it is (by default, with several magnets and "
                   "twice as many readings as unknowns, the rig is refined on this recording)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    with Outputs({"RECORDING": args.recording, "--rig": args.rig, "--iron": args.iron,
                  "--fit": args.fit}) as outputs:
        out = outputs.add(args.output, "poses", "--output")
        rig = load_rig(args.rig)
        geometry(rig, args.fingers, args.sensors)  # the names, before the files that use them
        rec = read_with_progress(args.recording, rig, args.quiet)
        sensors = args.sensors or rig.sensor_ids
        iron = load_iron(args.iron, sensors) if args.iron else None
        fit = load_fit(args.fit, sensors, list(rig.magnets_on)) if args.fit else None
        options = EstimateOptions(model=args.model, method=args.method, prior=args.prior,
                                  noise_ut=args.noise_ut, accel_psd=args.accel_psd,
                                  abd_prior_deg=args.abd_prior_deg or None,
                                  neighbour_abd_deg=_pair(args.neighbour_abd_deg)
                                  ).validate("command line")
        start = time.perf_counter()
        with progress_bar(rec.n_frames, "estimating", args.quiet) as update:
            result = estimate_recording(rig, rec, options, args.fingers, args.sensors, iron,
                                        fit, update, args.background, not args.no_refine)
        elapsed = time.perf_counter() - start
        write_poses(out, result.poses())
    if not args.quiet:
        done = int(np.sum(~np.isnan(result.states[:, 0, 0])))
        residual = float(np.nanmean(result.residual_ut)) if done else float("nan")
        print(f"estimated {done} of {result.n_frames} frames "
              f"({100.0 * result.estimated_fraction:.1f} %) for {', '.join(result.fingers)}; "
              f"mean residual {residual:.3g} µT; {result.n_frames / max(elapsed, 1e-9):.0f} "
              f"frames/s", file=sys.stderr)
        print(f"background field: {result.background} ({result.message})", file=sys.stderr)
        if result.refined:
            print(result.refined, file=sys.stderr)
        if result.rigs_note:
            print(result.rigs_note, file=sys.stderr)
    if result.misfit_culprit:  # a wrong answer at exit 0 is worse than none: say so
        share = 100.0 * float(np.mean(result.misfit)) if result.misfit is not None else 0.0
        residual = float(np.nanmean(result.residual_ut))
        suspects = _suspects(args, result.misfit_culprit)
        print(f"warning: the model does not fit {share:.0f} % of the frames (mean residual "
              f"{residual:.3g} µT, far above the noise); the poses there are not to be trusted. "
              f"Likely culprit: {suspects}", file=sys.stderr)
    return 0


def _suspects(args: argparse.Namespace, culprit: str) -> str:
    """The files to check, most likely first, for estimator.misfit's culprit."""
    if culprit == "offsets":  # off already with the fingers open
        named = [f"the iron calibration {args.iron} (from another glove or day?)" if args.iron
                 else "no --iron was given (the raw readings carry the hard iron)",
                 f"the fit {args.fit} (its background)" if args.fit else ""]
    else:  # off where the magnets come close
        named = [f"the fit {args.fit}" if args.fit else "", f"the rig {args.rig} (hand "
                 "dimensions, magnet)"]
    return "; ".join(n for n in named if n)


def _pair(values: list[float] | tuple[float, float] | None) -> tuple[float, float] | None:
    """--neighbour-abd-deg as given; None for 0 0 (the one-finger Gaussian)."""
    if values is None or not any(values):
        return None
    return float(values[0]), float(values[1])
