"""Rigs and helpers shared by the benchmarks."""

from __future__ import annotations

from dataclasses import replace

from estimator.calibration.iron import IronCalibration
from estimator.calibration.iron_fit import fit_iron
from estimator.io.recording import Recording
from estimator.pipeline import usable_readings
from estimator.rig import Rig, Sensor, default_rig


def rig_with(n_sensors: int, fingers: list[str]) -> Rig:
    """The example rig with 1, 2 or 4 sensors in a row, or 8 in two rows (x = 0 and −20 mm)."""
    base = default_rig()
    sensors = list(base.sensors[:min(n_sensors, 4)])
    if n_sensors == 8:
        sensors += [Sensor(s.id + "b", (s.position[0] - 0.02, s.position[1], s.position[2]),
                           s.rotation, s.range_ut) for s in base.sensors]
    return replace(base, sensors=tuple(sensors), magnets_on=tuple(fingers))


FOUR = ["index", "middle", "ring", "pinky"]


def figure8_iron(rig: Rig, figure8: Recording) -> IronCalibration:
    """The ellipsoid iron calibration of a figure-eight, the sensors' axes aligned on the rig's
    rotations (as `maghand calibrate iron --rig` and the wizard do)."""
    iron, _ = fit_iron(figure8.raw, usable_readings(rig, figure8, figure8.sensor_ids),
                       figure8.sensor_ids, "ellipsoid", figure8.source,
                       rotations=rig.sensor_rotations)
    return iron
