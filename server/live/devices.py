"""The devices of this server process: the start-up ones and BLE gloves added while running
(kept for the life of the process, not stored), which recording or check has each one, BLE
scans, device checks, and what the device page shows of each."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Iterator
from typing import Any

from server.devices.base import Device
from server.devices.ble import BleGlove
from server.devices.scan import Found, load_backends, scan
from server.errors import Conflict
from server.live.rate import CheckResult, RateMeter, check_device

log = logging.getLogger("maghand.live")


class Busy(Conflict):
    """The device is used by another recording, or being checked; the message says which."""


class DeviceExists(Conflict):
    """A device with that id is registered already."""


def ble_device_id(address: str) -> str:
    """The id of the glove at a BLE address: ble- and the address, lower case, without ':'."""
    return "ble-" + address.lower().replace(":", "")


class DeviceRegistry:
    """A device is claimed by one recording or one check at a time."""

    def __init__(self, devices: dict[str, Device], ble_backend: str | None) -> None:
        self._devices = devices
        self.ble_backends = load_backends(ble_backend)
        self._by_device: dict[str, str] = {}  # device id → the recording that has it
        self._meters: dict[str, RateMeter] = {}  # device id → its claimer's frame rate meter
        self._checking: set[str] = set()  # devices being checked now
        self._checked_rate: dict[str, float] = {}  # the last check's rate per device
        self._scan_lock = asyncio.Lock()  # one scan at a time; a second one waits
        self._heard: dict[str, Found] = {}  # the last scan's gloves by lower-case address

    # -- the devices ----------------------------------------------------------------------
    def get(self, device_id: str) -> Device | None:
        return self._devices.get(device_id)

    def __iter__(self) -> Iterator[Device]:
        return iter(list(self._devices.values()))

    # -- claims -----------------------------------------------------------------------------
    def busy(self, device_id: str) -> str | None:
        """Why the device cannot start a recording now (a recording or a check has it)."""
        rec = self._by_device.get(device_id)
        if rec is not None:
            return f"device '{device_id}' is in use by recording '{rec}'"
        if device_id in self._checking:
            return f"device '{device_id}' is being checked"
        return None

    def claim(self, device_id: str, recording_id: str, meter: RateMeter) -> None:
        """The recording has the device from now on (Busy if something else has it)."""
        busy = self.busy(device_id)
        if busy:
            raise Busy(busy)
        self._by_device[device_id] = recording_id
        self._meters[device_id] = meter

    def release(self, device_id: str, recording_id: str) -> None:
        if self._by_device.get(device_id) == recording_id:
            del self._by_device[device_id]
            self._meters.pop(device_id, None)

    # -- BLE gloves: scan, add ----------------------------------------------------------
    async def scan(self, timeout_s: float) -> list[tuple[Found, str | None]]:
        """The gloves heard advertising, each with the id of its registered device (or None);
        registered gloves heard take the new RSSI. BluetoothUnavailable without a radio."""
        async with self._scan_lock:
            found = await scan(timeout_s, self.ble_backends)
        self._heard = {f.address.lower(): f for f in found}
        out = []
        for f in found:
            glove = self._ble_at(f.address)
            if glove is not None:
                glove.rssi_dbm, glove.seen_address = f.rssi_dbm, f.address
            out.append((f, None if glove is None else glove.id))
        return out

    def _ble_at(self, address: str) -> BleGlove | None:
        for device in self._devices.values():
            if isinstance(device, BleGlove) and device.seen_address is not None \
                    and device.seen_address.lower() == address.lower():
                return device
        return None

    def add_ble(self, address: str, name: str | None, legacy: bool) -> BleGlove:
        """Register the glove at `address` (a scan's name and RSSI for it are kept);
        DeviceExists when its id is taken."""
        device_id = ble_device_id(address)
        if device_id in self._devices:
            raise DeviceExists(f"device '{device_id}' exists already "
                               f"({self._devices[device_id].name})")
        heard = self._heard.get(address.lower())
        glove = BleGlove(device_id, name or (heard.name if heard else None), address=address,
                         legacy=legacy, backend=self.ble_backends)
        glove.rssi_dbm = heard.rssi_dbm if heard else None
        self._devices[device_id] = glove
        return glove

    # -- checks and the device page -------------------------------------------------------
    async def check(self, device: Device, seconds: float) -> CheckResult:
        """Claim the device (Busy if a recording or another check has it), connect, read for
        `seconds`, disconnect, release; ConnectFailed when it does not connect."""
        busy = self.busy(device.id)
        if busy:
            raise Busy(busy)
        meter = RateMeter()
        self._checking.add(device.id)
        self._meters[device.id] = meter
        try:
            result = await check_device(device, seconds, meter)
        finally:
            self._checking.discard(device.id)
            self._meters.pop(device.id, None)
        self._checked_rate[device.id] = result.rate_hz
        return result

    def _rate(self, device_id: str) -> float | None:
        """Frames per second lately: the running recording's or check's, else the last
        check's, else None."""
        meter = self._meters.get(device_id)
        rate = meter.rate_hz() if meter is not None else self._checked_rate.get(device_id)
        return None if rate is None else round(rate, 2)

    def describe(self, device: Device) -> dict[str, Any]:
        """What the device page shows; signal_dbm (BLE): the latest advertisement's RSSI."""
        ble = device if isinstance(device, BleGlove) else None
        return {"id": device.id, "kind": device.kind, "name": device.name,
                "status": str(device.status), "sensor_ids": list(device.sensor_ids),
                "in_use_by": self._by_device.get(device.id), "rate_hz": self._rate(device.id),
                "signal_dbm": None if ble is None else ble.rssi_dbm,
                "address": None if ble is None else ble.seen_address}

    async def disconnect_all(self) -> None:
        """At shutdown: every device is disconnected (a failure is logged, the rest go on)."""
        for device in list(self._devices.values()):
            try:
                await device.disconnect()
            except Exception:
                log.exception("disconnecting %s", device.id)
