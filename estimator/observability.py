"""How well a rig's sensors tell one finger's flexion from a neighbour's.

Four fingers on four sensors give as many readings as angles, and the estimator's worst
mistake there is a finger's flexion credited to a neighbour. Whether the readings can prevent
it depends on the layout: each finger is bent alone along a test motion's path, and the lone
flex of another finger that comes closest to the same readings is found. Where that neighbour
leaves about the noise over the readings, only the rig's accuracy and the motion prior decide
which finger bent. On sample-real4x8's back row (s4–s7, 25 mm further from the knuckles than
the front row) the ring finger's flex at MCP/PIP 46°/30° moves the twelve readings by 6.9 µT
and the middle finger's reproduces it to 0.9σ; on the front row 30.8 µT and 4.5σ
(bench/observability.py; see docs/notes/2026-12-22-four-sensors.md, "The observability report").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from estimator import _core
from estimator.model import Geometry, compiled_model

FloatArray = NDArray[np.float64]
#: MCP, PIP (degrees) of the finger bent alone: the start, middle and end of a lone flex
PATH_DEG = ((24.0, 16.0), (46.0, 30.0), (68.0, 44.0))
#: the path point the report judges on: half-way, where a flex is well under way
JUDGED = 1
#: a neighbour that reproduces the judged flex within this many σ of the noise over the
#: readings is reported (sample-real4x8's back row: index, middle and ring 0.7–1.1σ; its front
#: row and the bench's brackets 2.1σ or more; bench/observability.py --fitted)
MIN_SIGMA = 1.5
GRID = 21  # grid points per angle of a mimicking finger


def bent(k: int, n_fingers: int, mcp_deg: float, pip_deg: float) -> FloatArray:
    """The state (3K,) rad with finger k at MCP/PIP (degrees) and the others straight."""
    state = np.zeros((n_fingers, 3))
    state[k, :2] = np.radians([mcp_deg, pip_deg])
    return state.ravel()


def mimic(model: _core.Model, k: int, target: FloatArray) -> tuple[float, int, FloatArray]:
    """The lone flex of a finger other than k (MCP, PIP from straight to the model's bounds,
    ab/adduction 0, the rest straight) whose readings come closest to `target` (3N,) µT:
    its residual norm (µT), the finger's index and its (MCP, PIP) rad. A grid, then bounded
    least squares from each finger's best grid point."""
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


@dataclass(frozen=True)
class Observability:
    """Per finger and PATH_DEG point: change (K, P) µT, the readings' move from the open hand
    (norm over every reading); neighbour (K, P), the finger whose lone flex comes closest;
    residual (K, P) µT, what it leaves; neighbour_deg (K, P, 2), its MCP, PIP. floor_ut: the
    noise over the readings, σ·√(3N)."""

    fingers: list[str]
    change: FloatArray
    neighbour: list[list[str]]
    residual: FloatArray
    neighbour_deg: FloatArray
    floor_ut: float

    def ambiguous(self) -> list[tuple[str, str]]:
        """(finger, neighbour) pairs whose judged flex the neighbour reproduces within
        MIN_SIGMA of the noise."""
        return [(f, self.neighbour[k][JUDGED]) for k, f in enumerate(self.fingers)
                if self.residual[k, JUDGED] < MIN_SIGMA * self.floor_ut]

    def to_dict(self) -> dict[str, Any]:
        """For fit.json: per finger the judged flex, its change and its best neighbour, in µT
        and in σ of the noise over the readings; and the ambiguous pairs."""
        mcp, pip = PATH_DEG[JUDGED]
        return {"flex_deg": [mcp, pip], "noise_over_readings_uT": round(self.floor_ut, 3),
                "min_sigma": MIN_SIGMA,
                "fingers": {f: {"change_uT": round(float(self.change[k, JUDGED]), 2),
                                "neighbour": self.neighbour[k][JUDGED],
                                "neighbour_residual_uT": round(float(self.residual[k, JUDGED]), 2),
                                "neighbour_sigma": round(float(self.residual[k, JUDGED]
                                                               / self.floor_ut), 2)}
                            for k, f in enumerate(self.fingers)},
                "ambiguous": [list(pair) for pair in self.ambiguous()]}


def observability(geom: Geometry, noise_ut: float) -> Observability:
    """Each finger of a geometry with two or more fingers bent alone along PATH_DEG, against
    its best-mimicking neighbour, at sensor noise σ = noise_ut (µT)."""
    model = compiled_model(geom)
    k_all = geom.n_fingers
    open_hand = model.predict(np.zeros((1, 3 * k_all)))[0]
    change = np.zeros((k_all, len(PATH_DEG)))
    residual = np.zeros_like(change)
    angles = np.zeros((k_all, len(PATH_DEG), 2))
    names: list[list[str]] = []
    for k in range(k_all):
        row = []
        for p, (mcp, pip) in enumerate(PATH_DEG):
            target = model.predict(bent(k, k_all, mcp, pip)[None])[0]
            residual[k, p], other, x = mimic(model, k, target)
            change[k, p] = np.linalg.norm(target - open_hand)
            angles[k, p] = np.degrees(x)
            row.append(geom.fingers[other])
        names.append(row)
    return Observability(list(geom.fingers), change, names, residual, angles,
                         float(noise_ut * np.sqrt(open_hand.size)))
