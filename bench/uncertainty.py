"""Is each angle's sd honest? Coverage of the truth within ±1 and ±2 sd, offline and live.

    .venv/bin/python bench/uncertainty.py [--gloves real4x8-5 sim:4/8-still:0 ...]
        [--variant gesture glide] [--cache /tmp/maghand-uncertainty] [--choose]

A glove is a folder of ../shared/data/gloves (its name: real4x8-5, harsh1-1, …) or a simulated
one, `sim:SCENARIO:SEED` (bench/pipeline.py's scenarios and glove, a 35 s test). Each is
calibrated as the command line does it (`calibrate iron` on the figure-eight, `calibrate fit`
on the gesture, with `--glide` in the variant 'glide'), then its test recording is estimated
offline (estimate_recording: smoother, rig refined, median of the fit's rigs) and live
(StreamingEstimator.feed, frame by frame). What each frame's sd is made from is cached per
glove and variant (the solves take a minute a glove; the constants seconds), so the table and
`--choose` can try constants on the same solves.

Per glove, offline and live: the frames with an sd (judged), mean |error| and mean and median
sd over MCP, PIP and ab/adduction (degrees), and the share of angles whose error is within
±1 sd and ±2 sd, per kind (MCP/PIP/abd) and over all; then the pooled figures and the worst
glove of the chosen-on and the reported-on sets. DIP is left out: it is derived (2/3 PIP), and
the harsh gloves' true DIP is not.

--choose: try a grid of constants (estimator.uncertainty.UncertaintyModel) on the chosen-on
gloves and print, offline and live, the candidates whose pooled ±2 sd coverage is 95–97 %
with the smallest median sd; the constants in estimator/uncertainty.py were picked so.
"""

from __future__ import annotations

import argparse
import itertools
import os
import pickle
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.pipeline import make_takes, scenario
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.gesture import FitCalibration
from estimator.calibration.iron import IronCalibration
from estimator.calibration.iron_fit import iron_from_figure8
from estimator.errors import InputError
from estimator.io import read_poses, read_recording
from estimator.io.recording import Recording
from estimator.pipeline import estimate_with_inputs
from estimator.rig import Rig, load_rig
from estimator.solver import EstimateOptions
from estimator.streaming import StreamingEstimator
from estimator.uncertainty import LIVE, OFFLINE, SdInputs, UncertaintyModel

FloatArray = NDArray[np.float64]
#: ../shared beside the checkout, or where MAGHAND_SHARED points (as the tests find it)
GLOVES = Path(os.environ.get("MAGHAND_SHARED", Path(__file__).resolve().parents[2] / "shared")
              ) / "data" / "gloves"
CHOSEN_ON = ["real4x8-1", "real4x8-2", "real4x8-3", "real4x8-4", "real4-1", "clinic4x8-1",
             "sim:4/8-still:0", "sim:4/4-still:0", "sim:1/4-still:0"]
REPORTED_ON = ["real4x8-5", "real4x8-6", "real4x8-7", "real4x8-8", "real4-2", "real4-3",
               "real4-4", "clinic4x8-2", "harsh4x8-1", "harsh4x8-2", "harsh1-1", "harsh1-2"]
SIM_SECONDS = 35.0
KINDS = ("MCP", "PIP", "abd")
STATE_COLUMNS = [0, 1, 3]  # of the pose file's four: θ_MCP, θ_PIP, φ_MCP


@dataclass(frozen=True)
class Glove:
    name: str
    rig: Rig
    iron: IronCalibration
    fit: FitCalibration | None
    test: Recording
    truth: FloatArray  # (F, K, 4) degrees


@dataclass(frozen=True)
class Solved:
    """One path's solves of a glove's test: angles (F, K, 4) degrees, the judged frames (F,)
    and their SdInputs; seconds of sd per frame (live: the sd's own cost)."""

    angles: FloatArray
    judged: NDArray[np.bool_]
    inputs: SdInputs | None
    sd_ms: float = 0.0


@dataclass(frozen=True)
class Cached:
    truth: FloatArray
    offline: Solved
    live: Solved


def load_glove(name: str, glide: bool) -> Glove:
    """A shared glove folder or `sim:SCENARIO:SEED`, calibrated as the command line does."""
    if name.startswith("sim:"):
        _, which, seed = name.split(":")
        takes = make_takes(scenario(which), int(seed), SIM_SECONDS, glide=glide)
        fit = takes.glide_fit if glide else takes.fit
        return Glove(name, takes.measured_rig, takes.iron, fit, takes.test.recording,
                     takes.test.truth.angles)
    folder = GLOVES / name
    rig = load_rig(folder / "rig.json")
    iron, _ = iron_from_figure8(read_recording(folder / "figure8.csv", rig), rig)
    fit = calibrate_fit(rig, read_recording(folder / "gesture.csv", rig), iron,
                        glide=read_recording(folder / "glide.csv", rig) if glide else None)
    return Glove(name, rig, iron, fit, read_recording(folder / "test.csv", rig),
                 read_poses(folder / "truth.csv").angles)


def joined(parts: list[SdInputs]) -> SdInputs | None:
    """Frames' SdInputs one after another (same glove, same priors)."""
    if not parts:
        return None
    first = parts[0]
    spreads = [p.spread for p in parts]
    return replace(first, jac=np.concatenate([p.jac for p in parts]),
                   usable=np.concatenate([p.usable for p in parts]),
                   field_ut=np.concatenate([p.field_ut for p in parts]),
                   noise_ut=np.concatenate([p.noise_ut for p in parts]),
                   residual_ut=np.concatenate([p.residual_ut for p in parts]),
                   states=np.concatenate([p.states for p in parts]),
                   spread=None if any(s is None for s in spreads)
                   else np.concatenate(spreads))  # type: ignore[arg-type]


def solve(glove: Glove) -> Cached:
    """The glove's test offline and live, with what their sd are made from."""
    result, judged, inputs = estimate_with_inputs(glove.rig, glove.test, EstimateOptions(),
                                                  iron=glove.iron, fit=glove.fit)
    offline = Solved(result.poses().angles, judged, inputs)
    rec = glove.test
    est = StreamingEstimator(glove.rig, rec.sensor_ids, iron=glove.iron, fit=glove.fit)
    q = rec.quaternions
    angles, live_judged, parts, sd_s = [], [], [], 0.0
    for f in range(rec.n_frames):
        pose = est.feed(float(rec.t[f]), rec.raw[f], None if q is None else q[f])
        angles.append(pose.angles_deg)
        live_judged.append(pose.sd_deg is not None)
        if est.last_inputs is not None:
            parts.append(est.last_inputs)
            start = time.perf_counter()
            est.last_inputs.sd(LIVE)
            sd_s += time.perf_counter() - start
    live = Solved(np.array(angles), np.array(live_judged), joined(parts),
                  1e3 * sd_s / max(len(parts), 1))
    return Cached(glove.truth, offline, live)


class _Unpickler(pickle.Unpickler):
    """Reads a cache written by this script run as __main__ from an import of it, too."""

    def find_class(self, module: str, name: str) -> type:
        found: type = getattr(sys.modules[__name__], name) if module == "__main__" \
            else super().find_class(module, name)
        return found


def cached(name: str, variant: str, cache: Path) -> Cached | str:
    """The glove's solves, or why its calibration was refused (as the command line would)."""
    path = cache / f"{name.replace(':', '_').replace('/', '-')}.{variant}.pickle"
    if path.is_file():
        with path.open("rb") as f:
            out: Cached | str = _Unpickler(f).load()
        return out
    start = time.perf_counter()
    try:
        out = solve(load_glove(name, variant == "glide"))
    except InputError as exc:
        out = f"calibration refused: {exc}"
    print(f"# solved {name} ({variant}) in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    cache.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        pickle.dump(out, f)
    return out


@dataclass(frozen=True)
class Scores:
    """Per angle kind (3,) and over all (the last entry): error and sd in degrees."""

    frames: float  # share of frames judged
    error: FloatArray  # |error| (n, 3) over the judged frames' angles
    sd: FloatArray  # (n, 3)

    def within(self, k: float) -> FloatArray:
        """Share within ±k sd per kind and over all (4,)."""
        inside = self.error <= k * self.sd
        return np.append(inside.mean(axis=0), inside.mean())


def score(truth: FloatArray, solved: Solved, constants: UncertaintyModel) -> Scores:
    if solved.inputs is None or not solved.judged.any():
        return Scores(0.0, np.zeros((0, 3)), np.ones((0, 3)))
    sd = solved.inputs.sd(constants)[..., STATE_COLUMNS]  # (J, K, 3)
    error = np.abs(solved.angles[solved.judged] - truth[solved.judged])[..., STATE_COLUMNS]
    return Scores(float(solved.judged.mean()), error.reshape(-1, 3), sd.reshape(-1, 3))


def pooled(scores: list[Scores]) -> Scores:
    return Scores(float(np.mean([s.frames for s in scores])),
                  np.concatenate([s.error for s in scores]),
                  np.concatenate([s.sd for s in scores]))


def row(label: str, s: Scores) -> str:
    one, two = s.within(1.0), s.within(2.0)
    kinds = " ".join(f"{100 * v:4.0f}" for v in two[:3])
    medians = " ".join(f"{v:4.1f}" for v in np.median(s.sd, axis=0))
    return (f"{label:24} {100 * s.frames:5.1f} {np.mean(s.error):6.2f} {np.mean(s.sd):6.2f} "
            f"{np.median(s.sd):6.2f} {100 * one[3]:6.1f} {100 * two[3]:6.1f}  {kinds}  "
            f"{medians}")


HEADER = (f"{'glove':24} {'judg%':>5} {'|err|':>6} {'sd':>6} {'sd p50':>6} {'±1sd%':>6} "
          f"{'±2sd%':>6}  ±2sd% MCP PIP abd  sd p50 MCP PIP abd")
#: a fist: every finger's true MCP past this (degrees)
FIST_DEG = 60.0


def fist(truth: FloatArray, solved: Solved, constants: UncertaintyModel) -> str:
    """Over the judged frames where every finger is in a fist: mean |error| and median sd
    of MCP and PIP, and the share within ±2 sd ('' when the test has no fist)."""
    if solved.inputs is None:
        return ""
    frames = np.all(truth[solved.judged][..., 0] > FIST_DEG, axis=1)
    if truth.shape[1] < 2 or not frames.any():
        return ""
    sd = solved.inputs.sd(constants)[frames][..., :2]
    error = np.abs(solved.angles[solved.judged] - truth[solved.judged])[frames][..., :2]
    return (f"fist ({int(frames.sum())} frames): |err| MCP {error[..., 0].mean():.2f} PIP "
            f"{error[..., 1].mean():.2f}, median sd MCP {np.median(sd[..., 0]):.2f} PIP "
            f"{np.median(sd[..., 1]):.2f}, within ±2 sd {100 * np.mean(error <= 2 * sd):.0f} %")


def table(title: str, names: list[str], data: dict[str, Cached], path: str,
          constants: UncertaintyModel) -> None:
    print(f"\n{title}, {path}")
    print(HEADER)
    scores = {n: score(data[n].truth, getattr(data[n], path), constants) for n in names}
    for n in names:
        print(row(n, scores[n]))
        held = fist(data[n].truth, getattr(data[n], path), constants)
        if held:
            print(f"    {held}")
    print(row("pooled", pooled(list(scores.values()))))
    worst = min(names, key=lambda n: scores[n].within(2.0)[3])
    print(row(f"worst: {worst}", scores[worst]))


GRID: dict[str, list[Any]] = {
    "relative": [0.01, 0.02, 0.04, 0.08, 0.12],
    "absolute_ut": [0.0, 0.5, 1.0],
    "floor_deg": [0.5, 1.0, 2.0],
    "spread_scale": [1.0, 2.0],
    "motion_deg": [8.0, 16.0, 32.0, 64.0, np.inf],
    "anchored": [True, False],
}


def choose(names: list[str], data: dict[str, Cached], path: str) -> None:
    """The grid's candidates, pooled over the chosen-on gloves, best first."""
    found = []
    for values in itertools.product(*GRID.values()):
        c = UncertaintyModel(**dict(zip(GRID, values, strict=True)))
        each = [score(data[n].truth, getattr(data[n], path), c) for n in names]
        all_ = pooled(each)
        found.append((all_.within(2.0)[3], float(np.median(all_.sd)),
                      min(s.within(2.0)[3] for s in each), c))
    fitting = sorted((f for f in found if 0.95 <= f[0] <= 0.97), key=lambda f: f[1])
    print(f"\n{path}: candidates with pooled ±2 sd coverage 95–97 %, smallest median sd first")
    for cover, median, worst, c in fitting[:12]:
        print(f"  {100 * cover:5.1f} %  median sd {median:5.2f}°  worst glove {100 * worst:5.1f} %"
              f"  {c}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--gloves", nargs="+", help="default: the chosen-on and reported-on sets")
    parser.add_argument("--variant", nargs="+", default=["gesture", "glide"],
                        choices=["gesture", "glide"], help="fit without or with the glide")
    parser.add_argument("--cache", type=Path, default=Path("/tmp/maghand-uncertainty"))
    parser.add_argument("--choose", action="store_true", help="search the constants")
    args = parser.parse_args()
    names = args.gloves or CHOSEN_ON + REPORTED_ON
    names = [n for n in names if n.startswith("sim:") or (GLOVES / n).is_dir()]
    for variant in args.variant:
        found = {n: cached(n, variant, args.cache) for n in names}
        for n, why in found.items():
            if isinstance(why, str):
                print(f"{n} ({variant}): {why}")
        data = {n: d for n, d in found.items() if not isinstance(d, str)}
        chosen = [n for n in data if n in CHOSEN_ON]
        reported = [n for n in data if n not in CHOSEN_ON]
        live_ms = [d.live.sd_ms for d in data.values()]
        print(f"\n=== fit: {variant}; live sd cost {np.mean(live_ms):.3f} ms/frame "
              f"(mean over gloves)")
        for path, constants in (("offline", OFFLINE), ("live", LIVE)):
            if args.choose and chosen:
                choose(chosen, data, path)
            for title, group in (("chosen on", chosen), ("reported on", reported)):
                if group:
                    table(f"{title} ({variant})", group, data, path, constants)


if __name__ == "__main__":
    main()
