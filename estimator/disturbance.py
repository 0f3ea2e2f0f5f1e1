"""Magnetic disturbance: steel, a phone, a field the model cannot explain, told from the fit's
residual while a session runs.

Steel near the bracket adds a field at every sensor that no pose of the fingers explains: the
residual jumps (the server's simulated glove: 0.5 → 5 µT with 20 µT of steel, → 29 µT with
100 µT) and the filter bends the fingers to their bounds trying to explain it (MCP −50°). A
good calibration leaves about the noise σ, except where the magnets come close to the sensors:
a fist leaves up to 8 σ for a moment, because the field model's small relative error
(MODEL_ERROR of the magnets' field) is then several µT
(docs/notes/2026-12-24-disturbance.md). So each frame's residual r is judged against what noise
and that model error leave at the estimated pose,

    q = r / sqrt(σ² + (MODEL_ERROR · m)²),   m: the magnets' RMS field per reading (µT),

and against the session's own typical q of late (its baseline). A frame is disturbed

- from the first frame of a run of frames above ONSET_Q and ONSET_OVER_BASELINE × the
  baseline that lasts ONSET_S (a sudden rise; no onset is judged before BASELINE_START_S of
  the session has set the baseline, nor while the baseline is above MAX_BASELINE). The
  disturbance is declared (`started`, the viewers' event) once the run is ONSET_S long; the
  run's frames are flagged from its first, and so is a shorter run (a frame that far off is
  not to be trusted), which declares nothing;
- until q has been below END_Q and END_OVER_BASELINE × the baseline at the onset for END_S.
  The baseline is frozen meanwhile, so steel kept beside the hand stays a disturbance however
  long it stays.

A residual that is high from the start (a calibration from another glove, steel already
there, a turned hand without an IMU) has no onset: its baseline is high, and it is the misfit
warning's case (estimator.misfit; live over a window: `LiveMisfit`), not a disturbance.

`DisturbanceDetector` (live, one frame at a time) and `disturbed_frames` (a whole series: the
offline estimate) run the same pure `step` over the frames and so give the same flags. The
step is sequential (the baseline skips disturbed frames, the thresholds hold a memory), so the
whole-series version vectorises the per-frame arithmetic (q) and loops over the step.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from estimator.misfit import misfit

FloatArray = NDArray[np.float64]

#: the field model's relative error at a good calibration: where the residual of a normal
#: session is above 3 σ (a fist) it is at most 0.64 % of the magnets' RMS field, on the
#: simulated and the shared gloves; with 0.5 % their q stays at most 1.7
MODEL_ERROR = 0.005
#: onset: q above this ...
ONSET_Q = 4.5
#: ... and above this many times the session's baseline ...
ONSET_OVER_BASELINE = 3.0
#: ... for this long (s)
ONSET_S = 0.06
#: end: q below this and below END_OVER_BASELINE × the baseline at the onset ...
END_Q = 2.5
END_OVER_BASELINE = 2.0
#: ... for this long (s)
END_S = 0.2
#: the baseline: the typical q of the undisturbed frames, an exponential average with this
#: time constant (s; a running mean before), never below 1 (the noise alone)
BASELINE_S = 5.0
#: no onset is judged before this much session time (s) has set the baseline ...
BASELINE_START_S = 1.0
#: ... nor while the baseline is above this: the calibration itself does not fit (a turned
#: hand without its IMU leaves 10–45), which is the misfit warning's to say
MAX_BASELINE = 4.0


@dataclass(frozen=True)
class Settings:
    """The detector's thresholds (the module's constants by default)."""

    model_error: float = MODEL_ERROR
    onset_q: float = ONSET_Q
    onset_over_baseline: float = ONSET_OVER_BASELINE
    onset_s: float = ONSET_S
    end_q: float = END_Q
    end_over_baseline: float = END_OVER_BASELINE
    end_s: float = END_S
    baseline_s: float = BASELINE_S
    baseline_start_s: float = BASELINE_START_S
    max_baseline: float = MAX_BASELINE


@dataclass(frozen=True)
class State:
    """What the detector carries from frame to frame: active (in a disturbance); since (s, the
    start of the current run of frames past the threshold; NaN: none); onset (s, the running
    disturbance's first frame; NaN: none); baseline (q typical of late) and learned (s of
    undisturbed session that set it); frozen (the baseline at the onset); t (s, the last
    frame's; NaN before the first)."""

    active: bool = False
    since: float = math.nan
    onset: float = math.nan
    baseline: float = 1.0
    learned: float = 0.0
    frozen: float = 1.0
    t: float = math.nan

    @property
    def flagged(self) -> bool:
        """The frame just stepped is disturbed: in a disturbance, or in a rise past the
        onset threshold not yet ONSET_S long (it may become one; a frame that far off is not
        to be trusted either way)."""
        return self.active or math.isfinite(self.since)


def excess(residual_ut: FloatArray, noise_ut: float | FloatArray, field_ut: FloatArray,
           model_error: float = MODEL_ERROR) -> FloatArray:
    """q (F,): residual_ut (F,) RMS residual per used reading (µT, NaN: not solved) over what
    noise σ (µT, scalar or (F,)) and the model's relative error leave where the magnets' RMS
    field per reading is field_ut (F,) µT (NaN counts as 0)."""
    expected = np.sqrt(np.square(noise_ut) + np.square(model_error * np.nan_to_num(field_ut)))
    out: FloatArray = np.asarray(residual_ut, dtype=float) / np.maximum(expected, 1e-9)
    return out


def step(state: State, t: float, q: float, settings: Settings = Settings()) -> State:
    """The state after one frame at t (s, not decreasing) whose excess is q (NaN: the frame was
    not solved; it neither starts nor ends a disturbance, and the baseline keeps)."""
    if not math.isfinite(q):
        return replace(state, t=t)
    dt = max(t - state.t, 0.0) if math.isfinite(state.t) else 0.0
    if state.active:
        low = q < max(settings.end_q, settings.end_over_baseline * state.frozen)
        since = (state.since if math.isfinite(state.since) else t) if low else math.nan
        if low and t - since >= settings.end_s - 1e-9:
            return replace(state, active=False, since=math.nan, onset=math.nan, t=t)
        return replace(state, since=since, t=t)
    ready = state.learned >= settings.baseline_start_s and state.baseline <= settings.max_baseline
    high = ready and q > max(settings.onset_q, settings.onset_over_baseline * state.baseline)
    since = (state.since if math.isfinite(state.since) else t) if high else math.nan
    if high and t - since >= settings.onset_s - 1e-9:
        return replace(state, active=True, since=math.nan, onset=since, frozen=state.baseline,
                       t=t)
    if high:  # a rise not yet judged does not move the baseline
        return replace(state, since=since, t=t)
    learned = state.learned + dt
    a = 1.0 if learned <= 0 else min(1.0, dt / min(settings.baseline_s, learned))
    return replace(state, since=math.nan, t=t, learned=learned,
                   baseline=max(1.0, state.baseline + a * (q - state.baseline)))


class DisturbanceDetector:
    """The live detector: `update(t, residual_ut, noise_ut, field_ut)` per frame → whether the
    frame is disturbed (State.flagged); `active` whether a disturbance is on (declared after
    ONSET_S), `onset` its first frame's t, and `started` / `ended` whether the frame just fed
    declared one / was the first after one."""

    def __init__(self, settings: Settings = Settings()) -> None:
        self.settings = settings
        self.state = State()
        self.started = False
        self.ended = False

    @property
    def active(self) -> bool:
        return self.state.active

    @property
    def onset(self) -> float:
        return self.state.onset

    def update(self, t: float, residual_ut: float, noise_ut: float, field_ut: float) -> bool:
        was = self.state.active
        q = float(excess(np.array([residual_ut]), noise_ut, np.array([field_ut]),
                         self.settings.model_error)[0])
        self.state = step(self.state, float(t), q, self.settings)
        self.started = self.state.active and not was
        self.ended = was and not self.state.active
        return self.state.flagged

    def reset(self) -> None:
        """After a device drop: a disturbance still on goes on (steel does not leave with the
        link); the run of frames being timed restarts, and the gap does not count as time
        that set the baseline."""
        self.state = replace(self.state, since=math.nan, t=math.nan)


def disturbed_frames(t: FloatArray, residual_ut: FloatArray, noise_ut: float,
                     field_ut: FloatArray, settings: Settings = Settings()
                     ) -> NDArray[np.bool_]:
    """(F,) the frames a DisturbanceDetector fed this series would flag: t (F,) s, not
    decreasing; residual_ut (F,) RMS residual per used reading (µT, NaN: not solved); noise_ut
    σ (µT); field_ut (F,) the magnets' RMS field per reading at the estimated poses (µT)."""
    q = excess(residual_ut, noise_ut, field_ut, settings.model_error)
    out = np.zeros(len(q), dtype=bool)
    state = State()
    for i, (ti, qi) in enumerate(zip(np.asarray(t, dtype=float).tolist(), q.tolist(),
                                     strict=True)):
        state = step(state, ti, qi, settings)
        out[i] = state.flagged
    return out


def spans(t: FloatArray, flags: NDArray[np.bool_]) -> list[tuple[float, float]]:
    """The disturbances as (start, end) s: the first flagged frame's t and the t of the first
    frame after (the last frame's t when the series ends disturbed)."""
    f = np.asarray(flags, dtype=bool)
    if not f.any():
        return []
    edges = np.diff(np.concatenate([[0], f.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    last = len(t) - 1
    return [(float(t[int(s)]), float(t[min(int(e), last)]))
            for s, e in zip(starts, ends, strict=True)]


#: offline, a disturbed stretch is widened by this much (s) on both sides: the smoother
#: (estimator.solver, RTS) carries the steel's pull on the poses to the frames around it. On
#: the server's glove with 100 µT of steel (tests/server/api/test_clinic_session.py) it read
#: an MCP 8° past straight 0.01 s before the flagged onset, and with 0.5 s of widening still
#: a PIP 6.7° past straight just before the widened stretch; 1 s leaves none. (Solving again
#: with the disturbed readings left out would keep them from the smoother altogether.)
SMOOTHER_REACH_S = 1.0


def widened(t: FloatArray, flags: NDArray[np.bool_], reach_s: float = SMOOTHER_REACH_S
            ) -> NDArray[np.bool_]:
    """(F,) `flags` with every frame within reach_s (s) of a flagged one flagged too: t (F,) s,
    not decreasing; flags (F,)."""
    f = np.asarray(flags, dtype=bool)
    out = f.copy()
    times = np.asarray(t, dtype=float)
    for start, end in spans(times, f):
        out |= (times >= start - reach_s) & (times <= end + reach_s)
    return out


#: the live misfit warning: judged over the undisturbed frames of the last WINDOW_S ...
WINDOW_S = 10.0
#: ... once frames of at least this long are in (s), every JUDGE_S ...
WINDOW_MIN_S = 3.0
JUDGE_S = 0.5
#: ... warning when this share of them is beyond estimator.misfit.MISFIT_RATIO × σ (a whole
#: recording warns from estimator.misfit.WARN_SHARE; a short window asks for more)
LIVE_WARN_SHARE = 0.5


class LiveMisfit:
    """The misfit warning live: estimator.misfit's judgement over the undisturbed frames of
    the last WINDOW_S. `update` per frame; `culprit` ('offsets', 'model', '' when it fits),
    `ratio` (the window's mean residual over σ) and `share` (of its misfit frames) are those
    of the latest judgement. A disturbance's frames are left out: the calibration is not to
    blame for steel brought near."""

    def __init__(self) -> None:
        self._t: deque[float] = deque()
        self._residual: deque[float] = deque()
        self._field: deque[float] = deque()
        self._judged_at = -math.inf
        self.culprit = ""
        self.ratio = 0.0
        self.share = 0.0

    def update(self, t: float, residual_ut: float, noise_ut: float, field_ut: float,
               disturbed: bool) -> str:
        """Take one frame (NaN residual: not solved); the culprit now."""
        if not disturbed and math.isfinite(residual_ut):
            self._t.append(t)
            self._residual.append(residual_ut)
            self._field.append(field_ut)
        while self._t and self._t[0] < t - WINDOW_S:
            self._t.popleft()
            self._residual.popleft()
            self._field.popleft()
        if t - self._judged_at < JUDGE_S or not self._t or t - self._t[0] < WINDOW_MIN_S:
            return self.culprit
        self._judged_at = t
        found = misfit(np.array(self._residual), noise_ut, np.array(self._field))
        self.share = float(np.mean(found.frames))
        self.ratio = found.ratio
        self.culprit = found.culprit if self.share >= LIVE_WARN_SHARE else ""
        return self.culprit

    def clear(self) -> None:
        """After a device drop: the window starts afresh, the warning stands until judged."""
        self._t.clear()
        self._residual.clear()
        self._field.clear()
