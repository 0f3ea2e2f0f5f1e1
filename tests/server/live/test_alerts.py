"""The live session's trust events (server/live/alerts.py): a disturbance's start and end from
the poses' status, failed frames inside it, its end at stop, the misfit warning, and what a
viewer that subscribes meanwhile is told."""

from __future__ import annotations

from dataclasses import dataclass

from server.live.alerts import LiveAlerts


@dataclass
class Window:
    """What StreamingEstimator.misfit offers (estimator.disturbance.LiveMisfit)."""

    culprit: str = ""
    ratio: float = 0.0
    share: float = 0.0


def test_a_disturbance_starts_at_its_first_disturbed_pose_and_ends_at_the_next_good_one() -> None:
    alerts = LiveAlerts()
    statuses = ["converged", "bounded", "disturbed", "disturbed", "failed", "disturbed",
                "converged", "converged"]
    events = [e for i, s in enumerate(statuses) for e in alerts.after(s, 0.5 * i)]
    assert events == [{"event": "disturbance", "state": "start", "t": 1.0},
                      {"event": "disturbance", "state": "end", "t": 3.0, "duration_s": 2.0}]
    assert alerts.at_stop() == [] and alerts.standing()["disturbed_since"] is None


def test_a_disturbance_still_on_ends_with_the_session_and_is_told_to_new_viewers() -> None:
    alerts = LiveAlerts()
    alerts.after("converged", 1.0)
    alerts.after("disturbed", 1.25)
    alerts.after("disturbed", 2.0)
    assert alerts.standing() == {"disturbed_since": 1.25, "misfit": None}
    assert alerts.at_stop() == [{"event": "disturbance", "state": "end", "t": 2.0,
                                 "duration_s": 0.75}]
    assert alerts.at_stop() == []


def test_the_misfit_warning_is_told_once_with_its_culprit_and_its_end() -> None:
    alerts = LiveAlerts()
    assert alerts.after("converged", 1.0, Window()) == []
    bad = Window("offsets", 23.4, 0.9)
    start = alerts.after("converged", 2.0, bad)
    assert len(start) == 1 and start[0]["event"] == "misfit" and start[0]["state"] == "start"
    assert start[0]["culprit"] == "offsets" and start[0]["ratio"] == 23.4
    assert "90 %" in start[0]["message"] and "figure-eight" in start[0]["message"]
    assert alerts.after("converged", 2.5, bad) == []  # not again while it stands
    assert alerts.standing()["misfit"] == start[0]
    model = alerts.after("bounded", 3.0, Window("model", 15.0, 0.6))
    assert model[0]["culprit"] == "model" and "fitting gesture" in model[0]["message"]
    assert alerts.after("converged", 4.0, Window()) == [{"event": "misfit", "state": "end",
                                                          "t": 4.0}]
    assert alerts.standing()["misfit"] is None
