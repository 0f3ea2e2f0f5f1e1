"""Publish a session's messages (its PoseEvents and event dicts) to every viewer subscribed to
it (in-process).

A Redis-backed hub with the same two methods could replace it when several server processes
share one database."""

from __future__ import annotations

import asyncio
from collections import defaultdict, deque
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from server.live.events import Message, is_pose, seq_of

#: a viewer that falls this far behind (1 s at 50 Hz) loses its oldest poses (it sees the gap
#: in `seq`), so its lag stays bounded instead of growing while it catches up: a busy browser
#: 200 messages behind showed a glove's drop 20 s late
QUEUE_SIZE = 50
#: a viewer that acknowledges what it has shown (`{"ack": seq}`, as the web pages do) gets no
#: new pose while this many sent are not yet acknowledged: what a slow browser has not read
#: waits in socket buffers the queue cannot see, and a glove's drop or a share's end waited
#: behind 20 s of poses there. Viewers that never acknowledge are not held back.
IN_FLIGHT = 100
CLOSE = {"event": "closed"}


@dataclass(eq=False)
class Subscriber:
    recording_id: str
    share_id: str | None = None
    queue: asyncio.Queue[Message] = field(
        default_factory=lambda: asyncio.Queue(QUEUE_SIZE))
    dropped: int = 0
    closed_reason: str = ""
    expiry: asyncio.TimerHandle | None = None
    acked: int | None = None  # the last seq the viewer says it has shown (None: it never says)
    #: the poses sent and not yet acknowledged (once the viewer acknowledges at all)
    unacked: deque[int] = field(default_factory=deque)

    def acknowledge(self, message: Any) -> None:
        """A viewer's `{"ack": seq}`; anything else a viewer sends is ignored."""
        if isinstance(message, dict) and type(message.get("ack")) is int:
            self.acked = max(self.acked if self.acked is not None else -1, message["ack"])
            while self.unacked and self.unacked[0] <= self.acked:
                self.unacked.popleft()

    def admits(self, message: Message) -> bool:
        """Whether a message is sent now: events always; a pose unless IN_FLIGHT poses sent
        are unacknowledged (then it is skipped and counted as dropped)."""
        seq = seq_of(message)
        if self.acked is None or seq is None:
            return True
        if len(self.unacked) >= IN_FLIGHT:
            self.dropped += 1
            return False
        self.unacked.append(seq)
        return True


def deliver(sub: Subscriber, message: Message) -> None:
    """Queue a message; when the viewer's queue is full its oldest pose goes. Events (a device
    drop and return, a mark, "behind") are kept: the page lists every one, and a slow browser
    that missed "device_lost" would never show that the glove dropped."""
    if sub.queue.full():
        held = [sub.queue.get_nowait() for _ in range(sub.queue.qsize())]
        oldest_pose = next((i for i, m in enumerate(held) if is_pose(m)), 0)
        del held[oldest_pose]
        for kept in held:
            sub.queue.put_nowait(kept)
        sub.dropped += 1
    sub.queue.put_nowait(message)


class Hub:
    def __init__(self) -> None:
        self._subs: dict[str, set[Subscriber]] = defaultdict(set)

    def subscribe(self, recording_id: str, share_id: str | None = None,
                  expires_at: datetime | None = None) -> Subscriber:
        """A new viewer; one that came by a share link is closed ('expired') when it expires."""
        sub = Subscriber(recording_id, share_id)
        self._subs[recording_id].add(sub)
        if expires_at is not None:
            seconds = (expires_at - datetime.now(UTC)).total_seconds()
            sub.expiry = asyncio.get_running_loop().call_later(
                max(0.0, seconds), self._end, sub, "expired")
        return sub

    def unsubscribe(self, sub: Subscriber) -> None:
        if sub.expiry is not None:
            sub.expiry.cancel()
        subs = self._subs.get(sub.recording_id)
        if subs is not None:
            subs.discard(sub)
            if not subs:
                del self._subs[sub.recording_id]

    def publish(self, recording_id: str, message: Message) -> None:
        """Must run on the event loop (threads use loop.call_soon_threadsafe)."""
        for sub in list(self._subs.get(recording_id, ())):
            deliver(sub, message)

    def close(self, reason: str, recording_id: str | None = None,
              share_id: str | None = None) -> None:
        """End the streams of a recording's viewers, or of one share's viewers."""
        for subs in self._subs.values():
            for sub in list(subs):
                if (recording_id is None or sub.recording_id == recording_id) and (
                        share_id is None or sub.share_id == share_id):
                    self._end(sub, reason)

    def _end(self, sub: Subscriber, reason: str) -> None:
        """The close reaches the viewer even when its queue is full."""
        sub.closed_reason = reason
        deliver(sub, CLOSE)
        self._subs.get(sub.recording_id, set()).discard(sub)

    def viewers(self, recording_id: str) -> int:
        return len(self._subs.get(recording_id, ()))
