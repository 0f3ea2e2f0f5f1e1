"""Run in a subprocess by test_lsl.py: a Hub's pose messages through `outlet_for` and `forward`
into a real pylsl inlet of the same machine, or an inlet on another process's stream; what the
inlet got is printed as JSON.

A process of its own because liblsl reads its configuration (LSLAPICFG) once, at its first call,
and keeps it: the test's machine-only configuration must be the first this process sees.

    python lsl_roundtrip.py JOB.json   (JOB: recording_id, fingers, rate_hz, messages)
    python lsl_roundtrip.py --listen NAME N   (N samples of another process's stream NAME;
                                               N = 0: only whether it is found)
"""

from __future__ import annotations

import asyncio
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pylsl

from estimator.io.poses import JOINTS
from server.live.events import Message, PoseEvent, PoseStatus
from server.live.fanout import Hub
from server.live.lsl import forward, outlet_for, stream_name

#: every blocking pylsl call is bounded by this (s), and waited for in a thread
CALL_TIMEOUT = 5.0


async def blocking(fn: Any, *args: Any) -> Any:
    """A blocking pylsl call in a worker thread, abandoned after 2 * CALL_TIMEOUT at most."""
    return await asyncio.wait_for(asyncio.to_thread(fn, *args), 2 * CALL_TIMEOUT)


def as_message(message: dict[str, Any]) -> Message:
    """The hub's message for one of the job's docs/api.md messages: a pose as the live session
    publishes it (a PoseEvent), an event as it is."""
    if "seq" not in message:
        return message
    fingers = tuple(message["fingers"])
    angles = np.array([[message["fingers"][f][j] for j in JOINTS] for f in fingers],
                      dtype=float).reshape(len(fingers), len(JOINTS))
    residual = message["residual_uT"]
    return PoseEvent(message["seq"], message["t"], PoseStatus(message["status"]),
                     math.nan if residual is None else residual, fingers, angles)


async def roundtrip(job: dict[str, Any]) -> dict[str, Any]:
    rid, messages = job["recording_id"], job["messages"]
    expected = sum("seq" in m for m in messages)
    hub = Hub()
    outlet = await blocking(outlet_for, rid, job["fingers"], job["rate_hz"])
    task = asyncio.create_task(forward(hub, rid, job["fingers"], outlet))
    found = await blocking(pylsl.resolve_byprop, "name", stream_name(rid), 1, CALL_TIMEOUT)
    if not found:
        raise SystemExit(f"no LSL stream named {stream_name(rid)!r} was found")
    inlet = pylsl.StreamInlet(found[0], max_buflen=60, recover=False)
    info = await blocking(inlet.info, CALL_TIMEOUT)
    await blocking(inlet.open_stream, CALL_TIMEOUT)  # samples pushed before this are not sent
    for message in messages:
        hub.publish(rid, as_message(message))
    samples: list[list[float]] = []
    stamps: list[float] = []
    deadline = time.monotonic() + CALL_TIMEOUT
    while len(samples) < expected and time.monotonic() < deadline:
        chunk, times = await blocking(inlet.pull_chunk, 0.2, expected - len(samples))
        samples += [[float(v) for v in row] for row in chunk]
        stamps += [float(t) for t in times]
    clock_at_end = pylsl.local_clock()
    await blocking(inlet.close_stream)
    hub.close("stopped", recording_id=rid)
    pushed = await asyncio.wait_for(task, 2 * CALL_TIMEOUT)
    del outlet  # the last reference: the stream leaves the network
    after = await blocking(pylsl.resolve_byprop, "name", stream_name(rid), 1, 1.0)
    return {"pushed": pushed, "xml": info.as_xml(), "found_after_close": len(after),
            "samples": [[None if math.isnan(v) else v for v in s] for s in samples],
            "timestamps": stamps, "clock_at_end": clock_at_end}

async def listen(name: str, n: int) -> dict[str, Any]:
    found = await blocking(pylsl.resolve_byprop, "name", name, 1, CALL_TIMEOUT if n else 1.0)
    if not found or not n:
        return {"found": len(found)}
    inlet = pylsl.StreamInlet(found[0], max_buflen=60, recover=False)
    info = await blocking(inlet.info, CALL_TIMEOUT)
    samples: list[list[float]] = []
    deadline = time.monotonic() + 2 * CALL_TIMEOUT
    while len(samples) < n and time.monotonic() < deadline:
        chunk, _ = await blocking(inlet.pull_chunk, 0.2, n - len(samples))
        samples += [[float(v) for v in row] for row in chunk]
    await blocking(inlet.close_stream)
    return {"found": len(found), "xml": info.as_xml(),
            "samples": [[None if math.isnan(v) else v for v in s] for s in samples]}


def main() -> None:
    if sys.argv[1] == "--listen":
        result = asyncio.run(listen(sys.argv[2], int(sys.argv[3])))
    else:
        result = asyncio.run(roundtrip(json.loads(Path(sys.argv[1]).read_text(encoding="utf-8"))))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
