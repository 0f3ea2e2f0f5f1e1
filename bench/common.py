"""Rigs and helpers shared by the benchmarks."""

from __future__ import annotations

from dataclasses import replace

from estimator.rig import Rig, Sensor, default_rig


def rig_with(n_sensors: int, fingers: list[str]) -> Rig:
    """The example rig with 1, 2 or 4 sensors in a row, or 8 in two rows (x = 0 and −20 mm)."""
    base = default_rig()
    sensors = list(base.sensors[:min(n_sensors, 4)])
    if n_sensors == 8:
        sensors += [Sensor(s.id + "b", (s.position[0] - 0.02, s.position[1], s.position[2]),
                           s.rotation, s.range_ut) for s in base.sensors]
    return replace(base, sensors=tuple(sensors), magnets_on=tuple(fingers))


def toward_wrist(rig: Rig, mm: float) -> Rig:
    """The rig with every sensor moved mm along −x, toward the wrist (away from the knuckles)."""
    return replace(rig, sensors=tuple(
        replace(s, position=(s.position[0] - mm / 1000.0, s.position[1], s.position[2]))
        for s in rig.sensors))


FOUR = ["index", "middle", "ring", "pinky"]

