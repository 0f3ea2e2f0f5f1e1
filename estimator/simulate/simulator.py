"""The glove simulator: what each magnetometer of a rig would report for a motion.

Physics as in docs/conventions.md: b_raw = W_n · R_nᵀ · (Σ_k B_k(s_n) + B_earth,H) + h_n + noise,
quantised and clipped at the sensor's range. The input rig is the true hand; a caliper-
measured rig (with errors) is produced beside it for the estimator to use.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from estimator.calibration.iron import IronCalibration, SensorIron
from estimator.errors import InputError
from estimator.io.poses import Poses
from estimator.io.recording import Recording
from estimator.kinematics import DIP_COUPLING, full_angles, magnet_pose
from estimator.model import geometry, magnets_field
from estimator.rig import FINGERS, Finger, Rig
from estimator.simulate.motions import Motion, figure8_orientation, turning_orientation

FloatArray = NDArray[np.float64]
Orientation = Literal["still", "turning", "figure8"]


#: upper bounds of the options that have one: beyond them the glove is no longer a hand on a
#: bracket (a caliper 20 mm off, a magnet beside the finger) or no longer a magnetometer
LIMITS = {"noise_ut": 1000.0, "quantisation_ut": 1000.0, "hard_iron_ut": 10000.0,
          "earth_field_ut": 1000.0, "turning_deg": 180.0, "caliper_error_mm": 20.0,
          "sensor_error_mm": 20.0, "magnet_offset_mm": 10.0, "dip_ratio_error": 0.5,
          "magnet_tilt_deg": 45.0, "sensor_rotation_deg": 45.0}


@dataclass(frozen=True)
class SimulationOptions:
    """What a real glove adds to the ideal physics (µT, mm, degrees).

    orientation: 'still', 'turning' (±turning_deg about all axes) or 'figure8'
    (all orientations); imu: write the hand orientation as qw,qx,qy,qz columns.
    caliper_error_mm: the measured rig's bones and MCP centres are off by up to this
    (uniform), its sensor positions by up to sensor_error_mm.
    magnet_offset_mm: the magnet centre sits this far off the bone axis (random direction
    across the bone); remanence_scale: true remanence / datasheet value.
    dropout: fraction of cells left empty at random.
    Beyond the estimator's model (a harder glove): dip_ratio_error, each finger's θ_DIP/θ_PIP
    is 2/3 plus up to this (uniform; the truth's DIP column follows it); magnet_tilt_deg, each
    magnet's axis is tilted this far off the bone on its ring (random direction across it);
    sensor_rotation_deg, each bracket sensor is turned this far about a random axis while the
    measured rig keeps its nominal orientation.
    """

    noise_ut: float = 0.0
    quantisation_ut: float = 0.0
    hard_iron_ut: float = 0.0
    soft_iron: float = 0.0
    earth_field_ut: float = 0.0
    orientation: Orientation = "still"
    turning_deg: float = 35.0
    imu: bool = False
    caliper_error_mm: float = 0.0
    sensor_error_mm: float = 0.0
    magnet_offset_mm: float = 0.0
    remanence_scale: float = 1.0
    dropout: float = 0.0
    dip_ratio_error: float = 0.0
    magnet_tilt_deg: float = 0.0
    sensor_rotation_deg: float = 0.0
    model: Literal["cylinder", "dipole"] = "cylinder"
    seed: int = 0

    def validate(self, source: str = "options") -> SimulationOptions:
        """self, or InputError naming `source` and the option that is out of range (as the
        command line spells it when source is "command line")."""
        cli = source == "command line"

        def label(name: str) -> str:
            return f"--{name.replace('_', '-')}" if cli else name
        for name in ("noise_ut", "quantisation_ut", "hard_iron_ut", "soft_iron",
                     "earth_field_ut", "turning_deg", "caliper_error_mm", "sensor_error_mm",
                     "magnet_offset_mm", "dropout", "dip_ratio_error", "magnet_tilt_deg",
                     "sensor_rotation_deg"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InputError(source, f"{label(name)} must be a number ≥ 0, not {value}")
        for name, most in LIMITS.items():
            if getattr(self, name) > most:
                raise InputError(source, f"{label(name)} must be at most {most:g}, not "
                                 f"{getattr(self, name):g}")
        if not 0 < self.remanence_scale < 10:
            raise InputError(source, f"{label('remanence_scale')} must be a positive factor below 10")
        if self.soft_iron >= 0.5 or self.dropout >= 1:
            raise InputError(source, f"{label('soft_iron')} must be < 0.5 and {label('dropout')} < 1")
        if self.orientation not in ("still", "turning", "figure8"):
            raise InputError(source, f"unknown orientation '{self.orientation}'")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) \
                or not 0 <= self.seed < 2 ** 63:
            raise InputError(source, f"{label('seed')} must be a whole number ≥ 0, not {self.seed}")
        return self


@dataclass(frozen=True)
class Glove:
    """The glove's fixed imperfections, drawn from the seed alone, so that the figure-eight,
    gesture and test recordings of one seed share them: the true rig (magnet offsets and
    remanence included), the rig as measured by a caliper, the true iron, the world field."""

    true_rig: Rig
    measured_rig: Rig
    iron: IronCalibration
    earth_field_world_ut: FloatArray
    #: per finger: θ_DIP / θ_PIP, and the magnet's unit axis in the distal bone's frame
    dip_ratio: dict[str, float] = field(default_factory=dict)
    magnet_axis: dict[str, tuple[float, float, float]] = field(default_factory=dict)


@dataclass
class Simulation:
    """The recording, the true poses, the true and the measured rig, and the true iron."""

    recording: Recording
    truth: Poses
    true_rig: Rig
    measured_rig: Rig
    iron: IronCalibration
    earth_field_world_ut: FloatArray


def draw_glove(rig: Rig, options: SimulationOptions) -> Glove:
    """The imperfections of the glove with `rig` as the true hand (see SimulationOptions)."""
    opts = options.validate()
    rng = np.random.default_rng(opts.seed)
    direction = np.array([0.4, 0.1, -0.9]) + 0.2 * rng.normal(size=3)
    earth_w = opts.earth_field_ut * direction / np.linalg.norm(direction)
    iron: dict[str, SensorIron] = {}
    for sensor in rig.sensors:
        offset = rng.uniform(-opts.hard_iron_ut, opts.hard_iron_ut, 3)
        a = rng.uniform(-opts.soft_iron, opts.soft_iron, (3, 3))
        w = np.eye(3) + 0.5 * (a + a.T) * np.array([[1, .3, .3], [.3, 1, .3], [.3, .3, 1]])
        iron[sensor.id] = SensorIron(offset, np.asarray(np.linalg.inv(w), dtype=float))
    fingers = {}
    for name, finger in rig.fingers.items():
        # a fixed offset across the distal bone, in a random direction
        angle = rng.uniform(0, 2 * np.pi)
        extra = opts.magnet_offset_mm / 1000.0 * np.array([0.0, np.cos(angle), np.sin(angle)])
        offset = np.asarray(finger.magnet_offset) + extra
        fingers[name] = replace(finger, magnet_offset=(offset[0], offset[1], offset[2]))
    magnet = replace(rig.magnet, remanence=rig.magnet.remanence * opts.remanence_scale)
    measured = _measured(rig, opts, rng)
    # beyond the model, from their own stream: the gloves above stay as they were
    beyond = np.random.default_rng([opts.seed, 11])
    dip: dict[str, float] = {}
    axes: dict[str, tuple[float, float, float]] = {}
    for name in rig.fingers:
        dip[name] = DIP_COUPLING + beyond.uniform(-opts.dip_ratio_error, opts.dip_ratio_error)
        tilt, angle = np.radians(opts.magnet_tilt_deg), beyond.uniform(0, 2 * np.pi)
        axes[name] = (float(np.cos(tilt)), float(np.sin(tilt) * np.cos(angle)),
                      float(np.sin(tilt) * np.sin(angle)))
    sensors = tuple(replace(sensor, rotation=_turned(sensor.rotation_matrix,
                                                     opts.sensor_rotation_deg, beyond))
                    for sensor in rig.sensors) if opts.sensor_rotation_deg > 0 else rig.sensors
    true_rig = replace(rig, fingers=fingers, magnet=magnet, sensors=sensors)
    return Glove(true_rig, measured, IronCalibration(
        "truth", float(np.linalg.norm(earth_w)), iron, {}), earth_w, dip, axes)


def _turned(rotation: FloatArray, degrees: float, rng: np.random.Generator
            ) -> tuple[tuple[float, float, float], ...]:
    """A sensor's rotation matrix turned by `degrees` about a random axis (in the hand frame)."""
    axis = rng.normal(size=3)
    turn = Rotation.from_rotvec(np.radians(degrees) * axis / np.linalg.norm(axis)).as_matrix()
    m = turn @ rotation
    return tuple((float(r[0]), float(r[1]), float(r[2])) for r in m)


def simulate(rig: Rig, motion: Motion, options: SimulationOptions) -> Simulation:
    """Simulate a recording of `motion` with the rig as the true hand."""
    opts = options.validate()
    glove = draw_glove(rig, opts)
    # the noise differs between motions of one seed; the glove does not
    rng = np.random.default_rng([opts.seed, zlib.crc32(motion.states.tobytes()), motion.t.size])
    n_frames = motion.t.size
    worn = [f for f in FINGERS if f in rig.magnets_on] if motion.magnets else []
    field_h = np.zeros((n_frames, len(rig.sensors), 3))
    if worn:
        geom = geometry(glove.true_rig, worn)
        idx = [FINGERS.index(f) for f in worn]
        centre, axis = magnet_pose(motion.states[:, idx], geom.mcp, geom.bones, geom.polarity,
                                   geom.magnet_offset, np.array([glove.dip_ratio[f] for f in worn]),
                                   np.array([glove.magnet_axis[f] for f in worn]))
        field_h += magnets_field(geom, centre, axis, opts.model)

    rotation = _orientation(motion.t, opts)
    quats = None
    earth_w = glove.earth_field_world_ut
    field_h += rotation.inv().apply(earth_w)[:, None, :]
    if opts.imu:
        xyzw = rotation.as_quat()
        quats = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
        quats *= np.where(quats[:, :1] < 0, -1.0, 1.0)

    raw = np.empty_like(field_h)
    for n, sensor in enumerate(glove.true_rig.sensors):
        iron = glove.iron.sensors[sensor.id]
        local = field_h[:, n] @ sensor.rotation_matrix  # R_nᵀ B, row-wise
        raw[:, n] = local @ np.linalg.inv(iron.soft_iron_inv).T + iron.offset_ut
    if opts.noise_ut > 0:
        raw += rng.normal(0.0, opts.noise_ut, raw.shape)
    if opts.quantisation_ut > 0:
        raw = np.round(raw / opts.quantisation_ut) * opts.quantisation_ut
    for n, sensor in enumerate(rig.sensors):
        if sensor.range_ut is not None:
            raw[:, n] = np.clip(raw[:, n], -sensor.range_ut, sensor.range_ut)
    if opts.dropout > 0:
        raw[rng.random(raw.shape) < opts.dropout] = np.nan

    recording = Recording(motion.t.copy(), raw, rig.sensor_ids, quats, "simulation")
    fingers = list(rig.magnets_on) or list(FINGERS)
    idx = [FINGERS.index(f) for f in fingers]
    angles = full_angles(motion.states[:, idx])
    angles[..., 2] = angles[..., 1] * np.array([glove.dip_ratio.get(f, DIP_COUPLING) for f in fingers])
    truth = Poses(motion.t.copy(), fingers, np.degrees(angles))
    return Simulation(recording, truth, glove.true_rig, glove.measured_rig, glove.iron, earth_w)


def _orientation(t: FloatArray, opts: SimulationOptions) -> Rotation:
    if opts.orientation == "figure8":
        return Rotation.from_euler("xyz", figure8_orientation(t))
    if opts.orientation == "turning":
        return Rotation.from_euler("xyz", turning_orientation(t, opts.turning_deg))
    return Rotation.from_euler("xyz", np.zeros((t.size, 3)) + np.radians([0.0, 0.0, 30.0]))


def _measured(rig: Rig, opts: SimulationOptions, rng: np.random.Generator) -> Rig:
    """The rig as a caliper would measure it: uniform errors on every dimension."""
    e = opts.caliper_error_mm / 1000.0
    es = opts.sensor_error_mm / 1000.0

    def jitter(v: tuple[float, float, float], scale: float) -> tuple[float, float, float]:
        d = rng.uniform(-scale, scale, 3)
        return (v[0] + d[0], v[1] + d[1], v[2] + d[2])

    fingers = {n: Finger(n, jitter(f.mcp, e), jitter(f.bones, e)) for n, f in rig.fingers.items()}
    sensors = tuple(replace(s, position=jitter(s.position, es)) for s in rig.sensors)
    return replace(rig, fingers=fingers, sensors=sensors)


__all__ = ["Glove", "Simulation", "SimulationOptions", "draw_glove", "simulate"]
