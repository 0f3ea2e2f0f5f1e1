"""One running recording: the device reader stores every frame; the streaming estimator runs in
a worker thread, stores its poses and fans them out (PoseEvents) to viewers.

    device ─frames→ reader ─raw→ batch writer (commits every flush_interval_s)
                           └→ estimator thread ─poses→ batch writer, hub → viewers

A slow estimator never blocks the reader: when it lags more than `max_lag` frames it skips the
oldest (counted in `live_skipped`, announced to viewers); the final offline estimate covers
every frame. A device drop sets the state `device_lost`; frames resume when it reconnects.
A magnetic disturbance's start and end and the misfit warning go to viewers as events
(server/live/alerts.py).
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections import deque
from collections.abc import Awaitable, Callable
from datetime import UTC, datetime
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError
from estimator.solver.result import STATUS_NAMES
from server.devices.base import Device, DeviceStatus, RawFrame
from server.live.alerts import LiveAlerts
from server.live.events import Message, PoseEvent, PoseStatus
from server.live.fanout import Hub
from server.live.rate import RateMeter
from server.states import EstimateState, RecordingState
from server.storage import models
from server.storage.db import Database
from server.storage.frames import FrameRow, PoseRow, insert_frames, insert_poses

log = logging.getLogger("maghand.live")
FloatArray = NDArray[np.float64]


class Estimator(Protocol):
    """What the live session needs of estimator.streaming.StreamingEstimator."""

    fingers: list[str]

    def feed(self, t: float, raw: FloatArray, quaternion: FloatArray | None = None) -> Any: ...

    def reset(self) -> None: ...


def _read_only(values: FloatArray) -> FloatArray:
    """Every viewer's own copy, which none can change."""
    out = np.array(values, dtype=float)
    out.flags.writeable = False
    return out


class LiveRecording:
    """Runs from `start()` until `stop()` (or the end of a replay)."""

    def __init__(self, db: Database, recording_id: str, device: Device, hub: Hub, *,
                 estimator: Estimator | None, estimate_id: str | None, flush_interval_s: float,
                 max_lag: int, keep_frames: bool = False,
                 on_end: Callable[[LiveRecording], Awaitable[None]] | None = None) -> None:
        self.db, self.id, self.device, self.hub = db, recording_id, device, hub
        self.estimator, self.estimate_id = estimator, estimate_id
        self.flush_interval_s, self.max_lag = flush_interval_s, max_lag
        self.state: RecordingState = RecordingState.RUNNING
        self.received = 0
        self.last_t = 0.0  # s since the first frame, device clock: the newest frame's
        self.device_gaps = 0
        self.live_skipped = 0
        self.poses_done = 0
        self.frames: list[RawFrame] | None = [] if keep_frames else None  # wizards read these
        self.rate = RateMeter()  # frames per second received lately (the device page shows it)
        self.alerts = LiveAlerts()  # disturbance and misfit events (server/live/alerts.py)
        self._on_end = on_end
        self._frame_buf: list[FrameRow] = []
        self._stored = 0
        self._flush_lock = threading.Lock()
        self._reader_done = False
        self._background: set[asyncio.Task[None]] = set()
        self._pose_buf: list[PoseRow] = []
        self._buf_lock = threading.Lock()
        self._queue: deque[tuple[int, RawFrame]] = deque()
        self._wake = threading.Condition()
        self._t0: float | None = None
        self._last_device_seq: int | None = None
        self._stopping = False
        self._reset_estimator = False
        self._tasks: list[asyncio.Task[Any]] = []
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stopped = asyncio.Event()

    # -- life cycle -----------------------------------------------------------------------
    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        await self.device.connect()
        if self.estimator is not None:
            self._thread = threading.Thread(target=self._estimate_loop, daemon=True,
                                            name=f"estimator-{self.id[:8]}")
            self._thread.start()
        self._tasks = [asyncio.create_task(self._read()), asyncio.create_task(self._watch()),
                       asyncio.create_task(self._flush_loop())]

    async def stop(self, state: RecordingState = RecordingState.STOPPED,
                   message: str = "") -> None:
        """Stop reading, let the estimator catch up, write everything, close the viewers.
        Whatever fails on the way, the buffered rows are written and the device is freed."""
        if self._stopping:
            await self._stopped.wait()
            return
        self._stopping = True
        try:
            try:
                await self.device.disconnect()
            except Exception:
                log.exception("disconnecting %s", self.device.id)
            reader = self._tasks[0]
            if not reader.done():  # frames already on their way still come in
                try:
                    await asyncio.wait_for(asyncio.shield(reader), 2.0)
                except TimeoutError:
                    reader.cancel()
            with self._wake:
                self._reader_done = True
                self._wake.notify_all()
            if self._thread is not None:
                await asyncio.to_thread(self._thread.join)
            for task in self._tasks[1:]:
                task.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)
        finally:
            self.state = state
            try:
                await asyncio.to_thread(self._flush, True, message)
            finally:
                for event in self.alerts.at_stop():  # a disturbance ends with the session
                    self.hub.publish(self.id, event)
                self.hub.publish(self.id, {"event": state, "frames": self.received})
                self.hub.close(state, recording_id=self.id)
                self._stopped.set()
                if self._on_end is not None:
                    await self._on_end(self)

    # -- the device side ------------------------------------------------------------------
    async def _read(self) -> None:
        """Every frame the device yields is taken, until its stream ends (after disconnect)."""
        try:
            async for frame in self.device.frames():
                self._take(frame)
        except Exception as exc:  # a broken device must not lose what was received
            log.exception("device %s failed", self.device.id)
            if not self._stopping:
                self._stop_later(f"device error: {exc}")
            return
        if not self._stopping:  # a replay came to its end
            self._stop_later("the recording ended")

    def _stop_later(self, message: str) -> None:
        task = asyncio.get_running_loop().create_task(self.stop(RecordingState.STOPPED, message))
        self._background.add(task)  # the loop keeps only a weak reference
        task.add_done_callback(self._background.discard)

    def _take(self, frame: RawFrame) -> None:
        if self._t0 is None:
            self._t0 = frame.t
        if self._last_device_seq is not None and frame.seq > self._last_device_seq + 1:
            self.device_gaps += frame.seq - self._last_device_seq - 1
        self._last_device_seq = frame.seq
        seq = self.received
        self.received += 1
        self.rate.tick()
        t = frame.t - self._t0
        self.last_t = t
        with self._buf_lock:
            self._frame_buf.append(FrameRow(seq, t, frame.seq, frame.raw, frame.quaternion))
        if self.frames is None and self.estimator is None:
            return
        local = RawFrame(seq, t, frame.raw, frame.quaternion)
        if self.frames is not None:
            self.frames.append(local)
        if self.estimator is not None:
            with self._wake:
                self._queue.append((seq, local))
                self._wake.notify()

    async def _watch(self) -> None:
        """Device drops and returns become states and messages."""
        while True:
            await asyncio.sleep(0.05)
            status = self.device.status
            if status == DeviceStatus.LOST and self.state == RecordingState.RUNNING:
                self.state = RecordingState.DEVICE_LOST
                self.hub.publish(self.id, {"event": RecordingState.DEVICE_LOST})
                await asyncio.to_thread(self._flush, False)
            elif status == DeviceStatus.CONNECTED and self.state == RecordingState.DEVICE_LOST:
                self.state = RecordingState.RUNNING
                self._reset_estimator = True
                self.hub.publish(self.id, {"event": "device_resumed"})
                await asyncio.to_thread(self._flush, False)

    # -- the estimator thread -------------------------------------------------------------
    def _estimate_loop(self) -> None:
        """Runs until the reader is done and every queued frame is estimated (or skipped)."""
        assert self.estimator is not None
        fingers = tuple(self.estimator.fingers)
        while True:
            with self._wake:
                while not self._queue and not self._reader_done:
                    self._wake.wait(0.2)
                if not self._queue:
                    return  # the reader is done, and nothing is left
                skipped = 0
                if not self._stopping:
                    while len(self._queue) > self.max_lag:
                        self._queue.popleft()
                        skipped += 1
                seq, frame = self._queue.popleft()
            if skipped:
                self.live_skipped += skipped
                self._publish({"event": "behind", "skipped": skipped,
                               "live_skipped": self.live_skipped})
            try:
                if self._reset_estimator:
                    self._reset_estimator = False
                    self.estimator.reset()
                try:
                    pose = self.estimator.feed(frame.t, frame.raw, frame.quaternion)
                except InputError as exc:  # e.g. the device clock went back: start afresh
                    log.warning("live estimate of frame %d: %s; the filter restarts", seq, exc)
                    self.estimator.reset()
                    self._publish({"event": "estimator_reset", "reason": str(exc)})
                    pose = self.estimator.feed(frame.t, frame.raw, frame.quaternion)
                status = STATUS_NAMES.index(pose.status)
            except Exception:  # one bad frame must not end the live estimate
                log.exception("live estimate of frame %d failed", seq)
                self.live_skipped += 1
                continue
            sd = getattr(pose, "sd_deg", None)
            with self._buf_lock:
                self._pose_buf.append(PoseRow(seq, frame.t, status, pose.residual_ut,
                                              pose.angles_deg, sd))
            self.poses_done += 1
            self._publish(PoseEvent(seq, float(pose.t), PoseStatus(pose.status),
                                    float(pose.residual_ut), fingers, _read_only(pose.angles_deg),
                                    None if sd is None else _read_only(sd)))
            for event in self.alerts.after(float(pose.t),
                                           getattr(self.estimator, "disturbance", None),
                                           getattr(self.estimator, "misfit", None)):
                self._publish(event)

    def _publish(self, message: Message) -> None:
        assert self._loop is not None
        self._loop.call_soon_threadsafe(self.hub.publish, self.id, message)

    # -- storage ----------------------------------------------------------------------------
    async def _flush_loop(self) -> None:
        while True:
            await asyncio.sleep(self.flush_interval_s)
            try:
                await asyncio.to_thread(self._flush, False)
            except Exception:  # the next flush retries with the rows still buffered
                log.exception("storing frames of %s failed", self.id)

    def _flush(self, final: bool, message: str = "") -> None:
        """One transaction with the buffered rows and the counters; one flush at a time (a
        periodic one still in flight when the session stops is waited for)."""
        with self._flush_lock:
            self._flush_now(final, message)

    def _flush_now(self, final: bool, message: str) -> None:
        with self._buf_lock:
            frames, self._frame_buf = self._frame_buf, []
            poses, self._pose_buf = self._pose_buf, []
        try:
            with self.db.session() as s:
                insert_frames(s, self.id, frames)
                if self.estimate_id is not None:
                    insert_poses(s, self.estimate_id, poses)
                rec = s.get(models.Recording, self.id)
                assert rec is not None
                rec.frame_count = self._stored + len(frames)  # what this commit makes durable
                rec.live_skipped = self.live_skipped
                rec.device_gaps = self.device_gaps
                rec.state = self.state
                if message:
                    rec.message = message
                if final:
                    rec.stopped_at = datetime.now(UTC)
                    if self.estimate_id is not None:
                        est = s.get(models.Estimate, self.estimate_id)
                        assert est is not None
                        est.state, est.progress = EstimateState.DONE, 1.0
                        est.finished_at = rec.stopped_at
            self._stored += len(frames)
        except Exception:
            with self._buf_lock:  # keep them for the next try
                self._frame_buf[:0] = frames
                self._pose_buf[:0] = poses
            raise
