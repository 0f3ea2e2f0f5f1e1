"""What runs in the server process, as the routes reach it: the device registry, the live
recordings and the hub that fans their messages out, and the estimate jobs."""

from __future__ import annotations

import asyncio

from server.devices.base import Device
from server.jobs.estimate import Jobs
from server.live.devices import DeviceRegistry
from server.live.fanout import Hub
from server.live.recordings import LiveRecordings, recover
from server.live.session import LiveRecording
from server.settings import Settings
from server.storage.db import Database


class Manager:
    def __init__(self, settings: Settings, db: Database, devices: dict[str, Device]) -> None:
        self.db, self.settings = db, settings
        self.hub = Hub()
        self.jobs = Jobs(db)
        self.devices = DeviceRegistry(devices, settings.ble_backend)
        self.recordings = LiveRecordings(settings, db, self.devices, self.hub, self.jobs)

    @property
    def running(self) -> dict[str, LiveRecording]:
        """The live recordings by recording id."""
        return self.recordings.running

    def recover(self) -> int:
        """Recordings a killed server left running are interrupted (their number); pending
        estimates resume, and each interrupted session's final estimate is queued."""
        count, sessions = recover(self.db)
        self.jobs.resume()
        if self.settings.final_estimate:
            for recording_id in sessions:
                self.jobs.queue_final(recording_id)
        return count

    async def shutdown(self) -> None:
        """Every recording stops (everything received is written), then the jobs and the
        devices."""
        await self.recordings.stop_all()
        await asyncio.to_thread(self.jobs.shutdown)
        await self.devices.disconnect_all()
