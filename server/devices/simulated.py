"""The simulated glove: the estimator's simulator played in real time, so that every wizard and
session works without hardware. The glove (its iron, caliper errors, magnet mounting, earth field)
is drawn once from the seed; what the hand does follows the activity the server asks for."""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from estimator.rig import FINGERS, Rig, Sensor, default_rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.simulate.steel import steel_field
from server.devices.base import Activity, DeviceStatus, RawFrame

FloatArray = NDArray[np.float64]
#: What a real glove brings (issue 3's bench): noise, quantisation, iron, caliper errors,
#: magnet mounting, remanence below the datasheet, the earth's field.
GLOVE = SimulationOptions(noise_ut=0.5, quantisation_ut=0.16, hard_iron_ut=40.0, soft_iron=0.03,
                          earth_field_ut=48.0, caliper_error_mm=3.0, sensor_error_mm=0.5,
                          magnet_offset_mm=3.0, remanence_scale=0.96)
MOTION_OF: dict[str, str] = {"still": "still", "figure8": "figure8", "gesture": "gesture",
                             "glide": "glide", "session": "therapy"}


def simulated_rig(n_sensors: int, fingers: list[str] | None = None) -> Rig:
    """The example hand with 4 sensors in a row, or 8 in two rows 20 mm apart; magnets on
    `fingers` (default all four)."""
    base = default_rig()
    sensors = list(base.sensors)
    if n_sensors == 8:
        sensors += [Sensor(s.id + "b", (s.position[0] - 0.02, s.position[1], s.position[2]),
                           s.rotation, s.range_ut) for s in base.sensors]
    on = tuple(f for f in FINGERS if f in (fingers or FINGERS))
    if not on:
        raise ValueError(f"simulated glove: no known finger in {fingers}")
    return replace(base, sensors=tuple(sensors), magnets_on=on)


@dataclass
class _Take:
    raw: FloatArray  # (F, N, 3)
    quaternions: FloatArray | None
    duration: float


class SimulatedGlove:
    """Frames at `rate_hz` of device time; `speed` > 1 runs the clock faster (tests)."""

    kind = "simulated"

    def __init__(self, device_id: str = "sim", *, rate_hz: float = 100.0, speed: float = 1.0,
                 seed: int = 0, n_sensors: int = 8,
                 fingers: list[str] | None = None) -> None:
        self.id, self.name = device_id, "Simulated glove"
        self.rate_hz, self.speed = rate_hz, speed
        self.true_rig = simulated_rig(n_sensors, fingers)
        self.options = SimulationOptions(**{**GLOVE.__dict__, "seed": seed})
        self._status = DeviceStatus.DISCONNECTED
        self._activity: Activity = "still"
        self._takes: dict[str, _Take] = {}
        self._disturbance = np.zeros((n_sensors, 3))
        self._extra_noise_ut = 0.0
        self._noise_rng = np.random.default_rng(seed + 2)
        self._lost_until = 0.0
        self.delivered = 0  # frames handed out since connect (tests compare with storage)
        self._seq = 0
        self._restart = True

    @property
    def sensor_ids(self) -> list[str]:
        return self.true_rig.sensor_ids

    @property
    def status(self) -> DeviceStatus:
        if self._status == DeviceStatus.CONNECTED and time.monotonic() < self._lost_until:
            return DeviceStatus.LOST
        return self._status

    @property
    def measured_rig(self) -> Rig:
        """The hand as a caliper measures it: what a clinician would enter for this glove."""
        return simulate(self.true_rig, make_motion("still", self.rate_hz, 0.1),
                        self.options).measured_rig

    async def connect(self) -> None:
        self._status = DeviceStatus.CONNECTED
        self.delivered = 0

    async def disconnect(self) -> None:
        self._status = DeviceStatus.DISCONNECTED

    def set_activity(self, activity: Activity) -> None:
        self._activity = activity
        self._restart = True

    def drop(self, seconds: float) -> None:
        """Lose the link for `seconds` of wall time (frames of that time never arrive)."""
        self._lost_until = time.monotonic() + seconds

    def set_disturbance(self, magnitude_ut: float) -> None:
        """A steel table or a phone near the bracket: a different extra field at every sensor."""
        self._disturbance = steel_field(self._disturbance.shape[0], magnitude_ut,
                                        self.options.seed + 1)

    def set_interference(self, noise_ut: float) -> None:
        """A phone or a motor near the bracket: extra noise (σ, µT) on every reading."""
        self._extra_noise_ut = noise_ut

    def _take(self, activity: str) -> _Take:
        if activity not in self._takes:
            orientation = "figure8" if activity == "figure8" else "still"
            duration = 30.0 if activity == "figure8" else None
            opts = SimulationOptions(**{**self.options.__dict__, "orientation": orientation})
            sim = simulate(self.true_rig, make_motion(MOTION_OF[activity], self.rate_hz, duration),
                           opts)
            rec = sim.recording
            self._takes[activity] = _Take(rec.raw, rec.quaternions,
                                          rec.n_frames / self.rate_hz)
        return self._takes[activity]

    async def frames(self) -> AsyncIterator[RawFrame]:
        dt = 1.0 / self.rate_hz
        start_wall = time.monotonic()
        emitted = 0  # frames of device time since connect
        index = 0
        take = await asyncio.to_thread(self._take, self._activity)
        while self._status != DeviceStatus.DISCONNECTED:
            if self._restart:
                take = await asyncio.to_thread(self._take, self._activity)
                index, self._restart = 0, False
            due = int((time.monotonic() - start_wall) * self.speed * self.rate_hz)
            if emitted >= due:
                await asyncio.sleep(min(0.01, max(0.001, dt / self.speed)))
                continue
            lost = self.status == DeviceStatus.LOST
            while emitted < due and not self._restart:
                frame_index = index % take.raw.shape[0]
                raw = take.raw[frame_index] + self._disturbance
                if self._extra_noise_ut > 0:
                    raw = raw + self._noise_rng.normal(0.0, self._extra_noise_ut, raw.shape)
                quat = None if take.quaternions is None else take.quaternions[frame_index]
                emitted += 1
                index += 1
                self._seq += 1
                if lost:
                    continue  # sent by the glove, never received
                self.delivered += 1
                yield RawFrame(self._seq - 1, (emitted - 1) * dt, raw, quat)
