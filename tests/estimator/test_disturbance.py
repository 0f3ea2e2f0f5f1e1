"""The magnetic disturbance detector (estimator.disturbance) on residual series: a step of
steel is flagged within 0.5 s and its end soon after; a fist's residual (high where the magnets
come close), noise and a session that fits badly from the start raise nothing; the live and
whole-series versions give the same flags; the live misfit window."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from estimator.disturbance import (
    BASELINE_START_S,
    LIVE_WARN_SHARE,
    ONSET_S,
    WINDOW_MIN_S,
    DisturbanceDetector,
    LiveMisfit,
    disturbed_frames,
    excess,
    spans,
    widened,
)

FloatArray = NDArray[np.float64]
SIGMA = 0.5
RATE = 50.0


def session(seconds: float = 20.0, seed: int = 0) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A good calibration's residual: t (F,) s, residual (F,) µT about σ (a χ-like spread),
    the magnets' field (F,) µT 60 with the fingers open and 700 in a fist at 6–8 s, where the
    field model's own error leaves 8 σ (the server's simulated glove's fist)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / RATE)
    fist = np.clip(1.0 - np.abs(t - 7.0), 0.0, 1.0)  # 0 → 1 → 0 over 6–8 s
    field = 60.0 + 640.0 * fist
    residual = SIGMA * (1.0 + 0.15 * rng.standard_normal(t.size)) * (1.0 + 7.0 * fist)
    return t, residual, field


def with_step(t: FloatArray, residual: FloatArray, start: float, end: float, size_sigma: float
              ) -> FloatArray:
    """The residual with steel over [start, end): size_sigma σ added in quadrature."""
    near = (t >= start) & (t < end)
    return np.where(near, np.hypot(residual, size_sigma * SIGMA), residual)


def live_flags(t: FloatArray, residual: FloatArray, field: FloatArray
               ) -> tuple[NDArray[np.bool_], list[float], list[float]]:
    """The live detector fed frame by frame: flags, the onsets of the disturbances it declared
    (checking each is declared ONSET_S after its onset) and the t of their ends."""
    detector = DisturbanceDetector()
    flags, starts, ends = [], [], []
    for ti, ri, mi in zip(t, residual, field, strict=True):
        flags.append(detector.update(float(ti), float(ri), SIGMA, float(mi)))
        if detector.started:
            assert float(ti) - detector.onset == pytest.approx(ONSET_S, abs=1.01 / RATE)
            starts.append(detector.onset)
        if detector.ended:
            ends.append(float(ti))
    return np.array(flags), starts, ends


def test_a_normal_session_with_a_fist_is_never_disturbed() -> None:
    t, residual, field = session()
    assert residual.max() > 7.0 * SIGMA  # the fist is far over the noise ...
    assert excess(residual, SIGMA, field).max() < 2.0  # ... and about what the model leaves
    assert not disturbed_frames(t, residual, SIGMA, field).any()


@pytest.mark.parametrize("size_sigma", [6.0, 10.0, 58.0])  # 20 µT on a harsh glove … 100 µT
def test_steel_is_flagged_within_half_a_second_and_its_end_soon_after(size_sigma: float) -> None:
    t, residual, field = session()
    steel = with_step(t, residual, 10.0, 14.0, size_sigma)
    flags, starts, ends = live_flags(t, steel, field)
    assert len(starts) == 1 and len(ends) == 1
    assert 10.0 <= starts[0] <= 10.5
    assert 14.0 < ends[0] <= 14.5
    assert flags[(t >= 10.5) & (t < 14.0)].all()  # the whole stretch
    assert not flags[(t < 10.0) | (t >= 14.5)].any()
    assert spans(t, flags) == [(starts[0], ends[0])]


def test_steel_during_a_fist_is_flagged() -> None:
    t, residual, field = session()
    _, starts, _ = live_flags(t, with_step(t, residual, 6.5, 7.5, 20.0), field)
    assert starts and 6.5 <= starts[0] <= 7.0


def test_a_calibration_that_fits_badly_from_the_start_is_no_disturbance() -> None:
    """A residual 20–40 σ from the first frame (a turned hand without its IMU) has no onset: it
    is the misfit warning's case."""
    t, residual, field = session()
    bad = residual * (20.0 + 20.0 * np.sin(t / 2.0) ** 2)
    assert not disturbed_frames(t, bad, SIGMA, field).any()


def test_no_onset_is_judged_before_the_baseline_is_set() -> None:
    t, residual, field = session()
    steel = with_step(t, residual, 0.0, 0.5 * BASELINE_START_S, 30.0)
    assert not disturbed_frames(t, steel, SIGMA, field).any()


def test_a_short_spike_is_flagged_but_is_no_disturbance() -> None:
    """One frame far off (a glitch) is not steel (a disturbance needs ONSET_S), but it is not to
    be trusted either: that frame alone is flagged."""
    t, residual, field = session()
    spike = residual.copy()
    spike[500] = 50 * SIGMA
    flags, starts, _ = live_flags(t, spike, field)
    assert starts == [] and list(np.flatnonzero(flags)) == [500]
    np.testing.assert_array_equal(flags, disturbed_frames(t, spike, SIGMA, field))


def test_failed_frames_neither_start_nor_end_one() -> None:
    t, residual, field = session()
    steel = with_step(t, residual, 10.0, 14.0, 20.0)
    steel[(t >= 12.0) & (t < 13.0)] = np.nan  # the solve failed for a second, steel still on
    flags = disturbed_frames(t, steel, SIGMA, field)
    assert len(spans(t, flags)) == 1 and flags[(t >= 11.0) & (t < 14.0)].all()


@pytest.mark.parametrize("seed", range(6))
def test_live_and_whole_series_flags_agree(seed: int) -> None:
    """Random steps (sizes, lengths, NaN frames) on random sessions: the same flags."""
    rng = np.random.default_rng(100 + seed)
    t, residual, field = session(30.0, seed)
    for _ in range(3):
        start = rng.uniform(1.0, 28.0)
        residual = with_step(t, residual, start, start + rng.uniform(0.02, 3.0),
                             rng.uniform(2.0, 60.0))
    residual[rng.random(t.size) < 0.02] = np.nan
    live, _, _ = live_flags(t, residual, field)
    whole = disturbed_frames(t, residual, SIGMA, field)
    assert live.any()  # the series do test a disturbance
    np.testing.assert_array_equal(live, whole)


def test_a_device_drop_keeps_a_running_disturbance() -> None:
    t, residual, field = session()
    steel = with_step(t, residual, 10.0, 14.0, 20.0)
    detector = DisturbanceDetector()
    for ti, ri, mi in zip(t[t < 12.0], steel[t < 12.0], field[t < 12.0], strict=True):
        detector.update(float(ti), float(ri), SIGMA, float(mi))
    assert detector.active
    detector.reset()
    assert detector.active and detector.update(12.5, float(steel[625]), SIGMA, 60.0)


def test_the_live_misfit_window_warns_of_a_bad_calibration_and_not_of_a_good_one() -> None:
    t, residual, field = session()
    good, bad = LiveMisfit(), LiveMisfit()
    for ti, ri, mi in zip(t, residual, field, strict=True):
        good.update(float(ti), float(ri), SIGMA, float(mi), False)
        culprit = bad.update(float(ti), 20.0 * float(ri), SIGMA, float(mi), False)
        if ti < WINDOW_MIN_S:
            assert culprit == ""  # not judged before the window has frames enough
    assert good.culprit == "" and good.share < LIVE_WARN_SHARE
    assert bad.culprit in ("offsets", "model") and bad.share > LIVE_WARN_SHARE
    assert bad.ratio > 10.0


def test_the_live_misfit_window_leaves_a_disturbance_out() -> None:
    t, residual, field = session()
    steel = with_step(t, residual, 5.0, 15.0, 40.0)
    flags = disturbed_frames(t, steel, SIGMA, field)
    window = LiveMisfit()
    for ti, ri, mi, di in zip(t, steel, field, flags, strict=True):
        window.update(float(ti), float(ri), SIGMA, float(mi), bool(di))
    assert flags.sum() > 400 and window.culprit == ""


def test_steel_brought_near_slowly_is_flagged_before_it_is_there() -> None:
    """Steel approaching over 2 s (to 10 σ): flagged once it is half way, not after."""
    t, residual, field = session()
    ramp = np.clip((t - 10.0) / 2.0, 0.0, 1.0) * (t < 16.0)
    steel = np.hypot(residual, 10.0 * SIGMA * ramp)
    _, starts, ends = live_flags(t, steel, field)
    assert len(starts) == 1 and 10.0 < starts[0] < 11.5
    assert len(ends) == 1 and 16.0 < ends[0] <= 16.5


def test_offline_stretches_are_widened_by_the_smoothers_reach() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    flags = (t >= 4.0) & (t < 5.0)
    wide = widened(t, flags, 0.5)
    assert np.all(wide[(t >= 3.5) & (t <= 5.5)])
    assert not np.any(wide[(t < 3.49) | (t > 5.51)])
    assert not widened(t, np.zeros_like(flags), 0.5).any()
