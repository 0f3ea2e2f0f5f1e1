"""Rigs shared by several test modules."""

from __future__ import annotations

from dataclasses import replace

from estimator.rig import Rig


def two_rows_of_four(rig: Rig) -> Rig:
    """The example rig with a second row of sensors 20 mm nearer the wrist."""
    sensors = []
    for s in rig.sensors:
        sensors.append(s)
        sensors.append(type(s)(s.id + "b", (s.position[0] - 0.02, *s.position[1:]), s.rotation,
                               s.range_ut))
    return replace(rig, sensors=tuple(sensors))
