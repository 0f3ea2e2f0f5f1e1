"""Everything running in the server process: the devices, the live recordings, the jobs; BLE
scans, gloves added while running (kept for the life of the process, not stored) and device
checks, which claim a device as a recording does."""

from __future__ import annotations

import asyncio
import logging
from typing import Any

from sqlalchemy import select, update

from server.devices.base import Activity, Device
from server.devices.ble import BleGlove
from server.devices.scan import Found, load_backends, scan
from server.errors import Conflict
from server.jobs.estimate import Jobs
from server.live.fanout import Hub
from server.live.lsl import device_rate, start_outlet
from server.live.rate import CheckResult, RateMeter, check_device
from server.live.session import Estimator, LiveRecording
from server.settings import Settings
from server.states import LIVE_STATES, EstimateKind, EstimateState, RecordingState
from server.storage import models
from server.storage.db import Database

log = logging.getLogger("maghand.live")


class Busy(Conflict):
    """The device is used by another recording, or being checked; the message says which."""


class DeviceExists(Conflict):
    """A device with that id is registered already."""


def ble_device_id(address: str) -> str:
    """The id of the glove at a BLE address: ble- and the address, lower case, without ':'."""
    return "ble-" + address.lower().replace(":", "")


class Manager:
    def __init__(self, settings: Settings, db: Database, devices: dict[str, Device]) -> None:
        self.settings, self.db, self.devices = settings, db, devices
        self.hub = Hub()
        self.jobs = Jobs(db)
        self.running: dict[str, LiveRecording] = {}
        self._by_device: dict[str, str] = {}
        self.ble_backends = load_backends(settings.ble_backend)
        self._scan_lock = asyncio.Lock()  # one scan at a time; a second one waits
        self._heard: dict[str, Found] = {}  # the last scan's gloves by lower-case address
        self._checking: dict[str, RateMeter] = {}  # devices being checked now
        self._checked_rate: dict[str, float] = {}  # the last check's rate per device

    def recover(self) -> int:
        """Recordings a killed server left running are interrupted; pending estimates resume."""
        with self.db.session() as s:
            result = s.execute(update(models.Recording)
                               .where(models.Recording.state.in_(LIVE_STATES))
                               .values(state=RecordingState.INTERRUPTED,
                                       message="the server stopped while recording"))
            s.execute(update(models.Recording).where(models.Recording.state == RecordingState.FITTING)
                      .values(state=RecordingState.REJECTED, message="the server stopped during the fit: "
                              "record the gesture again"))
            s.execute(update(models.Estimate)
                      .where(models.Estimate.kind == EstimateKind.LIVE,
                             models.Estimate.state == EstimateState.RUNNING)
                      .values(state=EstimateState.DONE, message="interrupted with the recording"))
            count = int(getattr(result, "rowcount", 0) or 0)
        self.jobs.resume()
        return count

    def device_busy(self, device_id: str) -> str | None:
        """Why the device cannot start a recording now (a recording or a check has it)."""
        if device_id in self._by_device or device_id in self._checking:
            return self._busy_message(device_id)
        return None

    async def start(self, recording_id: str, device: Device, activity: Activity,
                    estimator: Estimator | None, estimate_id: str | None,
                    keep_frames: bool) -> LiveRecording:
        """Claim the device (Busy if taken), tell it what the wearer does, start recording."""
        busy = self.device_busy(device.id)
        if busy:
            raise Busy(busy)
        live = LiveRecording(self.db, recording_id, device, self.hub, estimator=estimator,
                             estimate_id=estimate_id,
                             flush_interval_s=self.settings.flush_interval_s,
                             max_lag=self.settings.max_live_lag_frames, keep_frames=keep_frames,
                             on_end=self._ended)
        self._by_device[device.id] = recording_id
        self.running[recording_id] = live
        device.set_activity(activity)
        try:
            await live.start()
        except Exception:
            self._release(live)
            raise
        if self.settings.lsl and estimator is not None:  # MAGHAND_LSL: poses as an LSL stream too
            start_outlet(self.hub, recording_id, list(estimator.fingers), device_rate(device))
        return live

    def _release(self, live: LiveRecording) -> None:
        self.running.pop(live.id, None)
        if self._by_device.get(live.device.id) == live.id:
            del self._by_device[live.device.id]

    async def _ended(self, live: LiveRecording) -> None:
        self._release(live)
        if live.estimate_id is not None and self.settings.final_estimate and live.received:
            await asyncio.to_thread(self.queue_final, live.id)

    def queue_final(self, recording_id: str) -> str | None:
        """The offline estimate of a stopped session, with the session's own calibration."""
        with self.db.session() as s:
            rec = s.get(models.Recording, recording_id)
            if rec is None or rec.kind != "session":
                return None
            live = s.scalars(select(models.Estimate).where(
                models.Estimate.recording_id == recording_id,
                models.Estimate.kind == EstimateKind.LIVE)).first()
            est = models.Estimate(recording_id=recording_id, kind=EstimateKind.FINAL,
                                  state=EstimateState.QUEUED,
                                  model=live.model if live else "cylinder",
                                  profile_id=rec.profile_id, iron_id=rec.iron_id,
                                  fit_id=rec.fit_id, fingers=live.fingers if live else [])
            s.add(est)
            s.flush()
            estimate_id = est.id
        self.jobs.submit(estimate_id)
        return estimate_id

    async def shutdown(self) -> None:
        """Stopping the server stops every recording (everything received is written)."""
        await asyncio.gather(*(live.stop(RecordingState.STOPPED, "the server was shut down")
                               for live in list(self.running.values())),
                             return_exceptions=True)
        await asyncio.to_thread(self.jobs.shutdown)
        for device in self.devices.values():
            try:
                await device.disconnect()
            except Exception:
                log.exception("disconnecting %s", device.id)

    def _busy_message(self, device_id: str) -> str:
        rec = self._by_device.get(device_id)
        if rec is not None:
            return f"device '{device_id}' is in use by recording '{rec}'"
        return f"device '{device_id}' is being checked"

    # -- BLE gloves: scan, add, check -----------------------------------------------------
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
        for device in self.devices.values():
            if isinstance(device, BleGlove) and device.seen_address is not None \
                    and device.seen_address.lower() == address.lower():
                return device
        return None

    def add_ble(self, address: str, name: str | None, legacy: bool) -> BleGlove:
        """Register the glove at `address` (a scan's name and RSSI for it are kept);
        DeviceExists when its id is taken."""
        device_id = ble_device_id(address)
        if device_id in self.devices:
            raise DeviceExists(f"device '{device_id}' exists already "
                               f"({self.devices[device_id].name})")
        heard = self._heard.get(address.lower())
        glove = BleGlove(device_id, name or (heard.name if heard else None), address=address,
                         legacy=legacy, backend=self.ble_backends)
        glove.rssi_dbm = heard.rssi_dbm if heard else None
        self.devices[device_id] = glove
        return glove

    async def check(self, device: Device, seconds: float) -> CheckResult:
        """Claim the device (Busy if a recording or another check has it), connect, read for
        `seconds`, disconnect, release; ConnectFailed when it does not connect."""
        busy = self.device_busy(device.id)
        if busy:
            raise Busy(busy)
        meter = RateMeter()
        self._checking[device.id] = meter
        try:
            result = await check_device(device, seconds, meter)
        finally:
            del self._checking[device.id]
        self._checked_rate[device.id] = result.rate_hz
        return result

    def _rate(self, device_id: str) -> float | None:
        """Frames per second lately: the running recording's, a running check's, else the last
        check's, else None."""
        live = self.running.get(self._by_device.get(device_id, ""))
        meter = live.rate if live is not None else self._checking.get(device_id)
        rate = meter.rate_hz() if meter is not None else self._checked_rate.get(device_id)
        return None if rate is None else round(rate, 2)

    def describe_device(self, device: Device) -> dict[str, Any]:
        """What the device page shows; signal_dbm (BLE): the latest advertisement's RSSI."""
        ble = device if isinstance(device, BleGlove) else None
        return {"id": device.id, "kind": device.kind, "name": device.name,
                "status": str(device.status), "sensor_ids": list(device.sensor_ids),
                "in_use_by": self._by_device.get(device.id), "rate_hz": self._rate(device.id),
                "signal_dbm": None if ble is None else ble.rssi_dbm,
                "address": None if ble is None else ble.seen_address}
