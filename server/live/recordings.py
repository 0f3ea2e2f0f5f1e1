"""The recordings running in this server process: started on a claimed device, released when
they end (a stopped session's final estimate is then queued), all stopped at shutdown, and
the ones a killed server left behind marked interrupted at start."""

from __future__ import annotations

import asyncio
from datetime import timedelta

from sqlalchemy import func, select, update

from server.devices.base import Activity, Device
from server.jobs.estimate import Jobs
from server.live.devices import DeviceRegistry
from server.live.fanout import Hub
from server.live.lsl import device_rate, start_outlet
from server.live.session import Estimator, LiveRecording
from server.settings import Settings
from server.states import LIVE_STATES, EstimateKind, EstimateState, RecordingState
from server.storage import models
from server.storage.db import Database


def recover(db: Database) -> tuple[int, list[str]]:
    """Recordings a killed server left running are interrupted, stopped at their last stored
    frame; a fit it left running is rejected; their live estimates done. The number of
    recordings interrupted, and the ids of the sessions among them with live poses (their
    final estimate is to be queued)."""
    with db.session() as s:
        left = list(s.scalars(select(models.Recording)
                              .where(models.Recording.state.in_(LIVE_STATES))))
        sessions = []
        for rec in left:
            last_t = s.scalar(select(func.max(models.RawFrame.t))
                              .where(models.RawFrame.recording_id == rec.id))
            rec.state = RecordingState.INTERRUPTED
            rec.message = "the server stopped while recording"
            rec.stopped_at = rec.started_at + timedelta(seconds=float(last_t or 0.0))
            live = s.scalars(select(models.Estimate.id).where(
                models.Estimate.recording_id == rec.id,
                models.Estimate.kind == EstimateKind.LIVE)).first()
            if rec.kind == "session" and live is not None and last_t is not None:
                sessions.append(rec.id)
        s.execute(update(models.Recording).where(models.Recording.state == RecordingState.FITTING)
                  .values(state=RecordingState.REJECTED, message="the server stopped during "
                          "the fit: record the gesture again"))
        s.execute(update(models.Estimate)
                  .where(models.Estimate.kind == EstimateKind.LIVE,
                         models.Estimate.state == EstimateState.RUNNING)
                  .values(state=EstimateState.DONE, message="interrupted with the recording"))
        return len(left), sessions


class LiveRecordings:
    def __init__(self, settings: Settings, db: Database, devices: DeviceRegistry, hub: Hub,
                 jobs: Jobs) -> None:
        self.settings, self.db, self.devices, self.hub, self.jobs = settings, db, devices, hub, jobs
        self.running: dict[str, LiveRecording] = {}

    async def start(self, recording_id: str, device: Device, activity: Activity,
                    estimator: Estimator | None, estimate_id: str | None,
                    keep_frames: bool) -> LiveRecording:
        """Claim the device (Busy if taken), tell it what the wearer does, start recording."""
        live = LiveRecording(self.db, recording_id, device, self.hub, estimator=estimator,
                             estimate_id=estimate_id,
                             flush_interval_s=self.settings.flush_interval_s,
                             max_lag=self.settings.max_live_lag_frames, keep_frames=keep_frames,
                             on_end=self._ended)
        self.devices.claim(device.id, recording_id, live.rate)
        self.running[recording_id] = live
        device.set_activity(activity)
        try:
            await live.start()
        except Exception:
            self._release(live)
            raise
        if self.settings.lsl and estimator is not None:  # MAGHAND_LSL: poses as an LSL stream too
            start_outlet(self.hub, recording_id, list(estimator.fingers), device_rate(device))
        return live

    def _release(self, live: LiveRecording) -> None:
        self.running.pop(live.id, None)
        self.devices.release(live.device.id, live.id)

    async def _ended(self, live: LiveRecording) -> None:
        self._release(live)
        if live.estimate_id is not None and self.settings.final_estimate and live.received:
            await asyncio.to_thread(self.jobs.queue_final, live.id)

    async def stop_all(self) -> None:
        """Stopping the server stops every recording (everything received is written)."""
        await asyncio.gather(*(live.stop(RecordingState.STOPPED, "the server was shut down")
                               for live in list(self.running.values())),
                             return_exceptions=True)
