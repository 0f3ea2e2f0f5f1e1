"""The LSL outlet of a live session: a real pylsl inlet on this machine receives every pose
pushed through a Hub; the pure parts (samples, argument checks, rates, pylsl missing) in-process.

liblsl is configured for this machine only (ResolveScope = machine, no IPv6, the known peer
127.0.0.1), so discovery stays on loopback. It reads that configuration once, at its first call,
for the life of the process: the round trip runs in a subprocess (lsl_roundtrip.py), whose first
liblsl call sees LSLAPICFG, and this test process never calls liblsl itself.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from server.devices.protocol import SensorInfo
from server.devices.simulated import SimulatedGlove
from server.live import lsl
from server.live.events import PoseEvent, PoseStatus
from server.live.fanout import Hub
from tests.server.flow import new_patient
from tests.server.live_server import LiveServer

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
MACHINE_ONLY = """\
[ports]
IPv6 = disable
[multicast]
ResolveScope = machine
[lab]
KnownPeers = {127.0.0.1}
[log]
level = -2
"""
FINGERS = ["index", "ring"]
#: the pose file's column names for FINGERS (docs/formats.md), written out
LABELS = ["index_mcp", "index_pip", "index_dip", "index_abd",
          "ring_mcp", "ring_pip", "ring_dip", "ring_abd"]
FAILED_SEQ = 3


def angle(seq: int, finger: int, joint: int) -> float:
    """Quarter degrees, exact in float32; abd negative."""
    value = 10.0 * seq + 2.5 * finger + 0.25 * joint + 5.0
    return -value if joint == 3 else value


def pose_messages(n: int) -> list[dict[str, Any]]:
    """docs/api.md live messages at 120 Hz device time; frame FAILED_SEQ failed; one event between."""
    out: list[dict[str, Any]] = []
    for seq in range(n):
        failed = seq == FAILED_SEQ
        out.append({"seq": seq, "t": round(0.5 + seq / 120.0, 4),
                    "status": "failed" if failed else "converged",
                    "residual_uT": None if failed else 0.4,
                    "fingers": {} if failed else {
                        f: dict(zip(("mcp", "pip", "dip", "abd"),
                                    (angle(seq, k, j) for j in range(4)), strict=True))
                        for k, f in enumerate(FINGERS)}})
        if seq == 1:
            out.append({"event": "behind", "skipped": 2, "live_skipped": 2})
    return out


@pytest.fixture()
def helper(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Any:
    """Run lsl_roundtrip.py with these arguments under the machine-only configuration; its JSON
    result (the subprocess is killed after 60 s). LSLAPICFG stays set for the test's own
    subprocesses (a server started by it)."""
    pytest.importorskip("pylsl")
    config = tmp_path / "lsl_api.cfg"
    config.write_text(MACHINE_ONLY, encoding="utf-8")
    monkeypatch.setenv("LSLAPICFG", str(config))

    def run(*args: str) -> dict[str, Any]:
        proc = subprocess.run([sys.executable, str(HERE / "lsl_roundtrip.py"), *args],
                              cwd=tmp_path, env=dict(os.environ), capture_output=True,
                              text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr[-3000:]
        result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
        return result
    return run


@pytest.fixture()
def roundtrip(helper: Any, tmp_path: Path) -> Any:
    def run(job: dict[str, Any]) -> dict[str, Any]:
        path = tmp_path / "job.json"
        path.write_text(json.dumps(job), encoding="utf-8")
        result: dict[str, Any] = helper(str(path))
        return result
    return run


@pytest.mark.slow
def test_an_inlet_on_this_machine_receives_every_pose(roundtrip: Any) -> None:
    messages = pose_messages(8)
    got = roundtrip({"recording_id": "rec-lsl-1", "fingers": FINGERS, "rate_hz": 120.0,
                     "messages": messages})
    poses = [m for m in messages if "seq" in m]
    assert got["pushed"] == len(poses) == 8  # the event message is no sample

    info = ET.fromstring(got["xml"])
    assert info.findtext("name") == "MagHand rec-lsl-1"
    assert info.findtext("type") == "MoCap"
    assert info.findtext("channel_format") == "float32"
    assert int(info.findtext("channel_count") or 0) == len(LABELS)
    assert float(info.findtext("nominal_srate") or 0) == 120.0
    channels = info.findall("desc/channels/channel")
    assert [c.findtext("label") for c in channels] == LABELS
    assert {c.findtext("unit") for c in channels} == {"degrees"}

    samples = np.array([[math.nan if v is None else v for v in s] for s in got["samples"]])
    expected = np.array([[angle(seq, k, j) for k in range(len(FINGERS)) for j in range(4)]
                         for seq in range(8)])
    expected[FAILED_SEQ] = math.nan
    assert samples.shape == expected.shape
    np.testing.assert_array_equal(samples, expected)  # NaN == NaN here; values exact in float32

    # the device's spacing is kept, on LSL's clock (the first sample a moment before "now")
    stamps = np.array(got["timestamps"])
    np.testing.assert_allclose(np.diff(stamps), np.diff([m["t"] for m in poses]), atol=1e-6)
    assert 0.0 <= got["clock_at_end"] - stamps[0] < 30.0
    assert got["found_after_close"] == 0  # the stream leaves the network with the session


@pytest.mark.slow
def test_a_live_session_with_maghand_lsl_is_an_lsl_stream(helper: Any, tmp_path: Path) -> None:
    """The wiring: MAGHAND_LSL=1, a session on the simulated glove (index finger, 100 Hz), an
    inlet in another process; the stream ends with the session."""
    server = LiveServer(tmp_path / "data", None, lsl=1).start()  # inherits LSLAPICFG
    try:
        with server.client(server.token()) as c:
            patient = new_patient(c)
            r = c.post("/api/sessions", json={"patient_id": patient["id"], "device_id": "sim"})
            assert r.status_code == 201, r.text
            name = f"MagHand {r.json()['id']}"
            got = helper("--listen", name, "30")
            assert c.post(f"/api/sessions/{r.json()['id']}/stop").status_code == 200
            for _ in range(3):  # the outlet goes a moment after the stop answers
                found_after_stop = helper("--listen", name, "0")["found"]
                if not found_after_stop:
                    break
    finally:
        server.stop()
    info = ET.fromstring(got["xml"])
    labels = [c.findtext("label") for c in info.findall("desc/channels/channel")]
    assert labels == ["index_mcp", "index_pip", "index_dip", "index_abd"]
    assert float(info.findtext("nominal_srate") or 0) == 100.0  # the simulated glove's rate
    assert len(got["samples"]) == 30 and {len(s) for s in got["samples"]} == {4}
    finite = [v for s in got["samples"] for v in s if v is not None]
    assert finite and all(-180.0 <= v <= 180.0 for v in finite)  # angles in degrees
    assert found_after_stop == 0


def test_a_sample_follows_the_pose_file_columns() -> None:
    pose = PoseEvent(0, 0.0, PoseStatus.BOUNDED, 0.5, ("ring", "index"),
                     np.array([[1.5, 2.0, 3.0, -4.0], [10.0, 20.0, math.nan, 5.0]]))
    sample = lsl.pose_sample(pose, FINGERS)
    assert len(sample) == len(LABELS)
    by_label = dict(zip(LABELS, sample, strict=True))
    assert by_label["index_mcp"] == 10.0 and by_label["index_abd"] == 5.0
    assert math.isnan(by_label["index_dip"])  # a value the estimate lacks
    assert [by_label[f"ring_{j}"] for j in ("mcp", "pip", "dip", "abd")] == [1.5, 2.0, 3.0, -4.0]
    failed = dataclasses.replace(pose, status=PoseStatus.FAILED)  # no angles, whatever it holds
    assert all(math.isnan(v) for v in lsl.pose_sample(failed, FINGERS))
    assert all(math.isnan(v) for v in lsl.pose_sample(pose, ["middle"]))  # a finger it lacks


@pytest.mark.parametrize(("args", "field"), [
    (("", FINGERS, 100.0), "recording_id"),
    (("r", [], 100.0), "fingers"),
    (("r", ["index", "thumb"], 100.0), "thumb"),
    (("r", ["index", "index"], 100.0), "twice"),
    (("r", FINGERS, 0.0), "rate_hz"),
    (("r", FINGERS, math.inf), "rate_hz"),
])
def test_bad_arguments_are_named(args: tuple[Any, ...], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        lsl.outlet_for(*args)
    with pytest.raises(ValueError, match=field):
        lsl.start_outlet(Hub(), *args)


def test_without_pylsl_a_session_goes_on_with_one_warning(
        monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setitem(sys.modules, "pylsl", None)  # `import pylsl` now raises ImportError
    monkeypatch.setattr(lsl, "_warned_missing", False)
    hub = Hub()
    with caplog.at_level(logging.WARNING, logger="maghand.live"):
        assert lsl.start_outlet(hub, "rec-a", FINGERS) is None
        assert lsl.start_outlet(hub, "rec-b", FINGERS) is None
    assert [r.getMessage() for r in caplog.records].count(caplog.records[0].getMessage()) == 1
    assert "pylsl" in caplog.records[0].getMessage() and len(caplog.records) == 1
    assert hub.viewers("rec-a") == hub.viewers("rec-b") == 0  # nothing left subscribed
    with pytest.raises(ImportError):
        lsl.outlet_for("rec-a", FINGERS, 100.0)


def test_the_stream_rate_is_the_devices() -> None:
    assert lsl.device_rate(SimulatedGlove("g", rate_hz=250.0, n_sensors=4)) == 250.0

    class Ble:  # a BLE glove knows its rate from the sensor info read at connect
        info = SensorInfo(("s0",), 0, 200, ())
    assert lsl.device_rate(Ble()) == 200.0
    assert lsl.device_rate(object()) == lsl.DEFAULT_RATE_HZ == 100.0
