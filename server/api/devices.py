"""Devices the server can use: list, BLE scan, add a BLE glove, check a device (connect, read a
while: data rate, lost frames, signal), and the simulated glove's test controls (docs/ble.md)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, status

from server.api.deps import ManagerDep, SettingsDep, UserDep
from server.devices.base import Device
from server.devices.ble import BleGlove
from server.devices.simulated import SimulatedGlove
from server.errors import Conflict, NotFound
from server.live.manager import Manager
from server.schemas import (
    BleDeviceCreate,
    CheckRead,
    DeviceCheck,
    DeviceControl,
    DeviceRead,
    DeviceScan,
    FoundDevice,
    ScanRead,
)
from server.services.access import may_control_devices

router = APIRouter(prefix="/api/devices", tags=["devices"])


def _device(manager: Manager, device_id: str) -> Device:
    device = manager.devices.get(device_id)
    if device is None:
        raise NotFound(f"no device '{device_id}'")
    return device


@router.get("", response_model=list[DeviceRead])
async def list_devices(user: UserDep, manager: ManagerDep) -> list[dict[str, Any]]:
    return [manager.devices.describe(d) for d in manager.devices]


@router.post("", response_model=DeviceRead, status_code=status.HTTP_201_CREATED)
async def add_ble_device(body: BleDeviceCreate, user: UserDep,
                         manager: ManagerDep) -> dict[str, Any]:
    """Add the BLE glove at `address` (from a scan) as device ble-<address>; it is kept until the
    server stops. `legacy`: the thesis' RFduino glove."""
    may_control_devices(user)
    glove = manager.devices.add_ble(body.address, body.name, body.legacy)  # DeviceExists: 409
    return manager.devices.describe(glove)


@router.post("/scan", response_model=ScanRead)
async def scan_ble(user: UserDep, manager: ManagerDep, settings: SettingsDep,
                   body: DeviceScan | None = None) -> ScanRead:
    """Listen for gloves advertising the MagHand or the RFduino service, strongest first;
    503 when this server has no Bluetooth."""
    may_control_devices(user)
    timeout = body.timeout_s if body is not None and body.timeout_s is not None \
        else settings.ble_scan_timeout_s
    heard = await manager.devices.scan(timeout)  # BluetoothUnavailable: 503
    return ScanRead(found=[FoundDevice(address=f.address, name=f.name, rssi_dbm=f.rssi_dbm,
                                       legacy=f.legacy, device_id=device_id)
                           for f, device_id in heard])


@router.get("/{device_id}", response_model=DeviceRead)
def get_device(device_id: str, user: UserDep, manager: ManagerDep) -> dict[str, Any]:
    device = _device(manager, device_id)
    out = manager.devices.describe(device)
    if isinstance(device, SimulatedGlove):
        out["suggested_rig"] = device.measured_rig.to_dict()  # what a caliper gives for it
        out["delivered"] = device.delivered  # frames handed to the server since connect
    return out


@router.post("/{device_id}/check", response_model=CheckRead)
async def check_device(device_id: str, user: UserDep, manager: ManagerDep,
                       body: DeviceCheck | None = None) -> CheckRead:
    """Connect the device, read frames for `seconds`, disconnect: frames per wall second,
    frames missing by sequence number, the BLE signal. 409 while a recording uses it."""
    may_control_devices(user)
    device = _device(manager, device_id)
    # Busy: 409, ConnectFailed: 503
    result = await manager.devices.check(device, (body or DeviceCheck()).seconds)
    return CheckRead(device_id=device.id, status=str(result.status), frames=result.frames,
                     rate_hz=round(result.rate_hz, 2), lost=result.lost,
                     signal_dbm=device.rssi_dbm if isinstance(device, BleGlove) else None,
                     sensor_ids=list(device.sensor_ids), message=result.message)


@router.post("/{device_id}/simulate", status_code=status.HTTP_204_NO_CONTENT)
def control_simulation(device_id: str, body: DeviceControl, user: UserDep,
                       manager: ManagerDep) -> None:
    """Simulated glove only: drop the link for a while, put steel near the bracket
    (disturbance_uT) or a phone (interference_uT: extra noise)."""
    may_control_devices(user)
    device = _device(manager, device_id)
    if not isinstance(device, SimulatedGlove):
        raise Conflict(f"device '{device_id}' is not simulated")
    if body.drop_s is not None:
        device.drop(body.drop_s)
    if body.disturbance_uT is not None:
        device.set_disturbance(body.disturbance_uT)
    if body.interference_uT is not None:
        device.set_interference(body.interference_uT)
