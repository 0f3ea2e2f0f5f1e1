"""The server's BleGlove, through the real BleakScanner / BleakClient over the fake radio,
talking to a bracket whose sensor info, control replies and frames are made by the firmware's
C code (its drivers reading simulated parts, its scheduler, packer and control handler)."""

from __future__ import annotations

import asyncio
import struct

import numpy as np
import pytest
from bleak.exc import BleakError

from server.devices import protocol as p
from server.devices.ble import BleGlove, BleGloveError
from tests.firmware.conftest import LIS3MDL_LSB_PER_GAUSS, VectorTool
from tests.server.devices.fake_bleak import FakeBracket, FakeClient, fake_backends
from tests.server.devices.test_ble import run, take


class FirmwareBracket(FakeBracket):
    """A FakeBracket on the air whose bytes all come from the firmware's vector tool; `sent`
    holds (device seq, the field each part was given, µT)."""

    def __init__(self, tool: VectorTool, address: str, n_sensors: int, rate_hz: int) -> None:
        super().__init__(address, "MagHand-FW", n_sensors=n_sensors, rate_hz=rate_hz)
        self.tool = tool
        self.replies: list[bytes] = []  # what the firmware answered, in order
        assert tool.ask(f"bracket lis3mdl {n_sensors} {rate_hz} 0") == str(n_sensors)

    def read(self, uuid: str) -> bytearray:
        if uuid == p.INFO_UUID:
            return bytearray.fromhex(self.tool.ask("info"))
        return super().read(uuid)

    def write(self, uuid: str, data: bytes) -> None:
        if uuid != p.CONTROL_UUID:
            raise BleakError(f"{uuid} is not writable")
        self.commands.append(data)
        reply = bytes.fromhex(self.tool.ask("command " + data.hex()))
        self.replies.append(reply)
        if reply[:2] == b"\x83\x00":
            self.rate_hz = struct.unpack_from("<H", reply, 2)[0]
        self._reply(reply)

    def release(self, client: FakeClient) -> None:
        self.tool.ask("disconnect")
        super().release(client)

    def field_for(self, k: int) -> np.ndarray:
        """(N, 3) µT the parts see at the k-th tick (the vector tool's `sample` convention)."""
        base = np.array([35.0 + 0.5 * k, -120.0 + k, 250.0 - 0.25 * k])
        return np.array([[base[0] + i, base[1] - i, base[2]] for i in range(self.n)])

    async def _sample(self) -> None:
        loop = asyncio.get_running_loop()
        due, k = loop.time(), 0
        while True:
            due += 1.0 / self.rate_hz
            await asyncio.sleep(max(0.0, due - loop.time()))
            base = [float(v) for v in self.field_for(k)[0]]
            packet = bytes.fromhex(self.tool.ask(f"sample {base[0]!r} {base[1]!r} {base[2]!r}"))
            if packet and p.DATA_UUID in self._subs:
                self._subs[p.DATA_UUID](bytearray(packet))
                self.sent.append((struct.unpack_from("<I", packet, 2)[0], self.field_for(k)))
            k += 1


def test_ble_glove_streams_and_configures_the_firmware(firmware: VectorTool) -> None:
    async def body() -> None:
        bracket = FirmwareBracket(firmware, "FE:00:00:00:00:01", n_sensors=4, rate_hz=100)
        glove = BleGlove("fw", local_name="MagHand-FW", backend=fake_backends(bracket))
        await glove.connect()
        assert glove.sensor_ids == ["m0", "m1", "m2", "m3"]
        assert glove.info is not None and glove.info.rate_hz == 100
        frames = await take(glove, 20)
        by_seq = dict(bracket.sent)
        scale = 100 / LIS3MDL_LSB_PER_GAUSS[0]
        for frame in frames:  # every frame the firmware sent, each reading within half a count
            np.testing.assert_allclose(frame.raw, by_seq[frame.seq], atol=scale / 2 + 1e-6)
        assert np.all(np.diff([f.seq for f in frames]) == 1) and glove.stats.crc_errors == 0

        assert await glove.set_range(2) == 2
        assert await glove.set_rate(200) == 200
        with pytest.raises(BleGloveError, match="NOT_SUPPORTED"):
            await glove.set_rate(5000)
        with pytest.raises(BleGloveError, match="NOT_SUPPORTED"):
            await glove.set_range(9)
        later = await take(glove, 20)
        by_seq = dict(bracket.sent)
        scale = 100 / LIS3MDL_LSB_PER_GAUSS[2]
        settled = [f for f in later if f.seq > frames[-1].seq + 2]
        assert settled
        for frame in settled:
            np.testing.assert_allclose(frame.raw, by_seq[frame.seq], atol=scale / 2 + 1e-6)
        await glove.disconnect()
        assert bracket.commands[0] == b"\x01" and bracket.commands[-1] == b"\x02"
        assert bracket.replies[0] == b"\x81\x00" and bracket.replies[-1] == b"\x82\x00"
        assert bracket.replies[-3][:2] == b"\x83\x03"  # 5000 Hz: not supported
        bracket.power_off()

    run(body())
