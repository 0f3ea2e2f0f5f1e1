"""The live session's trust events (server/live/alerts.py): a disturbance's start (at its
first frame) and end from the estimator's detector, its end at stop, the misfit warning, and
what a viewer that subscribes meanwhile is told."""

from __future__ import annotations

import math
from dataclasses import dataclass

from server.live.alerts import LiveAlerts


@dataclass
class Detector:
    """What StreamingEstimator.disturbance offers (estimator.disturbance.DisturbanceDetector)."""

    active: bool = False
    onset: float = math.nan


@dataclass
class Window:
    """What StreamingEstimator.misfit offers (estimator.disturbance.LiveMisfit)."""

    culprit: str = ""
    ratio: float = 0.0
    share: float = 0.0


def test_a_disturbance_is_told_from_its_first_frame_and_ends_when_the_detector_says() -> None:
    alerts = LiveAlerts()
    states = [Detector(), Detector(), Detector(True, 0.75), Detector(True, 0.75),
              Detector(True, 0.75), Detector(), Detector()]
    events = [e for i, d in enumerate(states) for e in alerts.after(0.5 * i, d)]
    assert events == [{"event": "disturbance", "state": "start", "t": 0.75},
                      {"event": "disturbance", "state": "end", "t": 2.5, "duration_s": 1.75}]
    assert alerts.at_stop() == [] and alerts.standing()["disturbed_since"] is None


def test_an_estimator_without_a_detector_raises_none() -> None:
    alerts = LiveAlerts()
    assert alerts.after(1.0, None) == [] and alerts.at_stop() == []


def test_a_disturbance_still_on_ends_with_the_session_and_is_told_to_new_viewers() -> None:
    alerts = LiveAlerts()
    alerts.after(1.0, Detector())
    alerts.after(1.3, Detector(True, 1.25))
    alerts.after(2.0, Detector(True, 1.25))
    assert alerts.standing() == {"disturbed_since": 1.25, "misfit": None}
    assert alerts.at_stop() == [{"event": "disturbance", "state": "end", "t": 2.0,
                                 "duration_s": 0.75}]
    assert alerts.at_stop() == []


def test_the_misfit_warning_is_told_once_with_its_culprit_and_its_end() -> None:
    alerts = LiveAlerts()
    assert alerts.after(1.0, None, Window()) == []
    bad = Window("offsets", 23.4, 0.9)
    start = alerts.after(2.0, None, bad)
    assert len(start) == 1 and start[0]["event"] == "misfit" and start[0]["state"] == "start"
    assert start[0]["culprit"] == "offsets" and start[0]["ratio"] == 23.4
    assert "90 %" in start[0]["message"] and "figure-eight" in start[0]["message"]
    assert alerts.after(2.5, None, bad) == []  # not again while it stands
    assert alerts.standing()["misfit"] == start[0]
    model = alerts.after(3.0, None, Window("model", 15.0, 0.6))
    assert model[0]["culprit"] == "model" and "fitting gesture" in model[0]["message"]
    assert alerts.after(4.0, None, Window()) == [{"event": "misfit", "state": "end",
                                                          "t": 4.0}]
    assert alerts.standing()["misfit"] is None
