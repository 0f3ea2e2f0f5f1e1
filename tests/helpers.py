"""Rigs and gloves shared by several test modules."""

from __future__ import annotations

from dataclasses import dataclass, replace

from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.rig import Rig
from estimator.simulate import Simulation, SimulationOptions, make_motion, simulate
from estimator.simulate.simulator import draw_glove

FOUR = ("index", "middle", "ring", "pinky")
#: a self-calibrated glove: caliper errors, off-axis magnets, remanence 4 % low
IMPERFECT = SimulationOptions(noise_ut=0.5, caliper_error_mm=3.0, magnet_offset_mm=3.0,
                              remanence_scale=0.96, seed=0)


def two_rows_of_four(rig: Rig) -> Rig:
    """The example rig with a second row of sensors 20 mm nearer the wrist."""
    sensors = []
    for s in rig.sensors:
        sensors.append(s)
        sensors.append(type(s)(s.id + "b", (s.position[0] - 0.02, *s.position[1:]), s.rotation,
                               s.range_ut))
    return replace(rig, sensors=tuple(sensors))


@dataclass(frozen=True)
class Glove:
    rig: Rig  # as measured by a caliper
    fit: FitCalibration  # from the gesture and the tendon glide
    test: Simulation


def four_finger_glove(example_rig: Rig) -> Glove:
    """Four fingers on two rows of four sensors, fitted from a gesture and a tendon glide;
    then an ordinary session, where the live filter credits some flexions to a neighbour."""
    rig = replace(two_rows_of_four(example_rig), magnets_on=FOUR)
    measured = draw_glove(rig, IMPERFECT).measured_rig
    gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), IMPERFECT).recording
    glide = simulate(rig, make_motion("glide", 50.0), IMPERFECT).recording
    fit = calibrate_fit(measured, gesture, None, glide=glide)
    test = simulate(rig, make_motion("session", 50.0, 15.0), IMPERFECT)
    return Glove(measured, fit, test)
