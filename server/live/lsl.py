"""A Lab Streaming Layer outlet per live session (optional extra `lsl`: pylsl).

Research setups record MagHand's poses next to EEG, EMG or motion capture (e.g. in LabRecorder).
Each pose of a session (the hub's PoseEvents, unrounded) becomes one sample of the stream
`MagHand <recording id>`, type "MoCap": one float32 channel per finger and joint in the pose
file's column order (`index_mcp`, `index_pip`, ...), degrees, NaN for a failed frame. Events
are not samples. Sample times are the device clock (the pose's `t`) moved onto LSL's clock at
the first pose, so the stream keeps the device's spacing.

pylsl is imported on first use: the server runs without it. Discovery follows liblsl's own
configuration (the file named by LSLAPICFG, else lsl_api.cfg); `[multicast] ResolveScope =
machine` keeps it on this computer.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable, Sequence
from typing import Any

from estimator.io.poses import JOINTS, pose_columns
from estimator.rig import FINGERS
from server.live.events import PoseEvent
from server.live.fanout import CLOSE, Hub, Subscriber

log = logging.getLogger("maghand.live")

#: the stream's nominal rate when the device does not say its own (Hz)
DEFAULT_RATE_HZ = 100.0
STREAM_TYPE = "MoCap"
UNIT = "degrees"

_running: set[asyncio.Task[int]] = set()  # the event loop keeps only weak references to tasks
_warned_missing = False


def stream_name(recording_id: str) -> str:
    return f"MagHand {recording_id}"


def _check(recording_id: str, fingers: Sequence[str]) -> list[str]:
    """The fingers as a list; ValueError naming the bad argument."""
    if not isinstance(recording_id, str) or not recording_id.strip():
        raise ValueError(f"recording_id: expected a non-empty string, got {recording_id!r}")
    names = list(fingers)
    if not names:
        raise ValueError("fingers: at least one finger is needed")
    unknown = [f for f in names if f not in FINGERS]
    if unknown:
        raise ValueError(f"fingers: unknown {unknown} (expected some of {', '.join(FINGERS)})")
    if len(set(names)) != len(names):
        raise ValueError(f"fingers: {names} names a finger twice")
    return names


def _check_rate(rate_hz: float) -> None:
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float) or not (
            math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz: expected a positive number of Hz, got {rate_hz!r}")


def _pylsl() -> Any:
    """The pylsl module; ImportError without the `lsl` extra."""
    import pylsl
    return pylsl


def outlet_for(recording_id: str, fingers: Sequence[str], rate_hz: float) -> Any:
    """A pylsl StreamOutlet for one session: 4 float32 channels per finger (mcp, pip, dip, abd,
    degrees), labelled like the pose file's columns; nominal rate `rate_hz` (Hz)."""
    names = _check(recording_id, fingers)
    _check_rate(rate_hz)
    pylsl = _pylsl()
    labels = pose_columns(names)
    info = pylsl.StreamInfo(stream_name(recording_id), STREAM_TYPE, len(labels), float(rate_hz),
                            "float32", f"maghand-{recording_id}")
    channels = info.desc().append_child("channels")
    for label in labels:
        channel = channels.append_child("channel")
        channel.append_child_value("label", label)
        channel.append_child_value("unit", UNIT)
        channel.append_child_value("type", "JointAngle")
    info.desc().append_child("acquisition").append_child_value("manufacturer", "MagHand")
    return pylsl.StreamOutlet(info)


def pose_sample(pose: PoseEvent, fingers: Sequence[str]) -> list[float]:
    """The sample of one pose: len(fingers) * 4 angles (degrees) in `pose_columns` order; NaN
    for every channel of a failed frame and of a finger the pose lacks."""
    out: list[float] = []
    for finger in fingers:
        angles = pose.angles_of(finger)
        out.extend([math.nan] * len(JOINTS) if angles is None else [float(a) for a in angles])
    return out


async def _pump(hub: Hub, sub: Subscriber, fingers: Sequence[str], outlet: Any,
                clock: Callable[[], float]) -> int:
    """Push the subscriber's poses until CLOSE; the number pushed."""
    count = 0
    offset: float | None = None  # LSL clock minus device clock, fixed at the first pose
    try:
        while True:
            message = await sub.queue.get()
            if message is CLOSE:
                return count
            if not isinstance(message, PoseEvent):
                continue  # an event is no sample
            t = message.t
            if offset is None:
                offset = clock() - t
            outlet.push_sample(pose_sample(message, fingers), offset + t)
            count += 1
    finally:
        hub.unsubscribe(sub)


async def forward(hub: Hub, recording_id: str, fingers: Sequence[str], outlet: Any) -> int:
    """Push every pose of the recording to `outlet` until the hub closes its stream;
    returns how many were pushed. Subscribes when first awaited (`start_outlet` subscribes at
    once, so nothing published after it is missed)."""
    names = _check(recording_id, fingers)
    return await _pump(hub, hub.subscribe(recording_id), names, outlet, _pylsl().local_clock)


async def _serve(hub: Hub, sub: Subscriber, fingers: list[str], rate_hz: float) -> int:
    try:
        # the first outlet of a process loads liblsl's configuration and binds its sockets
        outlet = await asyncio.to_thread(outlet_for, sub.recording_id, fingers, rate_hz)
    except BaseException:
        hub.unsubscribe(sub)
        raise
    holder = [outlet]
    del outlet
    try:
        return await _pump(hub, sub, fingers, holder[0], _pylsl().local_clock)
    finally:
        # dropping the last reference destroys the outlet (its stream leaves the network,
        # inlets are told); that takes some ms, so not on the event loop
        await asyncio.to_thread(holder.clear)


def _finished(task: asyncio.Task[int]) -> None:
    _running.discard(task)
    if not task.cancelled() and task.exception() is not None:
        log.error("LSL outlet %s failed", task.get_name(), exc_info=task.exception())


def start_outlet(hub: Hub, recording_id: str, fingers: Sequence[str],
                 rate_hz: float = DEFAULT_RATE_HZ) -> asyncio.Task[int] | None:
    """Stream the recording's poses over LSL until it closes, in a task of the running loop
    (its result: the number of samples pushed). Without pylsl: a warning (once) and None."""
    global _warned_missing
    names = _check(recording_id, fingers)
    _check_rate(rate_hz)
    try:
        _pylsl()
    except ImportError:
        if not _warned_missing:
            _warned_missing = True
            log.warning("MAGHAND_LSL is set but pylsl is not installed (pip install "
                        "'maghand[lsl]'): live sessions have no LSL stream")
        return None
    sub = hub.subscribe(recording_id)  # now, not when the task first runs
    task = asyncio.get_running_loop().create_task(_serve(hub, sub, names, float(rate_hz)),
                                                  name=f"lsl-{recording_id}")
    _running.add(task)
    task.add_done_callback(_finished)
    return task


def device_rate(device: object) -> float:
    """The device's frame rate (Hz) where it says one (the simulated glove's `rate_hz`, a BLE
    glove's sensor info after connecting), else DEFAULT_RATE_HZ."""
    info = getattr(device, "info", None)
    for rate in (getattr(device, "rate_hz", None), getattr(info, "rate_hz", None)):
        if isinstance(rate, int | float) and not isinstance(rate, bool) and math.isfinite(
                rate) and rate > 0:
            return float(rate)
    return DEFAULT_RATE_HZ
