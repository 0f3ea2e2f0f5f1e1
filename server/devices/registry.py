"""The devices of this server at start: the simulated glove always, plus the one MAGHAND_DEVICE
names. More BLE gloves may be added while it runs (POST /api/devices, docs/ble.md)."""

from __future__ import annotations

from server.devices.base import Device
from server.devices.ble import BleGlove
from server.devices.replay import ReplayGlove
from server.devices.scan import load_backends
from server.devices.simulated import SimulatedGlove
from server.settings import Settings


def make_devices(settings: Settings) -> dict[str, Device]:
    """The start-up devices; ValueError for a bad MAGHAND_DEVICE or MAGHAND_BLE_BACKEND."""
    backends = load_backends(settings.ble_backend)  # a bad value fails at start, not at a scan
    sim = SimulatedGlove("sim", rate_hz=settings.sim_rate_hz, speed=settings.sim_speed,
                         seed=settings.sim_seed, n_sensors=settings.sim_sensors,
                         fingers=[f.strip() for f in settings.sim_fingers.split(",") if f.strip()])
    devices: dict[str, Device] = {sim.id: sim}
    spec = settings.device
    if spec.startswith("replay:"):
        replay = ReplayGlove(spec[len("replay:"):], speed=settings.replay_speed)
        devices[replay.id] = replay
    elif spec.startswith("ble:"):
        name = spec[len("ble:"):]
        ble = BleGlove(f"ble-{name}", local_name=name, backend=backends)
        devices[ble.id] = ble
    elif spec != "sim":
        raise ValueError(f"MAGHAND_DEVICE / --device: '{spec}' is not sim, replay:FILE or ble:NAME")
    return devices
