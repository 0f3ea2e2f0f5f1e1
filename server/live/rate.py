"""How fast frames arrive: a cheap rolling rate meter (fed by the live recording and by device
checks), and the device check itself: connect, read for a while, disconnect, count."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from server.devices.base import Device, DeviceStatus
from server.errors import Unavailable

log = logging.getLogger("maghand.live")


class RateMeter:
    """Events per second over the last `window_s` s of wall time, in `buckets` slots: a tick is
    a clock read and an addition; reading never writes, so another thread may read it."""

    def __init__(self, window_s: float = 2.0, buckets: int = 8,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if window_s <= 0 or buckets < 2:
            raise ValueError("RateMeter: need window_s > 0 and at least 2 buckets")
        self.window_s, self._clock = window_s, clock
        self._width = window_s / buckets
        self._start = clock()
        self._counts = [0] * buckets
        self._ids = [-1] * buckets  # which bucket (number since start) each slot holds

    def _bucket(self, now: float) -> int:
        return int((now - self._start) / self._width)

    def tick(self, n: int = 1) -> None:
        b = self._bucket(self._clock())
        slot = b % len(self._counts)
        if self._ids[slot] != b:
            self._ids[slot], self._counts[slot] = b, 0
        self._counts[slot] += n

    def rate_hz(self) -> float:
        """Events per second in the buckets of the window (the current one partly elapsed)."""
        now = self._clock()
        b, n = self._bucket(now), len(self._counts)
        first = max(0, b - n + 1)
        count = sum(c for c, i in zip(self._counts, self._ids, strict=True) if first <= i <= b)
        covered = now - self._start - first * self._width
        return count / max(covered, self._width)


class ConnectFailed(Unavailable):
    """The device could not be connected for a check."""


@dataclass(frozen=True)
class CheckResult:
    """What a check saw: frames received, per wall second, missing by sequence number."""

    status: DeviceStatus
    frames: int
    rate_hz: float
    lost: int
    seconds: float  # how long it actually read
    message: str | None


async def check_device(device: Device, seconds: float, meter: RateMeter) -> CheckResult:
    """Connect, read frames for `seconds` s of wall time (feeding `meter`), disconnect.
    ConnectFailed (with the device's error) when it cannot connect."""
    try:
        await device.connect()
    except Exception as exc:
        raise ConnectFailed(f"device '{device.id}' could not connect: {exc}") from exc
    frames = lost = 0
    last_seq: int | None = None

    async def read() -> None:
        nonlocal frames, lost, last_seq
        async for frame in device.frames():
            if last_seq is not None and frame.seq > last_seq + 1:
                lost += frame.seq - last_seq - 1
            last_seq = frame.seq
            frames += 1
            meter.tick()

    loop = asyncio.get_running_loop()
    start = loop.time()
    reader = asyncio.create_task(read())
    try:
        await asyncio.wait({reader}, timeout=seconds)
        elapsed = loop.time() - start
        seen, missing, state = frames, lost, device.status  # what arrived within the window
    finally:
        try:
            await device.disconnect()
        except Exception:
            log.exception("disconnecting %s after its check", device.id)
        await asyncio.wait({reader}, timeout=2.0)  # the stream ends after disconnect()
        if not reader.done():
            reader.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await reader
    message = _message(reader, seen, missing, elapsed, seconds)
    return CheckResult(state, seen, seen / elapsed if elapsed > 0 else 0.0, missing, elapsed,
                       message)


def _message(reader: asyncio.Task[None], frames: int, lost: int, elapsed: float,
             seconds: float) -> str | None:
    """A line for the clinician when something was off; None when all was well."""
    error = None if reader.cancelled() else reader.exception()
    if error is not None:
        return f"the device failed while reading: {error}"
    if frames == 0:
        return f"connected, but no frames arrived within {elapsed:.1f} s"
    notes = []
    if elapsed < seconds * 0.95:
        notes.append(f"the stream ended after {elapsed:.1f} s")
    if lost:
        notes.append(f"{lost} frame(s) missing by sequence number")
    return "; ".join(notes) or None
