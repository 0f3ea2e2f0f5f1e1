"""A fake radio for a running server: MAGHAND_BLE_BACKEND=tests.server.devices.fake_radio:backends
puts two brackets on the air, a v1 glove and the thesis' RFduino one, heard with different
signal strengths. The brackets are made once per process, so the scan and every glove share them."""

from __future__ import annotations

from functools import cache

from server.devices.ble import BleakBackends
from tests.server.devices.fake_bleak import FakeBracket, fake_backends

#: the MAGHAND_BLE_BACKEND value that loads this radio
SPEC = "tests.server.devices.fake_radio:backends"
#: sensor ids of the simulated glove's 4-sensor rig, so a patient's rig fits the v1 glove
SENSOR_IDS = ("s0", "s1", "s2", "s3")
V1 = FakeBracket("AA:BB:CC:00:00:01", "MagHand-A", rate_hz=100, rssi=-48, sensor_ids=SENSOR_IDS)
LEGACY = FakeBracket("AA:BB:CC:00:00:02", "RFduino", legacy=True, rate_hz=50, rssi=-71)


@cache
def backends() -> BleakBackends:
    """bleak backends that hear exactly V1 and LEGACY."""
    return fake_backends(V1, LEGACY)
