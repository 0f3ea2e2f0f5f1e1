"""Options of the sequential estimator, validated once."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError

FloatArray = NDArray[np.float64]

Method = Literal["lm", "slsqp", "bfgs"]
Prior = Literal["none", "filter", "smoother"]
METHODS: tuple[Method, ...] = ("lm", "slsqp", "bfgs")
PRIORS: tuple[Prior, ...] = ("none", "filter", "smoother")
#: µT: a magnetometer noisier than this measures nothing a fingertip magnet does
MAX_NOISE_UT = 1000.0
AUTO_COOLDOWN_S = 0.1  # reseed_cooldown_s=None with at least COOLDOWN_REDUNDANCY
#: readings per unknown from which a failed re-seed pauses the next (EstimateOptions)
COOLDOWN_REDUNDANCY = 1.5
#: the calibration recordings' passes (the gesture's first guess, the glide's estimate for the
#: live rig) give re-seed starts 20 iterations: their poses seed the bundles that fix the rig
#: for everything after. With 10 the glide's poses, and with them the live rig, came out
#: differently: the look-back test's glove live 4.08° → 4.36°, seed 4 of it 2.89° → 4.38°.
CALIBRATION_ABANDON_ITER = 20

#: Start poses per finger (θ_MCP, θ_PIP, φ_MCP in degrees) for (re-)seeding: open hand,
#: half and full flexion, knuckle-only and PIP-only flexion, ab/adduction both ways.
DEFAULT_SEEDS_DEG: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0), (45.0, 45.0, 0.0), (85.0, 100.0, 0.0), (70.0, 10.0, 0.0),
    (15.0, 90.0, 0.0), (0.0, 0.0, 20.0), (0.0, 0.0, -20.0),
)


@dataclass(frozen=True)
class EstimateOptions:
    """How a recording is estimated.

    method: 'lm' (compiled bounded Levenberg–Marquardt, the default), or the thesis' SciPy
    'slsqp' (bounded) and 'bfgs' (unbounded) per-frame solves for comparison.
    prior (lm only): 'none' — per-frame solves warm-started from the previous frame;
    'filter' — causal EKF with a constant-velocity motion model (live use);
    'smoother' — the filter plus a Rauch–Tung–Striebel backward pass (offline default).
    noise_ut: sensor noise σ (µT) the measurements are weighted with; None estimates it
    from the recording (estimator.solver.noise).
    accel_psd: spectral density of angular acceleration ((rad/s²)²/Hz) of the motion model.
    reseed_chi, reseed_floor_ut: a frame whose χ² exceeds its degrees of freedom by more than
    reseed_chi standard deviations, and whose mean squared residual also exceeds
    reseed_floor_ut², is re-seeded from several starts (a wrong basin is likely).
    reseed_gain: a re-seeded solution is taken when its χ² is below this fraction.
    reseed_cooldown_s: after a re-seed attempt that found no better basin, no other attempt
    for this long (s). Such an attempt says the residual is model error; on sample-real4x8
    39 of 42 attempts were, each 36 solves, most of the tracker's time. None (default):
    AUTO_COOLDOWN_S with at least COOLDOWN_REDUNDANCY readings per unknown, where 0.1 s
    left the estimates as they were (3 re-seeds either way) at half the time, else 0: four
    sensors for four fingers (1.33 readings per unknown) have no redundancy to tell model
    error from a wrong basin, and the pause cost them (bench/pipeline.py 4/4: 3.89° →
    4.57°). Eight sensors with the uniform field projected out (the estimated-field pass:
    21 rows for 12 unknowns) do: without the pause a harder glove's pass there made 156
    attempts (8.6 s of a 40 s estimate). The live estimator pauses longer
    (estimator.streaming.RESEED_COOLDOWN_S).
    abandon_iter: a re-seed start whose data cost after this many iterations is still above
        the current frame's is given up (Tracker.abandon_iter; −1: never). 10 rather than 20:
        the harder gloves' estimates 82 s → 62 s for five, sample-real4x8 2.10° → 1.98°,
        the ordinary bench gloves as they were (see docs/notes/2026-12-22-estimator-choices.md,
        "Wrong basins"). The calibration passes keep
        CALIBRATION_ABANDON_ITER.
    repair (smoother only): re-track stretches whose windowed χ² shows a wrong branch
    (estimator.solver.repair).
    repair_strongest: the repair also searches a stretch at its strongest-field frame (see
    estimator.solver.repair.anchor_frames). On for estimates (sample-real4x8 read on one row of
    four sensors: 4.64° → 3.45° front, 5.21° → 4.22° back); off for the fit's first guess of
    the gesture, where it cost the 4/4 bench 3.55° → 3.83°.
    max_sigma_deg, max_rate_sigma_dps: caps on the filter's standard deviations (see
    Tracker.condition_state).
    abd_prior_deg (filter and smoother): σ of a Gaussian prior on one finger's ab/adduction
    around 0°, applied with the motion prior at each update (and in the repair's score);
    None: no ab/adduction prior at all, for any number of fingers.
    neighbour_abd_deg: with several fingers, (σ, yield) in degrees of the ab/adduction prior
    instead: Gaussian with σ near 0°, its pull falling off past the yield angle
    (Tracker.set_pose_prior). Neighbouring magnets leave branches that trade one finger's
    flexion or hyperextension for its neighbours' ab/adduction (4 sensors: near the ±30°
    bounds; 8 sensors: the middle finger at −28° while all MCPs hyperextend); a tight core
    rules them out and the yield keeps a real 20–26° spread from being pulled in. None:
    abd_prior_deg's Gaussian for several fingers too.
    """

    model: Literal["cylinder", "dipole"] = "cylinder"
    method: Method = "lm"
    prior: Prior = "smoother"
    noise_ut: float | None = None
    accel_psd: float = 0.02
    init_sigma_deg: float = 10.0
    init_rate_sigma_dps: float = 200.0
    max_sigma_deg: float = 30.0
    max_rate_sigma_dps: float = 300.0
    reseed_chi: float = 10.0
    reseed_gain: float = 0.25
    reseed_floor_ut: float = 1.0
    reseed_cooldown_s: float | None = None
    repair: bool = True
    repair_strongest: bool = True
    abandon_iter: int = 10
    abd_prior_deg: float | None = 15.0
    neighbour_abd_deg: tuple[float, float] | None = (4.0, 8.0)
    max_iter: int = 100
    block: int = 1000
    lookahead: int = 150
    seeds_deg: tuple[tuple[float, float, float], ...] = field(default=DEFAULT_SEEDS_DEG)

    def validate(self, source: str = "options") -> EstimateOptions:
        if self.model not in ("cylinder", "dipole"):
            raise InputError(source, f"unknown model '{self.model}' (cylinder or dipole)")
        if self.method not in METHODS:
            raise InputError(source, f"unknown method '{self.method}' ({', '.join(METHODS)})")
        if self.prior not in PRIORS:
            raise InputError(source, f"unknown prior '{self.prior}' ({', '.join(PRIORS)})")
        if self.noise_ut is not None and not (math.isfinite(self.noise_ut)
                                              and 0 < self.noise_ut <= MAX_NOISE_UT):
            raise InputError(source, f"option noise_ut must be a positive number of µT up to "
                             f"{MAX_NOISE_UT:g}, not {self.noise_ut}")
        for name in ("accel_psd", "init_sigma_deg", "init_rate_sigma_dps",
                     "max_sigma_deg", "max_rate_sigma_dps", "reseed_chi", "reseed_floor_ut", "reseed_gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(source, f"option {name} must be a positive number, not {value}")
        if self.reseed_cooldown_s is not None and not (math.isfinite(self.reseed_cooldown_s)
                                                       and self.reseed_cooldown_s >= 0):
            raise InputError(source, "option reseed_cooldown_s must be a number of seconds ≥ 0, "
                             f"not {self.reseed_cooldown_s}")
        if self.abd_prior_deg is not None and not _positive(self.abd_prior_deg):
            raise InputError(source, "option abd_prior_deg must be a positive number of "
                             f"degrees, not {self.abd_prior_deg}")
        if self.neighbour_abd_deg is not None and not (
                len(self.neighbour_abd_deg) == 2 and all(map(_positive, self.neighbour_abd_deg))):
            raise InputError(source, "option neighbour_abd_deg must be two positive numbers of "
                             f"degrees (σ, yield), not {self.neighbour_abd_deg}")
        if not (self.abandon_iter == -1 or self.abandon_iter >= 1):
            raise InputError(source, "option abandon_iter must be ≥ 1 iterations, or −1 for "
                             f"never, not {self.abandon_iter}")
        if self.max_iter < 1 or self.block < 1 or self.lookahead < 0:
            raise InputError(source, "max_iter and block must be ≥ 1, lookahead ≥ 0")
        return self

    def cooldown_s(self, n_readings: int, n_unknowns: int) -> float:
        """The re-seed pause (s) for a model with this many readings and unknowns."""
        if self.reseed_cooldown_s is not None:
            return self.reseed_cooldown_s
        return AUTO_COOLDOWN_S if n_readings >= COOLDOWN_REDUNDANCY * n_unknowns else 0.0

    def pose_prior(self, n_fingers: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """σ, yield angle and wide σ (3K,) rad of the static pose prior per state
        (Tracker.set_pose_prior; inf: no prior, Gaussian, no wide component)."""
        inf = np.inf
        sd, yield_, wide = inf, inf, inf
        if self.abd_prior_deg is not None:
            sd = math.radians(self.abd_prior_deg)
            if n_fingers > 1 and self.neighbour_abd_deg is not None:
                wide = sd
                sd, yield_ = map(math.radians, self.neighbour_abd_deg)
        return tuple(np.tile([inf, inf, v], n_fingers) for v in (sd, yield_, wide))  # type: ignore[return-value]

    def seeds(self) -> NDArray[np.float64]:
        return np.ascontiguousarray(np.radians(np.array(self.seeds_deg, dtype=float)))


def _positive(value: float) -> bool:
    return math.isfinite(value) and value > 0
