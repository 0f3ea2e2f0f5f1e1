"""Iron calibration from a figure-eight recording (magnets off): three methods.

Every reading of a sensor turned through many orientations in a uniform field lies on an
ellipsoid around its hard-iron offset; calibration maps it back onto a sphere. The methods:

- 'naive' (thesis Eq. 4.4–4.5): offsets from per-axis min/max, per-axis scale to a common radius;
- 'freescale' (Freescale AN4246): linear least squares for the offset and the field magnitude,
  no soft iron;
- 'ellipsoid': a general quadric fit (offset + symmetric soft-iron matrix), refined by
  geometric least squares (the algebraic quadric fit alone is biased by several per cent when the
  offset is comparable to the field, which matters for magnet fields ten times the earth's).

All sensors are equalised to one common field magnitude (the mean of their own fits); the overall
gain common to all sensors is left to the fitting gesture (docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from estimator.calibration.align import align_axes
from estimator.calibration.iron import IronCalibration, SensorIron
from estimator.errors import InputError
from estimator.frontend import usable_readings
from estimator.io.recording import Recording
from estimator.rig import Rig

FloatArray = NDArray[np.float64]
IronMethod = Literal["naive", "freescale", "ellipsoid"]
IRON_METHODS: tuple[IronMethod, ...] = ("naive", "freescale", "ellipsoid")

#: Below this share of the sphere of field directions a recording is rejected.
MIN_COVERAGE = 0.35
#: A sensor with fewer complete readings is taken as dead and left out.
MIN_READINGS = 20
#: a reading this many times farther from the centre than the median is a glitch
GLITCH_RATIO = 3.0
DIRECTION_CELLS = 100  # near-equal-area cells (Fibonacci points) for the coverage measure


@dataclass(frozen=True)
class IronFitReport:
    """coverage: per sensor, the share of directions visited (0–1); spread: per sensor, the
    relative standard deviation of calibrated magnitudes (quality; 0 = a perfect sphere)."""

    coverage: dict[str, float]
    spread: dict[str, float]
    missing: list[str]
    #: per sensor, the frames (indices) whose reading lay far off its sphere and was left out
    dropped: dict[str, list[int]] = field(default_factory=dict)
    #: per sensor, the turn of its axes found against the others (degrees; estimator.calibration
    #: .align), where the rig's rotations were given; applied from MIN_TURN_DEG
    turned: dict[str, float] = field(default_factory=dict)

    @property
    def min_coverage(self) -> float:
        return min(self.coverage.values())

    @property
    def max_spread(self) -> float:
        return max(self.spread.values())


def _fibonacci_sphere(n: int) -> FloatArray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


_CENTRES = _fibonacci_sphere(DIRECTION_CELLS)


def visited_cells(vectors: FloatArray) -> FloatArray:
    """Unit centres (C, 3) of the direction cells that vectors (M, 3) visited (C ≤ 100)."""
    norm = np.linalg.norm(vectors, axis=-1)
    v = vectors[norm > 0] / norm[norm > 0, None]
    if v.shape[0] == 0:
        return np.zeros((0, 3))
    cells: FloatArray = _CENTRES[np.unique(np.argmax(v @ _CENTRES.T, axis=1))]
    return cells


def coverage(vectors: FloatArray) -> float:
    """Share of the sphere of directions visited by vectors (M, 3), from 0 to 1."""
    return float(visited_cells(vectors).shape[0] / DIRECTION_CELLS)


def _fit_naive(b: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    lo, hi = b.min(axis=0), b.max(axis=0)
    offset = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    radius = float(np.mean(half))
    return offset, np.diag(radius / half), radius


def _fit_freescale(b: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    # |b|² = 2 bᵀ h + (B² − |h|²): linear in (h, B² − |h|²)
    design = np.column_stack([2.0 * b, np.ones(b.shape[0])])
    sol, *_ = np.linalg.lstsq(design, np.sum(b * b, axis=1), rcond=None)
    offset = sol[:3]
    radius = float(np.sqrt(max(sol[3] + offset @ offset, 1e-12)))
    return offset, np.eye(3), radius


def _fit_ellipsoid(b: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    # (b − h)ᵀ A (b − h) = 1 written as a quadric with 9 free coefficients (constant fixed to 1)
    x, y, z = b.T
    design = np.column_stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z,
                              2 * x, 2 * y, 2 * z])
    coef, *_ = np.linalg.lstsq(design, np.ones(b.shape[0]), rcond=None)
    q = np.array([[coef[0], coef[3], coef[4]], [coef[3], coef[1], coef[5]],
                  [coef[4], coef[5], coef[2]]])
    offset = -np.linalg.solve(q, coef[6:9])
    scale = 1.0 + offset @ q @ offset
    a = q / scale
    w, v = np.linalg.eigh(a)
    if np.any(w <= 0):
        raise ValueError("the readings do not lie on an ellipsoid")
    root = (v * np.sqrt(w)) @ v.T  # A^½: maps the ellipsoid onto the unit sphere
    offset, root = _refine_ellipsoid(b, offset, root)
    radius = float(abs(np.linalg.det(root)) ** (-1.0 / 3.0))  # sphere of equal volume
    return offset, radius * root, radius


_UPPER = np.triu_indices(3)


def _refine_ellipsoid(b: FloatArray, offset: FloatArray,
                      root: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Offset and symmetric M minimising Σ (|M (b − h)| − 1)², from the algebraic fit."""
    def unpack(p: FloatArray) -> tuple[FloatArray, FloatArray]:
        m = np.zeros((3, 3))
        m[_UPPER] = p[3:]
        return p[:3], m + np.triu(m, 1).T

    def residuals(p: FloatArray) -> FloatArray:
        h, m = unpack(p)
        out: FloatArray = np.linalg.norm((b - h) @ m, axis=1) - 1.0
        return out

    fit = least_squares(residuals, np.concatenate([offset, root[_UPPER]]), method="lm")
    h, m = unpack(fit.x)
    if not fit.success or np.any(np.linalg.eigvalsh(m) <= 0):
        return offset, root
    return h, m


def _glitches(b: FloatArray) -> NDArray[np.bool_]:
    """Readings (M, 3) µT far off the sensor's sphere: more than GLITCH_RATIO times the median
    distance from the median reading, or exactly zero on all three axes. A figure-eight's
    readings stay within a few tens of per cent of one radius even with strong soft iron and
    poor coverage; a glitch (a bus error reading 65535 counts, an empty register) does not."""
    if b.shape[0] < MIN_READINGS:
        return np.zeros(b.shape[0], dtype=bool)
    distance = np.linalg.norm(b - np.median(b, axis=0), axis=1)
    radius = float(np.median(distance))
    if radius <= 0:
        return np.zeros(b.shape[0], dtype=bool)
    out: NDArray[np.bool_] = (distance > GLITCH_RATIO * radius) | np.all(b == 0.0, axis=1)
    return out


_FITS = {"naive": _fit_naive, "freescale": _fit_freescale, "ellipsoid": _fit_ellipsoid}


def fit_iron(raw: FloatArray, usable: NDArray[np.bool_], sensor_ids: list[str],
             method: IronMethod = "ellipsoid", source: str = "recording",
             min_coverage: float = MIN_COVERAGE,
             rotations: dict[str, FloatArray] | None = None
             ) -> tuple[IronCalibration, IronFitReport]:
    """Iron calibration of every sensor from raw readings (F, N, 3) µT of a figure-eight.

    rotations: the rig's sensor → hand rotation matrices (Rig.sensor_rotations); given, the
    sensors' axes are also aligned to each other (estimator.calibration.align).

    A sensor without MIN_READINGS complete readings (a dead sensor) is left out and listed as
    missing. Raises InputError (naming the source and the sensor) when no sensor is left, when
    the orientations cover less than min_coverage of the sphere, or when a sensor's readings
    do not fit the method's surface.
    """
    if method not in _FITS:
        raise InputError(source, f"unknown iron method '{method}' ({', '.join(IRON_METHODS)})")
    if not 0.0 <= min_coverage <= 1.0:
        raise InputError("--min-coverage", f"a share of the orientations from 0 to 1, not "
                         f"{min_coverage:g}")
    offsets, matrices, radii, spreads, covers = [], [], [], {}, {}
    complete, dropped = [], {}
    for n, sid in enumerate(sensor_ids):
        rows = np.flatnonzero(np.all(usable[:, n], axis=1))
        far = _glitches(raw[rows, n])
        if far.any():
            dropped[sid] = rows[far].tolist()
        complete.append(raw[rows[~far], n])
    missing = [sid for sid, b in zip(sensor_ids, complete, strict=True)
               if b.shape[0] < MIN_READINGS]
    if len(missing) == len(sensor_ids):
        raise InputError(source, f"no sensor has {MIN_READINGS} complete readings (sensor "
                         f"'{sensor_ids[0]}': {complete[0].shape[0]})")
    kept = [(sid, b) for sid, b in zip(sensor_ids, complete, strict=True) if sid not in missing]
    all_ids, sensor_ids = sensor_ids, [sid for sid, _ in kept]
    complete = [b for _, b in kept]
    for sid, b in kept:
        try:
            offset, matrix, radius = _FITS[method](b)
        except (ValueError, np.linalg.LinAlgError):
            raise InputError(source, f"sensor '{sid}': the readings do not fit an ellipsoid; "
                             "turn the hand through more orientations") from None
        calibrated = (b - offset) @ matrix.T
        covers[sid] = coverage(calibrated)
        if covers[sid] < min_coverage:
            raise InputError(source, f"sensor '{sid}': the figure-eight covered "
                             f"{100 * covers[sid]:.0f} % of the orientations, at least "
                             f"{100 * min_coverage:.0f} % are needed; turn the hand further")
        offsets.append(offset)
        matrices.append(matrix)
        radii.append(radius)
    common = float(np.mean(radii))
    sensors: dict[str, SensorIron] = {}
    for n, sid in enumerate(sensor_ids):
        matrix = matrices[n] * (common / radii[n])
        sensors[sid] = SensorIron(offsets[n], matrix)
        magnitude = np.linalg.norm((complete[n] - offsets[n]) @ matrix.T, axis=1)
        spreads[sid] = float(np.std(magnitude) / np.mean(magnitude))
    extra: dict[str, object] = {"coverage": {k: round(v, 4) for k, v in covers.items()},
                                "spread": {k: round(v, 6) for k, v in spreads.items()}}
    if missing:
        extra["missing_sensors"] = missing
    cal = IronCalibration(method, common, sensors, extra)
    turned: dict[str, float] = {}
    if rotations is not None:
        clean = usable.copy()
        for sid, frames in dropped.items():
            clean[frames, all_ids.index(sid)] = False
        cal, turned = align_axes(cal, raw, clean, all_ids, rotations)
    return cal, IronFitReport(covers, spreads, missing, dropped, turned)


def iron_from_figure8(rec: Recording, rig: Rig | None, method: IronMethod = "ellipsoid",
                      min_coverage: float = MIN_COVERAGE, source: str | None = None
                      ) -> tuple[IronCalibration, IronFitReport]:
    """fit_iron on a figure-eight recording: with the rig, saturated readings are left out and
    the sensors' axes aligned on its rotations; without it, every finite reading is used."""
    usable = usable_readings(rig, rec, rec.sensor_ids) if rig else np.isfinite(rec.raw)
    return fit_iron(rec.raw, usable, rec.sensor_ids, method, source or rec.source, min_coverage,
                    rig.sensor_rotations if rig else None)
