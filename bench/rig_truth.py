"""Is the fitted rig the true hand, and does its reported sd say how far off it is?

    .venv/bin/python bench/rig_truth.py [--gloves real4x8-5 sim:4/8-still:0 ...]
        [--variant gesture glide] [--list | --sensitivity]

A glove is a folder of ../shared/data/gloves, whose truth.json holds the true rig and the
magnet's mounting beyond the rig file, or a simulated one (`sim:SCENARIO:SEED`, the
simulator's true rig); each is calibrated as the command line does it (bench/uncertainty.py's
load_glove). For every rig parameter the fit reports (fit.json's `identifiability`: gain, MCP
centres, bones, magnet offsets, sensor positions) the true value is compared with the fitted
one and with the caliper's:

- **posterior**: the share of parameters whose fitted value lies within ±2 of its reported sd
  of the truth (about 95 % if the reported sd is honest);
- **prior**: the share whose caliper value lies within ±2 prior sd of the truth (how honest
  the prior widths are);
- **moved**: the share the fit brought closer to the truth than the caliper had them;
- the test recording's offline error (mean absolute MCP, PIP, ab/adduction, degrees) with the
  fitted calibration, and with the true rig held through the same gesture fit (the
  figure-eight's iron, the open hand anchored on the rest as every fit does): how much of the
  error is the rig's.

The harsh gloves' magnet tilt (its direction is not in truth.json) and DIP ratio cannot be put
into the true rig: their "true rig" error still carries them. The pooled figures follow per
kind of parameter (gain, MCP centres, bones, magnet offsets, sensor positions), for the
chosen-on and the reported-on sets of bench/uncertainty.py. --list prints every parameter;
--sensitivity instead prints, per glove, the error with the true rig and with each kind of
parameter put back at its caliper value: what each kind's caliper error costs.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.pipeline import Takes, make_takes, scenario
from bench.uncertainty import CHOSEN_ON, GLOVES, REPORTED_ON, SIM_SECONDS, load_glove
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.calibration.iron import IronCalibration
from estimator.calibration.selfcal import HELD, Priors
from estimator.errors import InputError
from estimator.io import read_recording
from estimator.pipeline import estimate_recording
from estimator.rig import Rig, rig_from_dict
from estimator.solver import EstimateOptions

AXES = "xyz"
BONES = ("proximal", "middle", "distal")


FloatArray = NDArray[np.float64]
#: a fit that holds the rig where it is given and only anchors the open hand on the rest
HOLD_RIG = Priors(gain=HELD, mcp_m=HELD, bone_m=HELD, magnet_m=HELD, sensor_m=0.0)


def true_rig(name: str) -> Rig:
    """The glove's true rig: truth.json's rig with the magnet's dorsal mounting and true
    remanence, or the simulator's."""
    if name.startswith("sim:"):
        return sim_takes(name).test.true_rig
    truth = json.loads((GLOVES / name / "truth.json").read_text())
    rig = rig_from_dict(truth["rig"], f"{name}/truth.json")
    extra = truth["magnet_extra"]
    dorsal = float(extra.get("dorsal_offset_mm", 0.0)) / 1e3
    return replace(rig, magnet=replace(rig.magnet, remanence=float(extra["remanence_T"])),
                   fingers={f: replace(finger, magnet_offset=(0.0, 0.0, dorsal))
                            for f, finger in rig.fingers.items()})


@cache
def sim_takes(name: str) -> Takes:
    """The simulated glove `sim:SCENARIO:SEED` (its true rig and gesture), made once."""
    _, which, seed = name.split(":")
    return make_takes(scenario(which), int(seed), SIM_SECONDS)


def exact_fit(name: str, rig: Rig, iron: IronCalibration) -> FitCalibration:
    """The gesture's fit with the rig held at `rig` (the open hand anchored on the rest
    readings, as every fit does): what the fit would give if it found the true hand."""
    gesture = sim_takes(name).gesture if name.startswith("sim:") else \
        read_recording(GLOVES / name / "gesture.csv", rig)
    return calibrate_fit(rig, gesture, iron, priors=HOLD_RIG)


def true_values(caliper: Rig, truth: Rig) -> dict[str, float]:
    """What each of the fit's reported parameters is on the true hand, in the fit's display
    units (identifiability: gain as a factor, lengths as mm changes from the caliper rig)."""
    out = {"gain": truth.magnet.remanence / caliper.magnet.remanence}
    for f, cal in caliper.fingers.items():
        real = truth.fingers[f]
        for a, c, t in zip(AXES, cal.mcp, real.mcp, strict=True):
            out[f"{f}_mcp_{a}_mm"] = 1e3 * (t - c)
        for b, c, t in zip(BONES, cal.bones, real.bones, strict=True):
            out[f"{f}_{b}_mm"] = 1e3 * (t - c)
        out[f"{f}_magnet_lateral_mm"] = 1e3 * (real.magnet_offset[1] - cal.magnet_offset[1])
        out[f"{f}_magnet_dorsal_mm"] = 1e3 * (real.magnet_offset[2] - cal.magnet_offset[2])
    positions = {s.id: s.position for s in truth.sensors}
    for s in caliper.sensors:
        for a, c, t in zip(AXES, s.position, positions[s.id], strict=True):
            out[f"{s.id}_position_{a}_mm"] = 1e3 * (t - c)
    return out


#: the parameters' kinds, by what their names end with or hold
KINDS = {"gain": "gain", "_mcp_": "MCP centre", "_proximal_": "bone", "_middle_": "bone",
         "_distal_": "bone", "_magnet_": "magnet offset", "_position_": "sensor position"}


def kind(name: str) -> str:
    return next(k for part, k in KINDS.items() if part in name)


@dataclass(frozen=True)
class Row:
    """One fit against the truth: per parameter (names) the fitted value's distance from the
    truth in reported sd (z), the caliper's in prior sd (caliper_z) and whether the fit moved
    it closer (moved); the test's offline error with the fit and with the true rig."""

    glove: str
    variant: str
    error_fit: float
    error_true_rig: float
    names: list[str]
    z: FloatArray
    caliper_z: FloatArray
    moved: NDArray[np.bool_]

    def share(self) -> tuple[float, float, float]:
        """(fitted within ±2 reported sd, caliper within ±2 prior sd, moved closer) shares."""
        return (float(np.mean(np.abs(self.z) <= 2.0)),
                float(np.mean(np.abs(self.caliper_z) <= 2.0)), float(np.mean(self.moved)))


def mean_error(angles: FloatArray, truth: FloatArray) -> float:
    return float(np.nanmean(np.abs(angles - truth)[:, :, [0, 1, 3]]))


def compare(name: str, variant: str, listing: bool) -> Row:
    glove = load_glove(name, variant == "glide")
    if glove.fit is None:
        raise InputError(name, "the fit failed")
    real = true_rig(name)
    truth = true_values(glove.rig, real)
    reported = glove.fit.extra["identifiability"]
    z: list[float] = []
    caliper_z: list[float] = []
    moved: list[bool] = []
    names: list[str] = []
    for key, entry in reported.items():
        if key not in truth or entry["prior_sd"] is None:
            continue
        value = float(entry["value"])
        caliper = 1.0 if key == "gain" else 0.0
        z.append((value - truth[key]) / max(float(entry["sd"]), 1e-9))
        caliper_z.append((caliper - truth[key]) / float(entry["prior_sd"]))
        moved.append(abs(value - truth[key]) < abs(caliper - truth[key]))
        names.append(key)
        if listing:
            print(f"  {key:24s} true {truth[key]:+8.3f}  fitted {value:+8.3f} ± {entry['sd']:.3f}"
                  f"  (prior ± {entry['prior_sd']:.3f})  z {z[-1]:+6.1f}")
    options = EstimateOptions()
    fitted = estimate_recording(glove.rig, glove.test, options, iron=glove.iron, fit=glove.fit)
    exact = estimate_recording(real, glove.test, options, iron=glove.iron,
                               fit=exact_fit(name, real, glove.iron))
    return Row(name, variant, mean_error(fitted.poses().angles, glove.truth),
               mean_error(exact.poses().angles, glove.truth), names, np.array(z),
               np.array(caliper_z), np.array(moved))


def show(row: Row) -> None:
    worst = int(np.argmax(np.abs(row.z)))
    posterior, prior, moved = row.share()
    print(f"{row.glove:16s} {row.variant:8s} {row.error_fit:6.2f}° {row.error_true_rig:6.2f}°"
          f"  {100 * posterior:5.1f} %  {100 * prior:5.1f} %  {100 * moved:5.1f} %"
          f"  {row.names[worst]} z {row.z[worst]:+.1f}", flush=True)


def summary(title: str, rows: list[Row]) -> None:
    """Pooled over the rows: errors, then per kind of parameter the three shares and the
    median |z|."""
    if not rows:
        return
    errors = [r.error_fit for r in rows]
    print(f"{title}: {len(rows)} fits, error mean {np.mean(errors):.2f}° worst "
          f"{np.max(errors):.2f}°, with the true rig {np.mean([r.error_true_rig for r in rows]):.2f}°")
    kinds = np.array([kind(n) for r in rows for n in r.names])
    z_all = np.concatenate([r.z for r in rows])
    cz_all = np.concatenate([r.caliper_z for r in rows])
    mv_all = np.concatenate([r.moved for r in rows])
    for k in ["all", *dict.fromkeys(KINDS.values())]:
        keep = np.ones(kinds.size, bool) if k == "all" else kinds == k
        z, cz, mv = z_all[keep], cz_all[keep], mv_all[keep]
        if z.size:
            print(f"    {k:16s} {z.size:4d}: within ±2 reported sd {100 * np.mean(np.abs(z) <= 2):5.1f} %"
                  f" (median |z| {np.median(np.abs(z)):4.1f}), caliper within ±2 prior sd "
                  f"{100 * np.mean(np.abs(cz) <= 2):5.1f} % (median {np.median(np.abs(cz)):4.1f}),"
                  f" moved closer {100 * np.mean(mv):5.1f} %")


def caliper_in(real: Rig, caliper: Rig, which: str) -> Rig:
    """The true rig with one kind of parameter (KINDS' values) back at the caliper's."""
    if which == "gain":
        return replace(real, magnet=replace(real.magnet, remanence=caliper.magnet.remanence))
    if which == "sensor position":
        at = {s.id: s.position for s in caliper.sensors}
        return replace(real, sensors=tuple(replace(s, position=at[s.id]) for s in real.sensors))
    field = {"MCP centre": "mcp", "bone": "bones", "magnet offset": "magnet_offset"}[which]
    return replace(real, fingers={f: replace(finger, **{field: getattr(caliper.fingers[f], field)})
                                  for f, finger in real.fingers.items()})


def sensitivity(name: str) -> None:
    """The test's offline error with the true rig, and with each kind of parameter back at
    the caliper's (held through the gesture fit): what each kind's caliper error costs."""
    glove = load_glove(name, False)
    real = true_rig(name)
    errors = {}
    for which in ["none", *dict.fromkeys(KINDS.values())]:
        rig = real if which == "none" else caliper_in(real, glove.rig, which)
        result = estimate_recording(rig, glove.test, EstimateOptions(), iron=glove.iron,
                                    fit=exact_fit(name, rig, glove.iron))
        errors[which] = mean_error(result.poses().angles, glove.truth)
    print(f"{name:16s} " + "  ".join(f"{k}: {v:.2f}°" for k, v in errors.items()), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--gloves", nargs="+", help="default: the chosen-on and reported-on sets")
    parser.add_argument("--variant", nargs="+", default=["gesture", "glide"],
                        choices=["gesture", "glide"])
    parser.add_argument("--list", action="store_true", help="print every parameter")
    parser.add_argument("--sensitivity", action="store_true",
                        help="the error with the true rig and each kind back at the caliper's")
    args = parser.parse_args()
    names = [n for n in args.gloves or CHOSEN_ON + REPORTED_ON
             if n.startswith("sim:") or (GLOVES / n).is_dir()]
    if args.sensitivity:
        for name in names:
            try:
                sensitivity(name)
            except InputError as error:
                print(f"{name:16s} not calibrated: {error}", flush=True)
        return
    print(f"{'glove':16s} {'variant':8s} {'error':>7s} {'true rig':>8s}  {'±2 sd':>7s}"
          f"  {'prior':>7s}  {'moved':>7s}  worst parameter")
    rows: list[Row] = []
    for name in names:
        for variant in args.variant:
            try:
                row = compare(name, variant, args.list)
            except InputError as error:
                print(f"{name:16s} {variant:8s} not calibrated: {error}", flush=True)
                continue
            show(row)
            rows.append(row)
    for variant in args.variant:
        for title, group in (("chosen on", CHOSEN_ON), ("reported on", REPORTED_ON),
                             ("these gloves", names)):
            summary(f"{variant}, {title}",
                    [r for r in rows if r.variant == variant and r.glove in group])


if __name__ == "__main__":
    main()
