"""The live stream's flow control through the real server: a viewer that acknowledges what it
has shown is sent no more than IN_FLIGHT poses ahead of that, still gets every event while held
back, and gets poses again (with a gap in seq) once it acknowledges; one that never
acknowledges gets every pose."""

from __future__ import annotations

import json
import time
from typing import Any

import pytest
from websockets.exceptions import ConnectionClosed

from server.live.fanout import IN_FLIGHT
from tests.server.flow import live_session, new_patient, wait_until
from tests.server.in_process import AnyServer, Socket


def drain(ws: Socket, quiet_s: float = 0.5, limit_s: float = 10.0
          ) -> list[dict[str, Any]]:
    """Every message that arrives until none has come for `quiet_s` (or `limit_s` passed)."""
    got: list[dict[str, Any]] = []
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        try:
            got.append(json.loads(ws.recv(timeout=quiet_s)))
        except TimeoutError:
            break
    return got


def next_pose(ws: Socket) -> dict[str, Any]:
    """The next pose message (events before it are passed over)."""
    while True:
        message: dict[str, Any] = json.loads(ws.recv(timeout=10))
        if "seq" in message:
            return message


@pytest.mark.slow  # waits on the glove's clock: 6–9 s of holding back, a drop and catching up
def test_an_acknowledging_viewer_is_held_back_but_never_misses_an_event(
        server: AnyServer) -> None:
    with server.client(server.token()) as c:
        patient = new_patient(c, "Ack Example")
        sid = live_session(c, patient["id"])

        def poses() -> int:
            return int(c.get(f"/api/sessions/{sid}").json()["live_poses"])
        wait_until(lambda: poses() > 5)
        path = (f"/api/sessions/{sid}/stream?token={server.token()}")
        with server.connect(path) as ws, server.connect(path) as silent:
            assert json.loads(ws.recv())["event"] == "subscribed"
            assert json.loads(silent.recv())["event"] == "subscribed"
            first = next_pose(ws)
            ws.send(json.dumps({"ack": first["seq"]}))
            ws.send("not json")  # ignored, as before
            time.sleep(1.0)
            held = [m["seq"] for m in drain(ws) if "seq" in m]  # sent before it was held back
            produced = poses()
            wait_until(lambda: poses() > produced + IN_FLIGHT // 2, timeout=20)  # it went on
            assert [m for m in drain(ws) if "seq" in m] == [], "poses came while held back"

            assert c.post("/api/devices/sim/simulate", json={"drop_s": 0.5}).status_code == 204
            seen: list[dict[str, Any]] = []
            end = time.monotonic() + 20
            while time.monotonic() < end and not any(m.get("event") == "device_lost"
                                                     for m in seen):
                seen.extend(drain(ws, 0.2, 1.0))
            assert {"event": "device_lost"} in seen and not any("seq" in m for m in seen)

            last = max(held, default=first["seq"])
            ws.send(json.dumps({"ack": last}))  # caught up: the newest poses come again
            resumed = next_pose(ws)
            assert resumed["seq"] > last + IN_FLIGHT  # a gap: what it missed meanwhile

            # the viewer that never acknowledges was not held back
            silent_seqs = [m["seq"] for m in drain(silent, limit_s=2.0) if "seq" in m]
            assert silent_seqs and silent_seqs[-1] > first["seq"] + 2 * IN_FLIGHT
        assert c.post(f"/api/sessions/{sid}/stop").status_code == 200


def test_a_bad_acknowledgement_is_ignored(server: AnyServer) -> None:
    with server.client(server.token()) as c:
        patient = new_patient(c, "Bad Ack Example")
        sid = live_session(c, patient["id"])
        path = (f"/api/sessions/{sid}/stream?token={server.token()}")
        with server.connect(path) as ws:
            assert json.loads(ws.recv())["event"] == "subscribed"
            for bad in ({"ack": "12"}, {"ack": 1.5}, {"ack": True}, [1, 2], {"other": 1}):
                ws.send(json.dumps(bad))
            ws.send(b"\x00binary")
            first = next_pose(ws)
            time.sleep(1.5)
            try:
                later = [m["seq"] for m in drain(ws, limit_s=2.0) if "seq" in m]
            except ConnectionClosed as exc:  # pragma: no cover - the failure this guards
                raise AssertionError(f"the server closed the stream: {exc}") from exc
            assert later and later[-1] > first["seq"] + IN_FLIGHT  # not held back
        assert c.post(f"/api/sessions/{sid}/stop").status_code == 200
