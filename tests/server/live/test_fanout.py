"""The fan-out hub: every viewer gets every message in order; a slow viewer loses its oldest
poses, never an event, and nobody else's; closing a share ends only its viewers."""

from __future__ import annotations

import asyncio
from datetime import UTC, datetime, timedelta
from typing import Any

from server.live.events import Message
from server.live.fanout import CLOSE, IN_FLIGHT, QUEUE_SIZE, Hub, Subscriber


def as_dict(message: Message) -> dict[str, Any]:
    """These tests publish dicts (the hub treats one without "event" as a pose)."""
    assert isinstance(message, dict), message
    return message

def test_slow_viewer_loses_only_its_oldest_messages() -> None:
    async def run() -> None:
        hub = Hub()
        fast, slow = hub.subscribe("r"), hub.subscribe("r")
        other = hub.subscribe("elsewhere")
        got: list[int] = []
        for seq in range(QUEUE_SIZE + 50):
            hub.publish("r", {"seq": seq})
            got.append(as_dict(await fast.queue.get())["seq"])
        assert got == list(range(QUEUE_SIZE + 50))
        assert slow.dropped == 50 and slow.queue.qsize() == QUEUE_SIZE
        assert as_dict(await slow.queue.get())["seq"] == 50  # the newest QUEUE_SIZE remain
        assert other.queue.empty()
    asyncio.run(run())


def test_a_slow_viewer_keeps_every_event() -> None:
    async def run() -> None:
        hub = Hub()
        slow = hub.subscribe("r")
        hub.publish("r", {"seq": 0})
        hub.publish("r", {"event": "device_lost"})
        for seq in range(1, 2 * QUEUE_SIZE):
            hub.publish("r", {"seq": seq})
        hub.publish("r", {"event": "device_resumed"})
        items = [slow.queue.get_nowait() for _ in range(slow.queue.qsize())]
        assert len(items) == QUEUE_SIZE and slow.dropped == QUEUE_SIZE + 2  # of 2 Q + 2
        assert items[0] == {"event": "device_lost"} and items[-1] == {"event": "device_resumed"}
        seqs = [as_dict(m)["seq"] for m in items[1:-1]]  # the newest poses, in order
        assert seqs == list(range(2 * QUEUE_SIZE - len(seqs), 2 * QUEUE_SIZE))
    asyncio.run(run())


def test_closing_a_share_ends_only_its_viewers() -> None:
    async def run() -> None:
        hub = Hub()
        guest, user = hub.subscribe("r", share_id="s1"), hub.subscribe("r")
        for seq in range(QUEUE_SIZE):  # a full queue still receives the close
            hub.publish("r", {"seq": seq})
        hub.close("revoked", share_id="s1")
        assert hub.viewers("r") == 1
        items = [guest.queue.get_nowait() for _ in range(guest.queue.qsize())]
        assert items[-1] is CLOSE and guest.closed_reason == "revoked"
        assert user.queue.qsize() == QUEUE_SIZE and user.closed_reason == ""
        hub.unsubscribe(user)
        assert hub.viewers("r") == 0
    asyncio.run(run())


def test_a_share_viewer_is_closed_when_its_share_expires() -> None:
    async def run() -> None:
        hub = Hub()
        soon = datetime.now(UTC) + timedelta(seconds=0.05)
        guest = hub.subscribe("r", share_id="s1", expires_at=soon)
        user = hub.subscribe("r")
        left = hub.subscribe("r", share_id="s2", expires_at=soon)
        hub.unsubscribe(left)  # a viewer that already left: its timer is cancelled
        assert await asyncio.wait_for(guest.queue.get(), 2.0) is CLOSE
        assert guest.closed_reason == "expired"
        assert user.queue.empty() and left.queue.empty()
        assert hub.viewers("r") == 1
    asyncio.run(run())


def test_a_viewer_that_acknowledges_is_held_to_in_flight_poses() -> None:
    sub = Subscriber("r")
    assert all(sub.admits({"seq": i}) for i in range(3 * IN_FLIGHT))  # never acknowledged
    sub.acknowledge({"ack": 5})
    sub.acknowledge({"ack": 3})  # an older ack does not move it back
    sub.acknowledge({"ack": "9"})
    sub.acknowledge({"ack": True})
    sub.acknowledge([7])
    assert sub.acked == 5
    sent = [i for i in range(10, 10 + 3 * IN_FLIGHT) if sub.admits({"seq": i})]
    assert sent == list(range(10, 10 + IN_FLIGHT)) and sub.dropped == 2 * IN_FLIGHT
    assert sub.admits({"event": "device_lost"})  # events always go
    sub.acknowledge({"ack": sent[-1]})  # it caught up: the newest poses come again
    assert sub.admits({"seq": 1000}) and sub.admits({"seq": 1001})
