"""An in-process bleak backend: simulated brackets that advertise, serve their GATT table,
answer control writes and notify frames from an asyncio task, and can drop the link.

`fake_backends(*brackets)` returns scanner and client backend classes bound to those brackets,
for `BleakScanner(backend=...)` / `BleakClient(backend=...)`. The control handling parses the
bytes with struct from docs/protocol.md, independently of the protocol module."""

from __future__ import annotations

import asyncio
import struct
from typing import Any, ClassVar

import numpy as np
from bleak.args import SizedBuffer
from bleak.assigned_numbers import CharacteristicPropertyName
from bleak.backends.characteristic import BleakGATTCharacteristic
from bleak.backends.client import BaseBleakClient, NotifyCallback
from bleak.backends.descriptor import BleakGATTDescriptor
from bleak.backends.device import BLEDevice
from bleak.backends.scanner import AdvertisementData, AdvertisementDataCallback, BaseBleakScanner
from bleak.backends.service import BleakGATTService, BleakGATTServiceCollection
from bleak.exc import BleakError

from server.devices import protocol as p
from server.devices.base import FloatArray
from server.devices.ble import BleakBackends

SCALE = 0.016  # µT per count at range code 1
RANGES = (p.RangeInfo(0, 200.0, 0.008), p.RangeInfo(1, 400.0, SCALE))
Props = list[CharacteristicPropertyName]


class FakeBracket:
    """A bracket (v1, or the thesis' RFduino glove when `legacy`) sampling at rate_hz from
    the first connection on. `sent` holds (device seq, raw µT (N, 3)) of every frame actually
    notified; frames sampled while no client listens are not sent, as on the real device.
    `rssi` is the signal strength (dBm) its advertisements are heard with."""

    def __init__(self, address: str, name: str, *, legacy: bool = False, n_sensors: int = 4,
                 rate_hz: int = 200, first_seq: int = 0, first_ts_us: int = 0,
                 service_uuid: str | None = None, sensor_ids: tuple[str, ...] | None = None,
                 rssi: int = -60) -> None:
        self.address, self.name, self.legacy, self.n = address, name, legacy, n_sensors
        self.rssi = rssi
        self.service_uuid = service_uuid or (p.LEGACY_SERVICE_UUID if legacy else p.SERVICE_UUID)
        self.sensor_ids = sensor_ids or tuple(f"f{i}" for i in range(n_sensors))
        self.rate_hz, self.range_code = rate_hz, 1
        self.seq, self.ts_us = first_seq, first_ts_us
        self.serial = "SN-" + address[-5:].replace(":", "")
        self.advertising = True
        self.fail_connects = 0  # refuse this many connection attempts
        self.connect_times: list[float] = []  # loop time of every connection attempt
        self.commands: list[bytes] = []  # control writes received
        self.sent: list[tuple[int, FloatArray]] = []
        self.link: FakeClient | None = None
        self.streaming = False
        self._subs: dict[str, NotifyCallback] = {}
        self._task: asyncio.Task[None] | None = None

    # the link, as seen from the client backend
    def accept(self, client: FakeClient) -> None:
        loop = asyncio.get_running_loop()
        self.connect_times.append(loop.time())
        if not self.advertising or self.link is not None:
            raise BleakError(f"{self.address}: not connectable")
        if self.fail_connects > 0:
            self.fail_connects -= 1
            raise BleakError(f"{self.address}: connection failed (simulated)")
        self.link, self.streaming, self._subs = client, False, {}
        if self._task is None:
            self._task = loop.create_task(self._sample())

    def release(self, client: FakeClient) -> None:
        if self.link is client:
            self.link, self.streaming, self._subs = None, False, {}

    def drop_link(self, down_for: float = 0.0) -> None:
        """Lose the link without the client asking; advertise again after down_for s."""
        client = self.link
        self.advertising = False
        if client is not None:
            self.release(client)
            client.lost()
        asyncio.get_running_loop().call_later(down_for, setattr, self, "advertising", True)

    def power_off(self) -> None:
        if self._task is not None:
            self._task.cancel()

    def gatt(self) -> BleakGATTServiceCollection:
        """The GATT table: services with (uuid, properties) characteristics."""
        read: Props = ["read"]
        table: list[tuple[str, list[tuple[str, Props]]]]
        if self.legacy:
            table = [(p.LEGACY_SERVICE_UUID, [(p.LEGACY_DATA_UUID, ["notify"]),
                                              ("00002222-0000-1000-8000-00805f9b34fb", ["write"])])]
        else:
            table = [(p.DIS_SERVICE_UUID, [(p.MODEL_UUID, read), (p.SERIAL_UUID, read),
                                           (p.FIRMWARE_UUID, read)]),
                     (p.SERVICE_UUID, [(p.DATA_UUID, ["notify"]), (p.CONTROL_UUID, ["write", "notify"]),
                                       (p.INFO_UUID, read)])]
        services, handle = BleakGATTServiceCollection(), 1
        for service_uuid, chars in table:
            service = BleakGATTService(None, handle, service_uuid)
            services.add_service(service)
            for uuid, props in chars:
                handle += 2
                services.add_characteristic(
                    BleakGATTCharacteristic(None, handle, uuid, props, lambda: 244, service))
            handle += 1
        return services

    def read(self, uuid: str) -> bytearray:
        values = {p.MODEL_UUID: b"MagHand bracket 4", p.SERIAL_UUID: self.serial.encode(),
                  p.FIRMWARE_UUID: b"1.0.0",
                  p.INFO_UUID: p.encode_info(p.SensorInfo(self.sensor_ids, self.range_code,
                                                          self.rate_hz, RANGES))}
        if uuid not in values:
            raise BleakError(f"{uuid} is not readable")
        return bytearray(values[uuid])

    def write(self, uuid: str, data: bytes) -> None:
        if uuid != p.CONTROL_UUID:
            raise BleakError(f"{uuid} is not writable")
        self.commands.append(data)
        op = data[0] if data else 0
        lengths = {0x01: 1, 0x02: 1, 0x03: 3, 0x04: 2}
        if op not in lengths:
            return self._reply(bytes([op | 0x80, 1]))
        if len(data) != lengths[op]:
            return self._reply(bytes([op | 0x80, 2]))
        if op in (0x01, 0x02):
            self.streaming = op == 0x01
            return self._reply(bytes([op | 0x80, 0]))
        if op == 0x03:
            (hz,) = struct.unpack_from("<H", data, 1)
            if not 1 <= hz <= 1000:
                return self._reply(b"\x83\x03")
            self.rate_hz = hz
            return self._reply(struct.pack("<BBH", 0x83, 0, hz))
        code = data[1]
        match = [r for r in RANGES if r.code == code]
        if not match:
            return self._reply(b"\x84\x03")
        self.range_code = code
        return self._reply(struct.pack("<BBBf", 0x84, 0, code, match[0].scale_ut))

    def subscribe(self, uuid: str, callback: NotifyCallback | None) -> None:
        if callback is None:
            self._subs.pop(uuid, None)
        else:
            self._subs[uuid] = callback

    def _reply(self, data: bytes) -> None:
        callback = self._subs.get(p.CONTROL_UUID)
        if callback is not None:
            asyncio.get_running_loop().call_soon(callback, bytearray(data))

    def raw_for(self, seq: int) -> FloatArray:
        """The (N, 3) µT the bracket reads at sample seq: whole counts, so exact on the wire."""
        k = np.arange(self.n)[:, None] * 11 + np.arange(3)[None, :] * 5
        counts = ((seq * 37 + k) % 4001 - 2000).astype(np.float64)
        raw: FloatArray = counts * float(np.float32(self.scale))
        return raw

    @property
    def scale(self) -> float:
        """µT per count at the current range."""
        return next(r.scale_ut for r in RANGES if r.code == self.range_code)

    async def _sample(self) -> None:
        """The sampling loop: one frame per period (on a fixed schedule, so the rate does not
        drift with the loop's latency), notified when someone listens."""
        loop = asyncio.get_running_loop()
        due = loop.time()
        while True:
            due += 1.0 / self.rate_hz
            await asyncio.sleep(max(0.0, due - loop.time()))
            raw = self.raw_for(self.seq)
            if self.legacy and p.LEGACY_DATA_UUID in self._subs:
                for i in range(self.n):
                    self._subs[p.LEGACY_DATA_UUID](bytearray(p.encode_legacy(raw[i], i)))
                self.sent.append((self.seq, raw))
            elif self.streaming and p.DATA_UUID in self._subs:
                frame = p.encode_frame(self.seq, self.ts_us, raw, self.scale, self.range_code)
                self._subs[p.DATA_UUID](bytearray(frame))
                self.sent.append((self.seq, raw))
            self.seq += 1
            self.ts_us += round(1e6 / self.rate_hz)


class FakeScanner(BaseBleakScanner):
    """Hears the advertisements of `air`'s brackets every 5 ms while scanning."""

    air: ClassVar[tuple[FakeBracket, ...]] = ()

    def __init__(self, detection_callback: AdvertisementDataCallback | None,
                 service_uuids: list[str] | None, scanning_mode: str = "active",
                 **kwargs: Any) -> None:
        super().__init__(detection_callback, service_uuids)
        self._task: asyncio.Task[None] | None = None

    async def start(self) -> None:
        self.seen_devices = {}
        self._task = asyncio.get_running_loop().create_task(self._listen())

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()

    async def _listen(self) -> None:
        while True:
            for b in self.air:
                adv = AdvertisementData(b.name, {}, {}, [b.service_uuid], None, b.rssi, ())
                if b.advertising and self.is_allowed_uuid(adv.service_uuids):
                    device = self.create_or_update_device(b.address, b.address, b.name, b, adv)
                    self.call_detection_callbacks(device, adv)
            await asyncio.sleep(0.005)


class FakeClient(BaseBleakClient):
    """A link to one of `air`'s brackets, by address."""

    air: ClassVar[tuple[FakeBracket, ...]] = ()

    def __init__(self, address_or_ble_device: BLEDevice | str, **kwargs: Any) -> None:
        super().__init__(address_or_ble_device, disconnected_callback=kwargs["disconnected_callback"],
                         timeout=kwargs["timeout"])
        self._bracket: FakeBracket | None = None

    @property
    def name(self) -> str:
        return self._link().name

    @property
    def mtu_size(self) -> int:
        return 247

    @property
    def is_connected(self) -> bool:
        return self._bracket is not None

    async def connect(self, pair: bool, **kwargs: Any) -> None:
        await asyncio.sleep(0.001)
        bracket = next((b for b in self.air if b.address == self.address), None)
        if bracket is None:
            raise BleakError(f"{self.address}: no such device")
        bracket.accept(self)
        self._bracket = bracket
        self.services = bracket.gatt()

    async def disconnect(self) -> None:
        if self._bracket is not None:
            self._bracket.release(self)
        self._bracket = None

    def lost(self) -> None:
        """The bracket dropped the link: bleak's disconnected callback, on the loop."""
        self._bracket = None
        if self._disconnected_callback is not None:
            asyncio.get_running_loop().call_soon(self._disconnected_callback)

    async def pair(self, *args: Any, **kwargs: Any) -> None:
        """Pairing is not simulated."""

    async def unpair(self) -> None:
        """Pairing is not simulated."""

    async def read_gatt_char(self, characteristic: BleakGATTCharacteristic, *,
                             use_cached: bool = False, **kwargs: Any) -> bytearray:
        return self._link().read(characteristic.uuid)

    async def read_gatt_descriptor(self, descriptor: BleakGATTDescriptor, *,
                                   use_cached: bool = False, **kwargs: Any) -> bytearray:
        raise BleakError("descriptors are not simulated")

    async def write_gatt_char(self, characteristic: BleakGATTCharacteristic, data: SizedBuffer,
                              response: bool) -> None:
        self._link().write(characteristic.uuid, bytes(data))

    async def write_gatt_descriptor(self, descriptor: BleakGATTDescriptor, data: SizedBuffer) -> None:
        raise BleakError("descriptors are not simulated")

    async def start_notify(self, characteristic: BleakGATTCharacteristic, callback: NotifyCallback,
                           **kwargs: Any) -> None:
        if "notify" not in characteristic.properties:
            raise BleakError(f"{characteristic.uuid} does not notify")
        self._link().subscribe(characteristic.uuid, callback)

    async def stop_notify(self, characteristic: BleakGATTCharacteristic) -> None:
        self._link().subscribe(characteristic.uuid, None)

    def _link(self) -> FakeBracket:
        if self._bracket is None:
            raise BleakError(f"{self.address}: not connected")
        return self._bracket


def fake_backends(*brackets: FakeBracket) -> BleakBackends:
    """Scanner and client backend classes that see exactly these brackets."""

    class Scanner(FakeScanner):
        air = brackets

    class Client(FakeClient):
        air = brackets

    return BleakBackends(Scanner, Client)
