"""How well a sensor layout sees each finger bend alone, against a neighbour mimicking it.

    .venv/bin/python bench/observability.py [--folder ../shared/data/sample-real4x8]
                                            [--noise 0.5] [--fitted]

For each layout (the bench's 4 and 8 sensor brackets; with the sample, its rig on each row of
four sensors and on all eight) and each finger bent alone along the path a test motion takes
(estimator.observability.PATH_DEG, the others straight): how far the readings move from the
open hand (|Δ|, µT, the norm over every reading), and how closely one other finger bending
alone reproduces that change (the best such flex and what it leaves, µT): the misreading the
estimator makes, a finger's flexion credited to its neighbour. Both also in σ of the noise
over the same readings (σ·√(3N)). Where the neighbour leaves about 1σ, the readings barely
tell the two apart: only the rig's accuracy and the motion prior can, and a rig a few µT off
(what the calibrations leave on four sensors) can pick the neighbour.

The layouts are the caliper rigs as given; with --fitted, the sample's rows are on the rig
that bench/rows.py fits (gesture and glide), which is what the estimate runs on.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import FOUR, rig_with
from bench.rows import ROWS, SAMPLE, one_row
from estimator.calibration.gesture import apply_fit_to_rig
from estimator.model import geometry
from estimator.observability import PATH_DEG, observability
from estimator.rig import Rig, load_rig


def layout(label: str, rig: Rig, sensors: list[str], noise_ut: float) -> None:
    """Print each finger's change and its best mimic's residual on these sensors."""
    seen = observability(geometry(rig, sensors=sensors), noise_ut)
    floor = seen.floor_ut
    print(f"{label}: {len(sensors)} sensors, noise over the readings {floor:.1f} µT")
    for k, finger in enumerate(seen.fingers):
        cells = [f"{mcp:.0f}/{pip:.0f}: |Δ| {seen.change[k, p]:5.1f} ({seen.change[k, p] / floor:4.1f}σ), "
                 f"{seen.neighbour[k][p]:6s} {seen.neighbour_deg[k, p, 0]:3.0f}/"
                 f"{seen.neighbour_deg[k, p, 1]:3.0f} leaves {seen.residual[k, p]:4.1f} "
                 f"({seen.residual[k, p] / floor:3.1f}σ)" for p, (mcp, pip) in enumerate(PATH_DEG)]
        print(f"    {finger:7s} " + "   ".join(cells))
    pairs = ", ".join(f"{a} from {b}" for a, b in seen.ambiguous()) or "none"
    print(f"    barely told apart (fit.json's observability): {pairs}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--folder", type=Path, default=SAMPLE)
    parser.add_argument("--noise", type=float, default=0.5, help="sensor noise σ (µT)")
    parser.add_argument("--fitted", action="store_true",
                        help="the sample's rows on their fitted rigs (bench/rows.py)")
    args = parser.parse_args()
    for n in (4, 8):
        rig = rig_with(n, FOUR)
        layout(f"the bench's bracket, {n} sensors", rig, list(rig.sensor_ids), args.noise)
    if not (args.folder / "rig.json").is_file():
        print(f"bench/observability.py: no sample rig at {args.folder}; the bench's only")
        return
    rig = load_rig(args.folder / "rig.json")
    for name, sensors in ROWS.items():
        if args.fitted:
            row = one_row(args.folder, sensors)
            layout(f"{args.folder.name}, {name}, fitted", apply_fit_to_rig(row.rig, row.fit),
                   sensors, args.noise)
        else:
            layout(f"{args.folder.name}, {name}", rig, sensors, args.noise)
    layout(f"{args.folder.name}, both rows", rig, list(rig.sensor_ids), args.noise)


if __name__ == "__main__":
    main()
