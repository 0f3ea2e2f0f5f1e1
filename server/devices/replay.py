"""Replay of a recording CSV (docs/formats.md) at real-time speed, or faster."""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator
from pathlib import Path

from estimator.io import read_recording
from server.devices.base import Activity, DeviceStatus, RawFrame


class ReplayGlove:
    """Plays the file once; the stream ends with the recording (the session then stops)."""

    kind = "replay"

    def __init__(self, path: str | Path, device_id: str | None = None, speed: float = 1.0) -> None:
        self.path = Path(path)
        self.recording = read_recording(self.path)  # InputError names the file and problem
        self.id = device_id or f"replay-{self.path.stem}"[:64]
        self.name = f"Replay of {self.path.name}"
        self.speed = speed
        self._status = DeviceStatus.DISCONNECTED

    @property
    def sensor_ids(self) -> list[str]:
        return list(self.recording.sensor_ids)

    @property
    def status(self) -> DeviceStatus:
        return self._status

    async def connect(self) -> None:
        self._status = DeviceStatus.CONNECTED

    async def disconnect(self) -> None:
        self._status = DeviceStatus.DISCONNECTED

    def set_activity(self, activity: Activity) -> None:
        """A recording plays what it holds."""

    async def frames(self) -> AsyncIterator[RawFrame]:
        rec = self.recording
        t0, wall0 = float(rec.t[0]), time.monotonic()
        for i in range(rec.n_frames):
            if self._status == DeviceStatus.DISCONNECTED:
                return
            wait = (float(rec.t[i]) - t0) / self.speed - (time.monotonic() - wall0)
            if wait > 0:
                await asyncio.sleep(wait)
            quat = None if rec.quaternions is None else rec.quaternions[i]
            yield RawFrame(i, float(rec.t[i]) - t0, rec.raw[i], quat)
