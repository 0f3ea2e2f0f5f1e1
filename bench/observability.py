"""How well a sensor layout sees each finger bend alone, against its neighbours mimicking it.

    .venv/bin/python bench/observability.py [--folder ../shared/data/sample-real4x8]
                                            [--noise 0.5] [--fitted]

For each layout (the bench's 4 and 8 sensor brackets; with the sample, its rig on each row of
four sensors and on all eight) and each finger bent alone along the path a test motion takes
(MCP/PIP 24/16°, 46/30°, 68/44°, the others straight): how far the readings move from the open
hand (|Δ|, µT, the norm over every reading), and how closely one other finger bending alone
reproduces that change (the best such flex and its residual, µT, from a grid and a bounded
least-squares polish): the misreading the estimator makes, a finger's flexion credited to its
neighbour. Both are also given against the noise over the same readings (σ·√(3N)). Where the
neighbour leaves about 1σ, the readings barely tell the two apart: only the rig's accuracy
and the motion prior can, and a rig a few µT off (what the calibrations leave on four sensors)
can pick the neighbour.

The layouts are the caliper rigs as given; with --fitted, the sample's rows are on the rig
that bench/rows.py fits (gesture and glide), which is what the estimate runs on.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import FOUR, rig_with
from bench.rows import ROWS, SAMPLE, one_row
from estimator import _core
from estimator.calibration.gesture import apply_fit_to_rig
from estimator.model import compiled_model, geometry
from estimator.rig import Rig, load_rig

FloatArray = NDArray[np.float64]
PATH_DEG = ((24.0, 16.0), (46.0, 30.0), (68.0, 44.0))  # MCP, PIP of the finger bent alone
GRID = 21  # grid points per angle of a mimicking finger


def bent(k: int, n_fingers: int, mcp_deg: float, pip_deg: float) -> FloatArray:
    """The state (3K,) rad with finger k at MCP/PIP and the others straight."""
    state = np.zeros((n_fingers, 3))
    state[k, :2] = np.radians([mcp_deg, pip_deg])
    return state.ravel()


def mimic(model: _core.Model, k: int, target: FloatArray) -> tuple[float, int, FloatArray]:
    """The lone flex of another finger (MCP, PIP from straight to the model's bounds,
    ab/adduction 0, finger k straight) whose readings come closest to `target` (3N,) µT: its
    residual norm (µT), the finger and its (MCP, PIP) rad. A grid, then bounded least squares
    from the best of each finger."""
    n_fingers = model.n_fingers
    lower, upper = model.bounds()
    best: tuple[float, int, FloatArray] = (np.inf, -1, np.zeros(2))
    for j in (j for j in range(n_fingers) if j != k):
        free = np.array([3 * j, 3 * j + 1])
        low, high = np.maximum(lower[free], 0.0), upper[free]

        def state_of(x: FloatArray, free: NDArray[np.intp] = free) -> FloatArray:
            state = np.zeros(3 * n_fingers)
            state[free] = x
            return state

        def residual(x: FloatArray) -> FloatArray:
            return np.asarray(model.predict(np.ascontiguousarray(state_of(x)[None]))[0]
                              - target)

        def jacobian(x: FloatArray, free: NDArray[np.intp] = free) -> FloatArray:
            return np.asarray(model.jacobian(np.ascontiguousarray(state_of(x)))[:, free])

        grid = np.array([[m, p] for m in np.linspace(low[0], high[0], GRID)
                         for p in np.linspace(low[1], high[1], GRID)])
        states = np.ascontiguousarray([state_of(x) for x in grid])
        start = grid[int(np.argmin(np.linalg.norm(model.predict(states) - target, axis=1)))]
        fitted = least_squares(residual, np.clip(start, low + 1e-9, high - 1e-9),
                               jac=jacobian, bounds=(low, high))
        norm = float(np.linalg.norm(fitted.fun))
        if norm < best[0]:
            best = (norm, j, np.asarray(fitted.x))
    return best


def layout(label: str, rig: Rig, sensors: list[str], noise_ut: float) -> None:
    """Print each finger's change and its best mimic's residual on these sensors."""
    geom = geometry(rig, sensors=sensors)
    model = compiled_model(geom)
    k_all = geom.n_fingers
    open_hand = model.predict(np.zeros((1, 3 * k_all)))[0]
    floor = noise_ut * np.sqrt(open_hand.size)
    print(f"{label}: {geom.n_sensors} sensors, noise over the readings {floor:.1f} µT")
    for k, finger in enumerate(geom.fingers):
        cells = []
        for mcp, pip in PATH_DEG:
            target = model.predict(bent(k, k_all, mcp, pip)[None])[0]
            norm, other, angles = mimic(model, k, target)
            cells.append(f"{mcp:.0f}/{pip:.0f}: |Δ| {np.linalg.norm(target - open_hand):5.1f}"
                         f" ({np.linalg.norm(target - open_hand) / floor:4.1f}σ), "
                         f"{geom.fingers[other]:6s} {np.degrees(angles[0]):3.0f}/"
                         f"{np.degrees(angles[1]):3.0f} leaves {norm:4.1f} ({norm / floor:3.1f}σ)")
        print(f"    {finger:7s} " + "   ".join(cells), flush=True)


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
