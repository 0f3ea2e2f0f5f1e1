"""Finding gloves over BLE: which bleak backend to use (MAGHAND_BLE_BACKEND), and a scan for
every advertiser of the MagHand service or the thesis' RFduino service, with its RSSI."""

from __future__ import annotations

import asyncio
import importlib
import logging
from dataclasses import dataclass
from functools import cache

from bleak import BleakScanner
from bleak.exc import BleakError

from server.devices.ble import BleakBackends, scanner_args
from server.devices.protocol import LEGACY_SERVICE_UUID, SERVICE_UUID
from server.errors import Unavailable

#: how much longer than its own timeout a scan may take before the stack counts as hung (s)
STACK_GRACE_S = 10.0
log = logging.getLogger("maghand.devices")
NO_SERVICE = ("No Bluetooth service is running on this server (BlueZ, reached over D-Bus), so "
              "it cannot look for gloves: start Bluetooth on the server, or use the simulated "
              "glove or a replay.")
NO_ADAPTER = ("No Bluetooth adapter was found on this server: plug one in or switch Bluetooth "
              "on, then scan again.")


class BluetoothUnavailable(Unavailable):
    """This machine cannot scan: no adapter, or no Bluetooth service (BlueZ over D-Bus)."""


@dataclass(frozen=True)
class Found:
    """One glove heard advertising: its address, advertised name, signal (dBm) and protocol."""

    address: str
    name: str | None
    rssi_dbm: int | None
    legacy: bool


@cache
def load_backends(spec: str) -> BleakBackends | None:
    """MAGHAND_BLE_BACKEND: "" → the platform's own bleak backend (None); "module:callable" →
    what the callable returns, which must be a BleakBackends. Called once per value, so the
    scan and every glove share one backend (and one fake radio in tests). ValueError otherwise."""
    if not spec:
        return None
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"MAGHAND_BLE_BACKEND: '{spec}' is not module:callable")
    try:
        factory = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"MAGHAND_BLE_BACKEND: cannot load '{spec}': {exc}") from exc
    try:
        backends = factory()
    except Exception as exc:
        raise ValueError(f"MAGHAND_BLE_BACKEND: calling '{spec}' failed: {exc!r}") from exc
    if not isinstance(backends, BleakBackends):
        raise ValueError(f"MAGHAND_BLE_BACKEND: '{spec}' returned {type(backends).__name__}, "
                         "not a BleakBackends")
    return backends


def unavailable_message(exc: BaseException) -> str:
    """Why a scan could not run, in words a clinician can act on (the page shows it), not a
    Python exception: no D-Bus socket or no BlueZ on it → no Bluetooth service; bleak's "no
    adapter" → no adapter; anything else → bleak's own sentence."""
    text = str(exc)
    if isinstance(exc, (FileNotFoundError, ConnectionRefusedError)) \
            or "ServiceUnknown" in text or "org.bluez" in text:
        return NO_SERVICE
    if "adapter" in text.lower():
        return NO_ADAPTER
    return f"Bluetooth is not available on this server: {text.strip() or 'no reason given'}."


async def scan(timeout_s: float, backends: BleakBackends | None) -> list[Found]:
    """Listen for `timeout_s` s; every glove advertising either service, strongest signal first
    (unknown RSSI last). BluetoothUnavailable, with bleak's reason, when the stack is missing."""
    services = [SERVICE_UUID, LEGACY_SERVICE_UUID]
    try:
        async with asyncio.timeout(timeout_s + STACK_GRACE_S):
            heard = await BleakScanner.discover(timeout_s, return_adv=True,
                                                **scanner_args(services, backends))
    except TimeoutError:
        raise BluetoothUnavailable("Bluetooth is not available on this server: the Bluetooth "
                                   f"stack did not answer within {timeout_s + STACK_GRACE_S} s"
                                   ) from None
    except (BleakError, OSError) as exc:
        log.warning("BLE scan failed: %r", exc)  # the technical reason, for the server's log
        raise BluetoothUnavailable(unavailable_message(exc)) from exc
    found = []
    for device, adv in heard.values():
        uuids = {u.lower() for u in adv.service_uuids}
        v1, legacy = SERVICE_UUID in uuids, LEGACY_SERVICE_UUID in uuids
        if v1 or legacy:  # a backend may ignore the filter
            found.append(Found(device.address, adv.local_name or device.name,
                               int(adv.rssi), legacy and not v1))
    return sorted(found, key=lambda f: (f.rssi_dbm is None, -(f.rssi_dbm or 0)))
