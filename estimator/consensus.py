"""The median of one recording's estimates on several rigs.

With four fingers on four sensors every frame has as many readings as angles, and the
calibration recordings leave several rigs that fit them about equally well (the fit's own,
one with the MCP centres freer, the gesture's alone: estimator.calibration.fit). A rig's
errors make up for one another only near the calibration's poses; elsewhere each rig has
wrong branches of its own (one finger's flexion credited to its neighbours), at different
moments. The median of three estimates, joint by joint and frame by frame, keeps the two
that agree where one has gone astray. bench/pipeline.py's 4/4-still gloves with the glide,
against the fit's own rig alone: seeds 0–9 4.33° → 3.55°, seeds 10–19 (held out)
4.52° → 3.28° (see docs/notes/2026-12-22-four-sensors.md, "The median of three rigs").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.solver.result import EstimateResult, FrameStatus

FloatArray = NDArray[np.float64]


def median_states(states: FloatArray) -> FloatArray:
    """states (R, F, K, 3) rad of R estimates, NaN where one failed → (F, K, 3): their median
    over the estimates that have a frame, NaN where none has."""
    finite = np.isfinite(states)
    have = np.any(finite, axis=0)
    filled = np.where(finite, states, np.nan)
    out = np.full(states.shape[1:], np.nan)
    if np.any(have):
        out[have] = np.nanmedian(filled[:, have], axis=0)
    return out


def consensus(results: Sequence[EstimateResult], model: _core.Model, y: FloatArray,
              mask: NDArray[np.bool_]) -> EstimateResult:
    """One result from several estimates of the same frames: the median states, the first
    result's background, messages and status (FAILED only where every estimate failed), and
    the residual of the median states under `model` (the first rig's), y (F, 3N) µT and
    mask (F, 3N) its readings."""
    first = results[0]
    n = first.n_frames
    states = median_states(np.stack([r.states for r in results]))
    solved = np.all(np.isfinite(states.reshape(n, -1)), axis=1)
    status = first.status.copy()
    status[~solved] = FrameStatus.FAILED
    status[solved & (status == FrameStatus.FAILED)] = FrameStatus.CONVERGED
    residual = np.full(n, np.nan)
    if np.any(solved):
        predicted = model.predict(np.ascontiguousarray(states.reshape(n, -1)[solved]))
        squared = np.where(mask[solved], (y[solved] - predicted) ** 2, 0.0)
        residual[solved] = np.sqrt(squared.sum(axis=1) / np.maximum(mask[solved].sum(axis=1), 1))
    reseeded = np.any(np.stack([r.reseeded for r in results]), axis=0)
    return replace(first, states=states, status=status, residual_ut=residual, reseeded=reseeded,
                   misfit=None, misfit_culprit="", rigs=len(results))
