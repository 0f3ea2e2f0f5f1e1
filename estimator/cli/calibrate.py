"""`maghand calibrate iron|fit`: calibration files from a figure-eight or a fitting gesture."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from estimator.calibration.align import MIN_TURN_DEG
from estimator.calibration.fit import FIT_METHODS, calibrate_fit
from estimator.calibration.gesture import save_fit
from estimator.calibration.iron import load_iron, save_iron
from estimator.calibration.iron_fit import IRON_METHODS, MIN_COVERAGE, iron_from_figure8
from estimator.cli.common import read_with_progress
from estimator.cli.outputs import Outputs
from estimator.errors import InputError
from estimator.io import read_recording
from estimator.rig import load_rig


def add_parser(sub: Any) -> None:
    p = sub.add_parser("calibrate", help="make calibration files",
                       description="Calibration files from calibration recordings.")
    kinds = p.add_subparsers(dest="kind", required=True, metavar="KIND")
    iron = kinds.add_parser("iron", help="hard/soft iron from a figure-eight without magnets",
                            description="Hard- and soft-iron calibration of every sensor from a "
                            "recording of the hand turned through many orientations, magnets off.")
    iron.add_argument("recording", help="figure-eight recording CSV")
    iron.add_argument("-o", "--output", required=True, help="iron calibration JSON to write")
    iron.add_argument("--method", choices=IRON_METHODS, default="ellipsoid",
                      help="naive (thesis min/max), freescale (AN4246), ellipsoid (default)")
    iron.add_argument("--rig", help="rig JSON (optional): sensor ids, saturation ranges, and the "
                      "sensors' rotations, on which their axes are aligned to each other")
    iron.add_argument("--min-coverage", type=float, default=MIN_COVERAGE,
                      help=f"reject below this share of orientations (default {MIN_COVERAGE})")
    iron.add_argument("--quiet", action="store_true", help="no summary")
    iron.set_defaults(run=run_iron)
    fit = kinds.add_parser("fit", help="background and rig self-calibration from the gesture",
                           description="Fit calibration from the MCP-90° fitting gesture: the "
                           "background field, a common gain and the hand dimensions.")
    fit.add_argument("recording", help="fitting-gesture recording CSV")
    fit.add_argument("--rig", required=True, help="rig JSON (caliper values are the priors)")
    fit.add_argument("--iron", help="iron calibration JSON")
    fit.add_argument("--glide", help="tendon-glide recording CSV: its held curled poses tell "
                     "the bones and magnet offsets apart (selfcal only)")
    fit.add_argument("-o", "--output", required=True, help="fit calibration JSON to write")
    fit.add_argument("--method", choices=FIT_METHODS, default="selfcal",
                     help="selfcal: rig self-calibration (default); thesis: per-sensor, per-axis "
                     "scale factors on the caliper rig, for comparison")
    fit.add_argument("--quiet", action="store_true", help="no summary")
    fit.set_defaults(run=run_fit)


def run_fit(args: argparse.Namespace) -> int:
    with Outputs({"RECORDING": args.recording, "--rig": args.rig, "--iron": args.iron,
                  "--glide": args.glide}) as outputs:
        out = outputs.add(args.output, "fit calibration", "--output")
        rig = load_rig(args.rig)
        rec = read_with_progress(args.recording, rig, args.quiet)
        iron = load_iron(args.iron, rig.sensor_ids) if args.iron else None
        if args.glide and args.method != "selfcal":
            raise InputError("--glide", "the tendon glide is used by the selfcal method only")
        glide = read_recording(args.glide, rig) if args.glide else None
        if not args.quiet:
            what = "the gesture and the glide" if glide else "the gesture"
            print(f"fitting {what} (bundle adjustment over their frames) ...", file=sys.stderr)
        try:
            fit = calibrate_fit(rig, rec, iron, method=args.method, glide=glide)
        except InputError as exc:
            if iron is not None:
                raise
            # uncalibrated hard iron (tens of µT per sensor) looks like a wrong hand or motion
            raise InputError(exc.source, "no --iron was given, and the raw readings still "
                             "carry each sensor's hard and soft iron (make one with `maghand "
                             f"calibrate iron`); the fit said: {exc.problem}") from None
        save_fit(out, fit)
    if not args.quiet:
        bends = str(len(fit.extra["segments"]["bends"]))
        quality = (f"residual {fit.extra['residual_uT']:.2f} µT" if "residual_uT" in fit.extra
                   else "per-axis scale factors")
        held = fit.extra.get("glide")
        if isinstance(held, dict) and held.get("used"):
            bends = f"{bends} + {sum(h['pose'] != 'straight' for h in held['holds'])} glide"
        elif isinstance(held, dict):
            print(f"warning: the tendon glide was not used: {held['reason']}", file=sys.stderr)
        print(f"fit ({fit.method}): {bends} bends; gain {fit.gain:.3f}; background "
              f"{np.linalg.norm(fit.background_h_ut):.1f} µT; {quality} (noise "
              f"{fit.extra['noise_uT']:.2f} µT)", file=sys.stderr)
    return 0


def run_iron(args: argparse.Namespace) -> int:
    with Outputs({"RECORDING": args.recording, "--rig": args.rig}) as outputs:
        target = outputs.add(args.output, "iron calibration", "--output")
        rig = load_rig(args.rig) if args.rig else None
        rec = read_with_progress(args.recording, rig, args.quiet)
        cal, report = iron_from_figure8(rec, rig, args.method, args.min_coverage)
        save_iron(target, cal)
    out = args.output
    for sid, frames in report.dropped.items():
        rows = ", ".join(str(f + 1) for f in frames[:5]) + (" ..." if len(frames) > 5 else "")
        print(f"warning: sensor '{sid}': left out {len(frames)} reading(s) far off its sphere "
              f"(a glitch?) at data row(s) {rows} of {args.recording}", file=sys.stderr)
    for sid in report.missing:
        print(f"warning: sensor '{sid}' gave no readings; it is left out of {out}",
              file=sys.stderr)
    if not args.quiet and report.turned:
        turned = cal.extra.get("axes_turned_deg", {})
        print("axes aligned on the rig's rotations: " + (", ".join(
            f"{sid} turned {a:.2f}°" for sid, a in turned.items()) if turned else
            f"no sensor turned by {MIN_TURN_DEG}° or more"), file=sys.stderr)
    if not args.quiet:
        print(f"iron ({args.method}): field {cal.field_ut:.2f} µT; coverage "
              f"{100 * report.min_coverage:.0f} % (worst sensor); magnitude spread "
              f"{100 * report.max_spread:.2f} % (worst sensor)", file=sys.stderr)
    return 0
