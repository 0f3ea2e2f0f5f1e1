"""`maghand simulate`: a synthetic recording and its true poses."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from estimator.calibration.iron import save_iron
from estimator.cli.outputs import Outputs
from estimator.errors import InputError
from estimator.io import write_poses, write_recording
from estimator.rig import default_rig, load_rig, rig_from_dict
from estimator.simulate import MOTIONS, SimulationOptions, make_motion, simulate
from estimator.simulate.simulator import Orientation

#: the longest recording simulated (frames): 5.5 h at 50 Hz, a few hundred MB per array
MAX_FRAMES = 1_000_000
MAX_RATE_HZ = 10_000.0
LONGEST_DEFAULT_S = 71.0  # the longest motion's own duration (thesis)


def add_parser(sub: Any) -> None:
    p = sub.add_parser("simulate", help="simulate a recording from a rig and a motion",
                       description="Write a synthetic recording (docs/formats.md) and, beside it, "
                       "the true poses. The rig is taken as the true hand.")
    p.add_argument("--rig", help="rig JSON (default: the example rig of docs/formats.md)")
    p.add_argument("--motion", choices=sorted(MOTIONS), default="individual")
    p.add_argument("--duration", type=float, help="seconds (default: the motion's own)")
    p.add_argument("--rate", type=float, default=50.0, help="frames per second (default 50)")
    p.add_argument("-o", "--output", required=True, help="recording CSV to write")
    p.add_argument("--truth", help="true poses CSV (default: OUTPUT with .truth.csv)")
    p.add_argument("--measured-rig", help="write the rig as a caliper would measure it")
    p.add_argument("--true-iron", help="write the true iron calibration (for tests)")
    g = p.add_argument_group("what a real glove adds")
    g.add_argument("--noise-ut", type=float, default=0.0, help="sensor noise σ, µT")
    g.add_argument("--quantisation-ut", type=float, default=0.0, help="LSB size, µT")
    g.add_argument("--hard-iron-ut", type=float, default=0.0, help="offsets up to ±this, µT")
    g.add_argument("--soft-iron", type=float, default=0.0, help="soft iron up to ±this fraction")
    g.add_argument("--earth-field-ut", type=float, default=0.0, help="earth field magnitude")
    g.add_argument("--orientation", choices=("still", "turning", "figure8"),
                   help="of the hand (default: figure8 for --motion figure8, else still)")
    g.add_argument("--turning-deg", type=float, default=35.0, help="turning amplitude")
    g.add_argument("--imu", action="store_true", help="write qw,qx,qy,qz columns")
    g.add_argument("--caliper-error-mm", type=float, default=0.0,
                   help="measured bones and MCP centres off by up to this")
    g.add_argument("--sensor-error-mm", type=float, default=0.0,
                   help="measured sensor positions off by up to this")
    g.add_argument("--magnet-offset-mm", type=float, default=0.0,
                   help="magnet centre this far off the bone axis")
    g.add_argument("--remanence-scale", type=float, default=1.0,
                   help="true remanence / datasheet value")
    g.add_argument("--dropout", type=float, default=0.0, help="fraction of empty cells")
    g.add_argument("--model", choices=("cylinder", "dipole"), default="cylinder")
    g.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.rate) and args.rate > 0
            and (args.duration is None or (math.isfinite(args.duration) and args.duration > 0))):
        raise InputError("command line", "--rate and --duration must be positive numbers")
    if args.rate > MAX_RATE_HZ:
        raise InputError("command line", f"--rate {args.rate:g} Hz: a magnetometer reads at "
                         f"most {MAX_RATE_HZ:g} times a second")
    frames = (args.duration or LONGEST_DEFAULT_S) * args.rate
    if frames > MAX_FRAMES:
        raise InputError("command line", f"--duration × --rate gives {frames:.3g} frames; at "
                         f"most {MAX_FRAMES:,} are simulated (5.5 h at 50 Hz)")
    # a figure-eight turns the hand through every orientation: that is what the motion is for
    orientation: Orientation = args.orientation or ("figure8" if args.motion == "figure8"
                                                    else "still")
    truth_path = args.truth or str(Path(args.output).with_name(Path(args.output).stem
                                                               + ".truth.csv"))
    with Outputs({"--rig": args.rig}) as outputs:
        out = outputs.add(args.output, "recording", "--output")
        truth_out = outputs.add(truth_path, "true poses", "--truth")
        rig_out = outputs.add(args.measured_rig, "measured rig", "--measured-rig") \
            if args.measured_rig else None
        iron_out = outputs.add(args.true_iron, "true iron calibration", "--true-iron") \
            if args.true_iron else None
        rig = load_rig(args.rig) if args.rig else default_rig()
        options = SimulationOptions(
            noise_ut=args.noise_ut, quantisation_ut=args.quantisation_ut,
            hard_iron_ut=args.hard_iron_ut, soft_iron=args.soft_iron,
            earth_field_ut=args.earth_field_ut, orientation=orientation,
            turning_deg=args.turning_deg, imu=args.imu, caliper_error_mm=args.caliper_error_mm,
            sensor_error_mm=args.sensor_error_mm, magnet_offset_mm=args.magnet_offset_mm,
            remanence_scale=args.remanence_scale, dropout=args.dropout, model=args.model,
            seed=args.seed).validate("command line")
        sim = simulate(rig, make_motion(args.motion, args.rate, args.duration), options)
        measured = sim.measured_rig.to_dict()
        try:  # what is written must read back
            rig_from_dict(json.loads(json.dumps(measured)), "the measured rig")
        except InputError as exc:
            raise InputError("--caliper-error-mm", f"the errors asked for give a measured rig "
                             f"that is not a hand ({exc.problem})") from None
        write_recording(out, sim.recording)
        write_poses(truth_out, sim.truth)
        if rig_out is not None:
            rig_out.write_text(json.dumps(measured, indent=2) + "\n", encoding="utf-8")
        if iron_out is not None:
            save_iron(iron_out, sim.iron)
    print(f"wrote {sim.recording.n_frames} frames to {args.output} and the true poses to "
          f"{truth_path}", file=sys.stderr)
    return 0
