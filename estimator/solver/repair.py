"""Segment repair: find stretches the tracker followed on a wrong branch and re-track them.

A finger that starts moving from the open hand passes a near-singular pose where "this
finger moved" and "another finger moved" fit one frame almost equally well. The filter may
commit to the wrong branch and hold it: each frame's residual is then only a little above the
noise, too little for the per-frame χ² test, but summed over a window it is unmistakable.
Here such windows are found, candidate branches are taken from multistart solves at the
segment's worst-fitting frame, each candidate is tracked (and smoothed) forward and
backward from there, and a candidate replaces the tracked states over the padded segment when
it fits the data clearly better and is more probable as a whole (data χ² plus the motion
prior's cost of the track). The same is then tried from the segment's strongest-field frame
(anchor_frames), against what the first search left (_Segment.search).

The candidates' solves and tracks are independent: they run side by side (estimator.threads),
each track on its own copy of the tracker, and are combined in the order a single thread
would take them, so the result does not depend on the number of threads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimator import _core, threads
from estimator.solver.rows import READING, residuals
from estimator.threads import Runner

FloatArray = NDArray[np.float64]
Mask = NDArray[np.uint8]


@dataclass(frozen=True)
class RepairSettings:
    """window_s: length of the χ² window (s); z: its excess over the degrees of freedom, in
    standard deviations, that flags a segment; pad_s: time re-tracked either side of a flagged
    stretch (s); candidates: branches tried per segment; min_gain: data χ² a candidate must
    save per frame of the segment to be taken; rounds: repair passes; strongest: also search
    each segment at its strongest-field frame, not only at its worst-fitting one."""

    window_s: float = 0.5
    z: float = 4.0
    pad_s: float = 1.0
    candidates: int = 3
    min_gain: float = 0.5
    rounds: int = 2
    strongest: bool = True


def flagged_segments(chi2: FloatArray, dof: FloatArray, window: int, z: float) -> list[tuple[int, int]]:
    """Half-open frame ranges [a, b) whose χ² over `window` frames is more than z sd above its
    degrees of freedom; overlapping ranges are merged."""
    n = chi2.shape[0]
    w = min(window, n)
    if w < 2:
        return []
    kernel = np.ones(w)
    c = np.convolve(np.nan_to_num(chi2), kernel, mode="valid")
    d = np.convolve(dof, kernel, mode="valid")
    hot = (c - d) > z * np.sqrt(2.0 * np.maximum(d, 1.0))
    segments: list[tuple[int, int]] = []
    start = -1
    for i, flag in enumerate(np.append(hot, False)):
        if flag and start < 0:
            start = i
        elif not flag and start >= 0:
            end = i - 1 + w
            if segments and start <= segments[-1][1]:
                segments[-1] = (segments[-1][0], end)  # overlapping: one segment
            else:
                segments.append((start, end))
            start = -1
    return segments


def _candidates(run: Runner, model: _core.Model, y: FloatArray, mask: Mask, current: FloatArray,
                current_chi2: float, anchors: list[FloatArray], seeds: FloatArray,
                noise_ut: float, max_iter: int, count: int) -> list[FloatArray]:
    """Distinct per-frame minima that fit the frame better than the current state, best
    first, other than the current branch. Starts: every finger at each seed; one finger at a
    seed with the others as now, or as in each anchor (the open hand, the segment's edges: a
    single finger moving while the rest hold still)."""
    k = model.n_fingers
    starts = [current.copy()]
    starts += [np.tile(seed, k) for seed in seeds]
    for finger in range(k if k > 1 else 0):
        for base in [current, *anchors]:
            for seed in seeds:
                s = base.copy()
                s[3 * finger:3 * finger + 3] = seed
                starts.append(s)

    def solve(chunk: list[FloatArray]) -> list[tuple[FloatArray, float]]:
        out = []
        for x0 in chunk:
            x, _, chi2 = model.solve_frame(y, mask, np.ascontiguousarray(x0), noise_ut, max_iter)
            out.append((x, float(chi2)))
        return out

    size = -(-len(starts) // threads.WORKERS)
    chunks = [starts[i:i + size] for i in range(0, len(starts), size)]
    solved: list[tuple[float, FloatArray]] = []
    for x, chi2 in (item for part in run(solve, chunks) for item in part):
        if np.all(np.isfinite(x)) and np.isfinite(chi2) and chi2 < current_chi2:
            solved.append((chi2, x))
    solved.sort(key=lambda item: item[0])
    distinct: list[FloatArray] = [current]
    for _, x in solved:
        if all(np.max(np.abs(x - other)) > np.radians(3.0) for other in distinct):
            distinct.append(x)
        if len(distinct) > count:
            break
    return distinct[1:]


def _track_from(tracker: _core.Tracker, x: FloatArray, y: FloatArray, mask: Mask, t: FloatArray,
                init_cov: FloatArray) -> FloatArray:
    """Smoothed states over frames 0.. of (y, mask, t), starting from state x at frame 0."""
    p = x.shape[0]
    z = np.concatenate([x, np.zeros(p)])
    dt = float(t[1] - t[0]) if t.shape[0] > 1 else tracker.nominal_dt
    tracker.set_state(z, init_cov, float(t[0]) - dt, True)
    states, *_ = tracker.run(y, mask, t, True, y.shape[0])
    return states


@dataclass(frozen=True)
class _Costs:
    """What a track is scored with: the noise σ (µT), the variance of a second difference of
    the angles under the constant-velocity model, ≈ ⅔ q dt³ (roughness_var), and the static
    pose prior's weights 1/σ² (3K,) around pose_mean (0 where there is none), with the angle
    (3K,) rad where its wider component's weights pose_wide_w take over (inf: Gaussian;
    Tracker.set_pose_prior), and the model's one-sided prior below soft_lower with weights
    soft_w (3K,) (hyperextension)."""

    noise_ut: float
    roughness_var: float
    pose_mean: FloatArray
    pose_w: FloatArray
    pose_yield: FloatArray
    pose_wide_w: FloatArray
    soft_lower: FloatArray
    soft_w: FloatArray

    def pose_cost(self, states: FloatArray) -> float:
        """Twice the static pose prior's negative log density of the states (F, 3K) rad, up
        to a constant."""
        d2 = (states - self.pose_mean) ** 2
        mixed = np.isfinite(self.pose_yield)
        a2 = np.where(mixed, self.pose_yield, 0.0) ** 2
        wide = -(self.pose_w - self.pose_wide_w) * a2 / 2 - self.pose_wide_w * d2 / 2
        rho = np.where(mixed, -2.0 * np.logaddexp(-self.pose_w * d2 / 2, wide),
                       self.pose_w * d2)
        return float(np.sum(rho))


def _objective(model: _core.Model, states: FloatArray, y: FloatArray, mask: Mask,
               costs: _Costs, joint: int) -> tuple[float, float]:
    """(χ² of the data, that plus the priors' cost of the track). The second differences
    around frame `joint`, where a candidate's two half-tracks meet, are left out (for every
    track alike)."""
    predicted = model.predict(np.ascontiguousarray(states))
    data = float(np.sum(residuals(y, predicted, mask) ** 2)) / costs.noise_ut ** 2
    d2 = np.sum(np.diff(states, n=2, axis=0) ** 2, axis=1)
    d2[max(0, joint - 2):joint + 1] = 0.0
    pose = costs.pose_cost(states)
    below = np.minimum(states - costs.soft_lower, 0.0)
    pose += float(np.sum(costs.soft_w * below ** 2))
    return data, data + float(np.sum(d2)) / costs.roughness_var + pose


def _objective_on(model: _core.Model, states: FloatArray, y: FloatArray, mask: Mask,
                  span: tuple[int, int], joint: int, costs: _Costs) -> tuple[float, float]:
    """_objective of states (F, 3K) over frames span = [lo, hi), joint given as a frame index."""
    lo, hi = span
    return _objective(model, states[lo:hi], y[lo:hi], mask[lo:hi], costs, joint - lo)


@dataclass(frozen=True)
class _Segment:
    """What the candidate tracks of one flagged segment share: m, the frame they start from."""

    model: _core.Model
    tracker: _core.Tracker
    m: int
    t: FloatArray
    y: FloatArray
    mask: Mask
    init_cov: FloatArray
    costs: _Costs
    settings: RepairSettings

    def half(self, x: FloatArray, forward: bool, span: tuple[int, int]) -> FloatArray:
        """x at frame m tracked and smoothed to the end of span [lo, hi) (forward) or back to
        its start, in that direction, on a copy of the tracker."""
        lo, hi = span
        tracker = self.tracker.copy()
        m = self.m
        if forward:
            return _track_from(tracker, x, self.y[m:hi], self.mask[m:hi], self.t[m:hi],
                               self.init_cov)
        rev = slice(m, lo - 1 if lo > 0 else None, -1)
        return _track_from(tracker, x, np.ascontiguousarray(self.y[rev]),
                           np.ascontiguousarray(self.mask[rev]), np.ascontiguousarray(-self.t[rev]),
                           self.init_cov)

    def tracks(self, run: Runner, starts: list[FloatArray], span: tuple[int, int]
               ) -> list[FloatArray]:
        """Each state at frame m tracked over span [lo, hi): forward and backward from m, the
        halves side by side, joined at m."""
        jobs = [(x, forward) for x in starts for forward in (True, False)]
        halves = run(lambda job: self.half(job[0], job[1], span), jobs)
        return [np.concatenate([backward[:0:-1], forward])
                for forward, backward in zip(halves[0::2], halves[1::2], strict=True)]

    def better(self, run: Runner, cands: list[FloatArray], span: tuple[int, int],
               current: tuple[float, float]) -> list[tuple[FloatArray, float] | None]:
        """Each candidate tracked over span — forward and backward from m, the halves side by
        side — with its objective, when it beats the current states' objective there
        (`current`): a better fit to the data by a clear margin, and more probable as a whole."""
        lo, hi = span
        out: list[tuple[FloatArray, float] | None] = []
        for track in self.tracks(run, cands, span):
            data, total = _objective(self.model, track, self.y[lo:hi], self.mask[lo:hi],
                                     self.costs, self.m - lo)
            gain = current[0] - data > self.settings.min_gain * (hi - lo)
            out.append((track, total) if gain and total < current[1] else None)
        return out

    def search(self, run: Runner, states: FloatArray, chi2_m: float, span: tuple[int, int],
               window: int, seeds: FloatArray) -> FloatArray | None:
        """The best candidate track over span [lo, hi) from the other branches at frame m
        (where the states' χ² is chi2_m), when it beats the states there (see better); else
        None."""
        lo, hi = span
        m = self.m
        anchors = [np.zeros(states.shape[1]), states[lo], states[hi - 1]]
        cands = _candidates(run, self.model, self.y[m], self.mask[m], states[m], chi2_m, anchors,
                            seeds, self.tracker.noise_ut, self.tracker.max_iter,
                            self.settings.candidates)
        # a cheap screen over a short window around m, then the whole padded segment
        near = (max(lo, m - 2 * window), min(hi, m + 2 * window))
        screened = self.better(run, cands, near, _objective_on(self.model, states, self.y,
                                                               self.mask, near, m, self.costs))
        cands = [x for x, ok in zip(cands, screened, strict=True) if ok is not None]
        whole = _objective_on(self.model, states, self.y, self.mask, span, m, self.costs)
        best, best_cost = None, np.inf
        for found in self.better(run, cands, span, whole):
            if found is not None and found[1] < best_cost:
                best, best_cost = found
        return best


def scoring(model: _core.Model, tracker: _core.Tracker, dt: float,
            pose_prior: tuple[FloatArray, FloatArray, FloatArray] | None
            ) -> tuple[FloatArray, _Costs]:
    """What a candidate track starts with and is scored by: the initial covariance (6K, 6K)
    of a track from a fresh state, and the costs at frame interval dt (s) (see repair)."""
    p = 3 * model.n_fingers
    init_cov = np.diag(np.concatenate([np.full(p, tracker.init_sigma ** 2),
                                       np.full(p, tracker.init_rate_sigma ** 2)]))
    sd, yield_, wide = (np.full(p, np.inf),) * 3 if pose_prior is None else pose_prior
    costs = _Costs(tracker.noise_ut, 2.0 / 3.0 * tracker.accel_psd * dt ** 3, np.zeros(p),
                   1.0 / sd ** 2, yield_, 1.0 / wide ** 2, *model.soft_lower())
    return init_cov, costs


def frame_chi2(model: _core.Model, states: FloatArray, y: FloatArray, mask: Mask,
               noise_ut: float) -> FloatArray:
    """χ² (F,) of each frame's readings y (F, 3N) under the states (F, 3K), at noise σ (µT)."""
    predicted = model.predict(np.ascontiguousarray(states))
    chi2: FloatArray = np.sum(residuals(y, predicted, mask) ** 2, axis=1) / noise_ut ** 2
    return chi2


def anchor_frames(chi2: FloatArray, signal: FloatArray, a: int, b: int, window: int,
                  strongest: bool = True) -> list[int]:
    """Where a flagged segment [a, b) is searched for other branches: its worst-fitting frame
    and, with `strongest` and more than `window` frames from it, its strongest-field frame.

    The worst fit of a fist comes early, on the way in, where the branch near the truth does not
    yet pass the screens; in the deep fist it does (sample-real4x8 on one row of four sensors:
    the fist 13.8° → 5.4° front, 9.8° → 3.5° back)."""
    worst = a + int(np.argmax(chi2[a:b]))
    deepest = a + int(np.argmax(signal[a:b]))
    return [worst, deepest] if strongest and abs(deepest - worst) > window else [worst]


def repair(model: _core.Model, tracker: _core.Tracker, t: FloatArray, y: FloatArray, mask: Mask,
           states: FloatArray, seeds: FloatArray, settings: RepairSettings,
           pose_prior: tuple[FloatArray, FloatArray, FloatArray] | None = None
           ) -> tuple[FloatArray, int]:
    """Re-track flagged segments; returns the (possibly) improved states (F, 3K) and how many
    segments were replaced. y has zeros where mask is 0; pose_prior: the tracker's static
    pose prior around 0, σ, yield angle and wide σ (3K,) rad (EstimateOptions.pose_prior)."""
    noise = tracker.noise_ut
    n_frames = states.shape[0]
    states = states.copy()
    # the smoothed states are held by the prior: their χ² is close to the number of readings
    dof = np.sum(mask == READING, axis=1).astype(float)
    dt = float(np.median(np.diff(t))) if n_frames > 1 else tracker.nominal_dt
    init_cov, costs = scoring(model, tracker, dt, pose_prior)
    window = max(3, round(settings.window_s / dt))
    pad = max(3, round(settings.pad_s / dt))
    signal = np.sum(np.where(mask == READING, y, 0.0) ** 2, axis=1)
    with threads.runner() as run:  # the candidates side by side
        replaced = 0
        tried: set[tuple[int, int]] = set()
        for _ in range(settings.rounds):
            chi2 = frame_chi2(model, states, y, mask, noise)
            segments = flagged_segments(chi2, dof, window, settings.z)
            if not segments:
                break
            changed = False
            for a, b in segments:
                if (a, b) in tried:
                    continue  # unchanged since a round that found nothing better
                tried.add((a, b))
                lo, hi = max(0, a - pad), min(n_frames, b + pad)
                # each anchor in turn: the second's branch has to beat what the first left
                found = False
                for m in anchor_frames(chi2, signal, a, b, window, settings.strongest):
                    chi2_m = float(chi2[m])
                    if found:  # frame m's χ² under the states the first search left
                        chi2_m = float(frame_chi2(model, states[m:m + 1], y[m:m + 1],
                                                  mask[m:m + 1], noise)[0])
                    segment = _Segment(model, tracker, m, t, y, mask, init_cov, costs, settings)
                    best = segment.search(run, states, chi2_m, (lo, hi), window, seeds)
                    if best is not None:
                        states[lo:hi] = best
                        found = True
                if found:
                    replaced += 1
                    changed = True
            if not changed:
                break
    tracker.initialised = False
    return states, replaced
