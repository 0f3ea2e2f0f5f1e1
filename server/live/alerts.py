"""What a live session tells its viewers about the trust in its poses, beside the poses: a
magnetic disturbance (its start and end, from the estimator's detector, estimator.disturbance;
its poses are `disturbed`) and the misfit warning (the calibration fits poorly over the last
seconds: estimator.disturbance.LiveMisfit). docs/api.md §6 has the events."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

#: what the misfit warning says of its culprit (estimator.misfit), for the live page
MISFIT_ADVICE = {
    "offsets": "the readings are off already with the fingers open: the iron calibration or "
               "the fit's rest background is likely wrong (another glove or day?), or steel "
               "was near the hand from the start; redo the figure-eight or the environment "
               "check",
    "model": "the readings are off where the magnets come close: the fit or the hand "
             "profile (bones, magnet) is likely wrong; redo the fitting gesture or check the "
             "caliper entry",
}


@dataclass
class LiveAlerts:
    """Feed each live pose (`after`), then `at_stop`; each returns the events to publish."""

    started: float | None = None  # t (s) of the running disturbance's first frame
    culprit: str = ""  # the misfit warning standing ('' none)
    misfit_event: dict[str, Any] | None = None  # and its start event (a new viewer gets it)
    last_t: float = 0.0

    def after(self, t: float, detector: Any, misfit: Any = None) -> list[dict[str, Any]]:
        """The events the pose at t (s) brings: detector the estimator's disturbance detector
        (estimator.disturbance.DisturbanceDetector: `active`, `onset`), misfit its live misfit
        window (`culprit`, `ratio`, `share`); either None when the estimator has none."""
        events: list[dict[str, Any]] = []
        self.last_t = t
        active = bool(getattr(detector, "active", False))
        if active and self.started is None:  # told from the disturbance's first frame
            onset = float(getattr(detector, "onset", t))
            self.started = onset if math.isfinite(onset) else t
            events.append({"event": "disturbance", "state": "start",
                           "t": round(self.started, 4)})
        elif not active and self.started is not None:
            events.append(self._end(t))
        culprit = str(getattr(misfit, "culprit", "") or "")
        if culprit != self.culprit:
            self.culprit = culprit
            if culprit:
                ratio = float(getattr(misfit, "ratio", 0.0))
                share = float(getattr(misfit, "share", 0.0))
                self.misfit_event = {
                    "event": "misfit", "state": "start", "t": round(t, 4), "culprit": culprit,
                    "ratio": round(ratio, 1),
                    "message": f"the calibration fits poorly: {100 * share:.0f} % of the last "
                               f"seconds' frames are far above the noise (mean residual "
                               f"{ratio:.0f}× the noise); {MISFIT_ADVICE.get(culprit, '')}"}
                events.append(self.misfit_event)
            else:
                self.misfit_event = None
                events.append({"event": "misfit", "state": "end", "t": round(t, 4)})
        return events

    def standing(self) -> dict[str, Any]:
        """What a viewer that subscribes now is told: `disturbed_since` (t, s, of the running
        disturbance's first frame, or None) and `misfit` (the standing warning's start event,
        or None)."""
        return {"disturbed_since": None if self.started is None else round(self.started, 4),
                "misfit": self.misfit_event}

    def at_stop(self) -> list[dict[str, Any]]:
        """A disturbance still running ends with the session (at its last pose)."""
        return [self._end(self.last_t)] if self.started is not None else []

    def _end(self, t: float) -> dict[str, Any]:
        assert self.started is not None
        event = {"event": "disturbance", "state": "end", "t": round(t, 4),
                 "duration_s": round(t - self.started, 3)}
        self.started = None
        return event
