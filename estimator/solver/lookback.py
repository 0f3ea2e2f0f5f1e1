"""The repair's causal half, for live use: re-examine the last moments when they fit badly.

The offline repair (estimator.solver.repair) finds stretches the filter followed on a wrong
branch — a finger's flexion credited to its neighbour — from the χ² summed over a window, and
re-tracks them with hindsight. Live, only the past is there, but the same test works on the
window that has just gone by: when its χ² is clearly above its degrees of freedom, candidate
branches are taken from multistart solves at the window's worst frame and tracked back to the
window's start and forward to the newest frame; a candidate that fits the window clearly
better than the filter's own branch tracked the same way, and is more probable as a whole
(repair's scoring), replaces the filter's state, so the next poses continue from it. After a
look, LookBack waits a window before the next one, twice as long after each look in a row
that found nothing (up to 8 windows), so a glove the model fits less well is not searched
again and again (a look: about 100 solves and a few short tracks).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.solver.repair import (
    RepairSettings,
    _candidates,
    _objective_on,
    _Segment,
    _track_from,
    scoring,
)
from estimator.solver.rows import READING, residuals
from estimator.threads import Runner

FloatArray = NDArray[np.float64]
#: the longest pause after fruitless looks, in powers of two of the window (0.3 s → 2.4 s)
MAX_BACKOFF = 3


@dataclass(frozen=True)
class LookBackSettings:
    """window_s: the stretch looked back over (s); z: its χ² excess over the readings, in
    standard deviations, that starts a look; candidates: branches tried; min_gain: data χ² a
    candidate must save per frame of the window to be taken (four times the offline repair's:
    with no hindsight past the newest frame, a wrong branch that fits a short window a little
    better is easier to take; chosen on bench/live.py's gloves, see
    docs/notes/2026-12-22-live-estimation.md)."""

    window_s: float = 0.3
    z: float = 4.0
    candidates: int = 3
    min_gain: float = 2.0


class LookBack:
    """The last window's frames as the filter gave them; `after_frame` is called once per
    filtered frame and returns the state (3K,) to show for it (the filter's, or a better
    branch's, which the tracker then holds)."""

    def __init__(self, model: _core.Model, seeds: FloatArray,
                 pose_prior: tuple[FloatArray, FloatArray, FloatArray],
                 settings: LookBackSettings | None = None) -> None:
        self._model = model
        self._seeds = seeds
        self._pose_prior = pose_prior
        self.settings = settings or LookBackSettings()
        # per frame: t, y, mask, state, and its squared residual (µT²) and readings, computed
        # once when the frame comes in (the window's test then only adds them up)
        self._frames: deque[tuple[float, FloatArray, NDArray[np.uint8], FloatArray, float,
                                  int]] = deque()
        self._wait = 0
        self._fruitless = 0  # looks in a row that found no better branch
        self.looks = 0  # work counters, for benchmarks
        self.taken = 0

    def clear(self) -> None:
        """Forget the window (the filter restarted)."""
        self._frames.clear()
        self._wait = 0

    def after_frame(self, run: Runner, tracker: _core.Tracker, t: float, y: FloatArray,
                    mask: NDArray[np.uint8], state: FloatArray) -> FloatArray:
        """y (3N,) and mask (3N,) as the solver saw them, state (3K,) the filter's; the
        tracker is the live one, positioned after this frame."""
        window = max(3, round(self.settings.window_s / max(tracker.nominal_dt, 1e-6)))
        finite = bool(np.all(np.isfinite(state)))
        squared = float(np.sum(residuals(y[None], self._model.predict(
            np.ascontiguousarray(state[None])), mask[None]) ** 2)) if finite else np.inf
        self._frames.append((t, y, mask, state, squared, int(np.sum(mask == READING))))
        while len(self._frames) > window:
            self._frames.popleft()
        if self._wait > 0:
            self._wait -= 1
            return state
        if len(self._frames) < window:
            return state
        squares = np.array([f[4] for f in self._frames])
        if not np.all(np.isfinite(squares)):
            return state
        chi2 = squares / tracker.noise_ut ** 2
        dof = float(sum(f[5] for f in self._frames))
        if float(np.sum(chi2)) - dof <= self.settings.z * np.sqrt(2.0 * max(dof, 1.0)):
            self._fruitless = 0
            return state
        ts = np.array([f[0] for f in self._frames])
        ys = np.ascontiguousarray([f[1] for f in self._frames])
        masks = np.ascontiguousarray([f[2] for f in self._frames], dtype=np.uint8)
        states = np.ascontiguousarray([f[3] for f in self._frames])
        # a fruitless look says the window's misfit is the model's, not a wrong branch: each
        # one in a row doubles the pause, up to 2**MAX_BACKOFF windows
        self._wait = window << min(self._fruitless, MAX_BACKOFF)
        self.looks += 1
        better = self._look(run, tracker, ts, ys, masks, states, chi2)
        if better is None:
            self._fruitless += 1
            return state
        self._fruitless = 0
        self.taken += 1
        self._frames.clear()  # the window's poses were the old branch's
        return better

    def _look(self, run: Runner, tracker: _core.Tracker, t: FloatArray, y: FloatArray,
              mask: NDArray[np.uint8], states: FloatArray, chi2: FloatArray) -> FloatArray | None:
        """A better branch's state at the newest frame, the tracker moved onto it; else None."""
        n, p = states.shape
        m = int(np.argmax(chi2))
        dt = float(np.median(np.diff(t)))
        init_cov, costs = scoring(self._model, tracker, dt, self._pose_prior)
        cands = _candidates(run, self._model, y[m], mask[m], states[m], float(chi2[m]),
                            [np.zeros(p), states[0]], self._seeds, tracker.noise_ut,
                            tracker.max_iter, self.settings.candidates)
        if not cands:
            return None
        repair_settings = RepairSettings(min_gain=self.settings.min_gain)
        segment = _Segment(self._model, tracker, m, t, y, mask, init_cov, costs, repair_settings)
        # the filter's own branch, tracked the same way: smoothed over the window it fits
        # better than the filtered poses did, and a candidate has to beat it on equal terms
        own = segment.tracks(run, [states[m]], (0, n))[0]
        found = segment.better(run, cands, (0, n), _objective_on(self._model, own, y, mask,
                                                                 (0, n), m, costs))
        best = min((f for f in found if f is not None), key=lambda f: f[1], default=None)
        if best is None:
            return None
        # the filter goes on from the winner: its filtered state at the newest frame
        moved = tracker.copy()
        _track_from(moved, best[0][m], y[m:], mask[m:], t[m:], init_cov)
        z, cov, t_last, initialised = moved.state()
        tracker.set_state(z, cov, t_last, initialised)
        return np.asarray(z[:p], dtype=float)
