"""A BLE bracket as a `Device`, through bleak: scan, connect, read the device info, START,
decode notifications into frames; on an unsolicited drop the status becomes LOST and the glove
reconnects with exponential backoff, resuming the same frame stream (docs/protocol.md).
`legacy=True` talks to the thesis' RFduino glove instead."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator
from dataclasses import dataclass

from bleak import BleakClient, BleakScanner
from bleak.backends.characteristic import BleakGATTCharacteristic
from bleak.backends.client import BaseBleakClient
from bleak.backends.device import BLEDevice
from bleak.backends.scanner import AdvertisementData, BaseBleakScanner

from server.devices.base import Activity, DeviceStatus, RawFrame
from server.devices.protocol import (
    CONTROL_UUID,
    DATA_UUID,
    FIRMWARE_UUID,
    INFO_UUID,
    LEGACY_DATA_UUID,
    LEGACY_SERVICE_UUID,
    MODEL_UUID,
    SERIAL_UUID,
    SERVICE_UUID,
    Command,
    DecoderStats,
    FrameDecoder,
    LegacyDecoder,
    ProtocolError,
    Reply,
    SensorInfo,
    Status,
    decode_info,
    decode_reply,
    encode_command,
)

log = logging.getLogger(__name__)


class BleGloveError(RuntimeError):
    """The glove could not be found, connected or commanded."""


@dataclass(frozen=True)
class BleakBackends:
    """bleak backend classes to use instead of the platform's (a custom or fake stack)."""

    scanner: type[BaseBleakScanner]
    client: type[BaseBleakClient]


def scanner_args(service_uuids: list[str] | None,
                 backend: BleakBackends | None) -> BleakScanner.ExtraArgs:
    """bleak's scanner keyword arguments: a service filter, and the backend unless the
    platform's own."""
    kwargs: BleakScanner.ExtraArgs = {}
    if service_uuids:
        kwargs["service_uuids"] = service_uuids
    if backend is not None:
        kwargs["backend"] = backend.scanner
    return kwargs


class BleGlove:
    """A bracket reached over BLE. Found by its `address` (MAC, or the UUID macOS reports),
    advertised `local_name` and/or `service_uuid` (default: the MagHand service, or the RFduino
    service when `legacy`). Reconnects after a drop waiting backoff_base · 2^k s (k = failed
    attempts so far), at most backoff_max s. `rssi_dbm` is the signal of the latest
    advertisement seen of it (at connect, or set by a scan), `seen_address` where it was."""

    kind = "ble"

    def __init__(self, id: str, name: str | None = None, *, address: str | None = None,
                 local_name: str | None = None,
                 service_uuid: str | None = None, legacy: bool = False, legacy_sensors: int = 4,
                 scan_timeout: float = 10.0, reply_timeout: float = 2.0, backoff_base: float = 0.5,
                 backoff_max: float = 30.0, queue_size: int = 4096,
                 backend: BleakBackends | None = None) -> None:
        if not (0 < backoff_base <= backoff_max):
            raise ValueError(f"backoff: need 0 < backoff_base <= backoff_max, got {backoff_base}, "
                             f"{backoff_max}")
        if scan_timeout <= 0 or reply_timeout <= 0 or queue_size < 1:
            raise ValueError("scan_timeout, reply_timeout and queue_size must be positive")
        self.id = id
        self.name = name or local_name or id
        self.address = address
        self.local_name = local_name
        self.rssi_dbm: int | None = None
        self.seen_address: str | None = address
        self.service_uuid = (service_uuid or (None if local_name else
                                              LEGACY_SERVICE_UUID if legacy else SERVICE_UUID))
        self.legacy = legacy
        self.legacy_sensors = legacy_sensors
        self.scan_timeout, self.reply_timeout = scan_timeout, reply_timeout
        self.backoff_base, self.backoff_max = backoff_base, backoff_max
        self.backend = backend
        self.model: str | None = None
        self.serial: str | None = None
        self.firmware: str | None = None
        self.info: SensorInfo | None = None
        self.reconnects = 0  # successful reconnections since connect()
        self.overflow = 0  # frames dropped because nobody consumed them
        self._sensor_ids: list[str] = []
        self._status = DeviceStatus.DISCONNECTED
        self._client: BleakClient | None = None
        self._closing = False
        self._reconnect_task: asyncio.Task[None] | None = None
        self._pending: dict[Command, asyncio.Future[Reply]] = {}
        self._queue: asyncio.Queue[RawFrame | None] = asyncio.Queue(queue_size)
        self._decoder = FrameDecoder()
        self._legacy_decoder = LegacyDecoder(legacy_sensors)
        self._t0 = 0.0

    @property
    def sensor_ids(self) -> list[str]:
        return list(self._sensor_ids)

    @property
    def status(self) -> DeviceStatus:
        return self._status

    @property
    def stats(self) -> DecoderStats:
        """The decoder's counters (dropped, lost, duplicate packets) for this connection."""
        return (self._legacy_decoder if self.legacy else self._decoder).stats

    def set_activity(self, activity: Activity) -> None:
        """Real gloves ignore the activity."""

    async def connect(self) -> None:
        """Find the glove, connect and start streaming; raises BleGloveError (status back to
        DISCONNECTED) when that fails. Does nothing when already connected or reconnecting."""
        if self._status is not DeviceStatus.DISCONNECTED:
            return
        self._closing = False
        self._status = DeviceStatus.CONNECTING
        self._queue = asyncio.Queue(self._queue.maxsize)
        self._decoder = FrameDecoder()
        self._legacy_decoder = LegacyDecoder(self.legacy_sensors)
        self._t0 = asyncio.get_running_loop().time()
        self.reconnects = 0
        try:
            await self._open()
        except BleGloveError:
            self._status = DeviceStatus.DISCONNECTED
            raise
        except Exception as exc:
            self._status = DeviceStatus.DISCONNECTED
            raise BleGloveError(f"{self.id}: connecting failed: {exc!r}") from exc
        self._status = DeviceStatus.CONNECTED

    async def disconnect(self) -> None:
        """Stop the stream (STOP, then drop the link) and end `frames()`."""
        self._closing = True
        task, self._reconnect_task = self._reconnect_task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        client, self._client = self._client, None
        if client is not None and client.is_connected:
            if not self.legacy:
                with contextlib.suppress(Exception):
                    await self._command(client, Command.STOP)
            with contextlib.suppress(Exception):
                await client.disconnect()
        self._status = DeviceStatus.DISCONNECTED
        self._put(None)

    async def frames(self) -> AsyncIterator[RawFrame]:
        """Frames in order while connected; waits through a drop; ends after disconnect()."""
        queue = self._queue
        while (frame := await queue.get()) is not None:
            yield frame

    async def set_rate(self, rate_hz: int) -> int:
        """Ask for a data rate (Hz); returns the rate the glove now uses."""
        return await self._setting(Command.SET_RATE, rate_hz)

    async def set_range(self, code: int) -> int:
        """Ask for a full-scale range by its code (see `info.ranges`); returns the code in use."""
        return await self._setting(Command.SET_RANGE, code)

    async def _setting(self, command: Command, value: int) -> int:
        if self.legacy or self._client is None or self._status is not DeviceStatus.CONNECTED:
            raise BleGloveError(f"{self.id}: {command.name} needs a connected v1 glove")
        reply = await self._command(self._client, command, value)
        assert reply.value is not None  # an OK reply to a setting carries the value in use
        return reply.value

    async def _open(self) -> None:
        """Scan, connect, read the info, subscribe and START; the link is left closed on error."""
        kwargs = scanner_args(None if self.service_uuid is None else [self.service_uuid],
                              self.backend)
        device = await BleakScanner.find_device_by_filter(self._matches, self.scan_timeout, **kwargs)
        if device is None:
            raise BleGloveError(f"{self.id}: no glove at address={self.address!r} advertising "
                                f"name={self.local_name!r} service={self.service_uuid!r} found "
                                f"within {self.scan_timeout} s")
        client = BleakClient(device, self._on_disconnected, timeout=self.scan_timeout,
                             backend=None if self.backend is None else self.backend.client)
        self._client = client
        try:
            await client.connect()
            if self.legacy:
                self._sensor_ids = [f"s{i}" for i in range(self.legacy_sensors)]
                await client.start_notify(LEGACY_DATA_UUID, self._on_legacy)
            else:
                await self._read_info(client)
                await client.start_notify(CONTROL_UUID, self._on_control)
                await client.start_notify(DATA_UUID, self._on_data)
                await self._command(client, Command.START)
            if not client.is_connected:
                raise BleGloveError(f"{self.id}: the link dropped while starting")
        except BaseException:
            with contextlib.suppress(Exception):
                await client.disconnect()
            raise

    async def _read_info(self, client: BleakClient) -> None:
        """Device Information strings and the sensor info (ids fall back to s0..s{N-1})."""
        for attr, uuid in (("model", MODEL_UUID), ("serial", SERIAL_UUID),
                           ("firmware", FIRMWARE_UUID)):
            if client.services.get_characteristic(uuid) is not None:
                value = await client.read_gatt_char(uuid)
                setattr(self, attr, bytes(value).decode("utf-8", errors="replace"))
        if client.services.get_characteristic(INFO_UUID) is None:
            self.info = None  # ids from the first frame's sensor count
            self._decoder.expected_sensors = None
            return
        try:
            self.info = decode_info(await client.read_gatt_char(INFO_UUID))
        except ProtocolError as exc:
            raise BleGloveError(f"{self.id}: {exc}") from exc
        self._sensor_ids = list(self.info.sensor_ids)
        self._decoder.expected_sensors = len(self._sensor_ids)

    async def _command(self, client: BleakClient, command: Command, value: int | None = None) -> Reply:
        """Write a control command and wait for its reply; BleGloveError unless it is OK."""
        future: asyncio.Future[Reply] = asyncio.get_running_loop().create_future()
        self._pending[command] = future
        try:
            await client.write_gatt_char(CONTROL_UUID, encode_command(command, value), response=True)
            reply = await asyncio.wait_for(future, self.reply_timeout)
        except TimeoutError:
            raise BleGloveError(f"{self.id}: no reply to {command.name} within "
                                f"{self.reply_timeout} s") from None
        finally:
            self._pending.pop(command, None)
        if reply.status is not Status.OK:
            raise BleGloveError(f"{self.id}: {command.name} refused: {reply.status.name}")
        return reply

    def _matches(self, device: BLEDevice, adv: AdvertisementData) -> bool:
        """Whether an advertisement is this glove's: the address (any case), the name and/or
        the service UUID match. A match records the advertisement's RSSI and address."""
        if self.address is not None and device.address.lower() != self.address.lower():
            return False
        if self.local_name is not None and self.local_name not in (adv.local_name, device.name):
            return False
        if self.service_uuid is not None and self.service_uuid.lower() not in (
                u.lower() for u in adv.service_uuids):
            return False
        self.rssi_dbm, self.seen_address = adv.rssi, device.address
        return True

    def _put(self, item: RawFrame | None) -> None:
        """Queue an item, dropping the oldest frame when the consumer lags far behind."""
        if self._queue.full():
            self._queue.get_nowait()
            self.overflow += 1
        self._queue.put_nowait(item)

    def _on_data(self, _char: BleakGATTCharacteristic, data: bytearray) -> None:
        frame = self._decoder.feed(data)
        if frame is not None:
            if not self._sensor_ids:
                self._sensor_ids = [f"s{i}" for i in range(frame.raw.shape[0])]
            self._put(frame)

    def _on_legacy(self, _char: BleakGATTCharacteristic, data: bytearray) -> None:
        frame = self._legacy_decoder.feed(data, asyncio.get_running_loop().time() - self._t0)
        if frame is not None:
            self._put(frame)

    def _on_control(self, _char: BleakGATTCharacteristic, data: bytearray) -> None:
        try:
            reply = decode_reply(data)
        except ProtocolError as exc:
            log.warning("%s: %s", self.id, exc)
            return
        future = self._pending.get(reply.command)
        if future is not None and not future.done():
            future.set_result(reply)

    def _on_disconnected(self, client: BleakClient) -> None:
        """bleak's disconnected_callback: an unsolicited drop of the current link → LOST."""
        if self._closing or client is not self._client or self._status is not DeviceStatus.CONNECTED:
            return
        log.warning("%s: link lost, reconnecting", self.id)
        self._status = DeviceStatus.LOST
        self._reconnect_task = asyncio.get_running_loop().create_task(self._reconnect())

    async def _reconnect(self) -> None:
        """Retry _open with exponential backoff until it succeeds or disconnect() is called."""
        attempt = 0
        while not self._closing:
            await asyncio.sleep(min(self.backoff_max, self.backoff_base * 2 ** attempt))
            try:
                await self._open()
            except Exception as exc:
                attempt += 1
                log.info("%s: reconnect attempt %d failed: %r", self.id, attempt, exc)
                continue
            self.reconnects += 1
            self._status = DeviceStatus.CONNECTED
            self._reconnect_task = None
            return
