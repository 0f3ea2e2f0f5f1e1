"""Magnetic disturbance in a live session: the residuals of normal sessions and of sessions with
steel near the bracket or a phone, and what the live detector (estimator.disturbance) makes of
them.

    .venv/bin/python bench/disturbance.py [--cases server 4/8-still ...] [--steel 20 50 100]
                                           [--phone 2 5] [--no-samples] [--data ../shared/data]
                                           [--save residuals.npz]

Each glove (the server's simulated glove with the therapy motion at 100 Hz, calibrated from a
figure-eight and a fitting gesture; bench/pipeline.py scenarios; the shared gloves with the
glide, as bench/live.py calibrates them) is fed to StreamingEstimator frame by frame: once as
recorded, once per steel size with estimator.simulate.steel's field added over the middle
fifth of the recording, and once per phone size with that much extra noise (σ, µT) there. Per
run: the residual (median, p99, max, over the noise σ) outside the stretch and inside it, the
frames flagged disturbed outside it (false alarms; the frames after it until the end is told
are not counted), the onset latency (session seconds from the steel's arrival to the first
disturbed frame), the share of its frames flagged, the end latency (from its removal to the
first frame no longer disturbed), and the worst finger's MCP error inside, in the second after
the end and 1–3 s after it, beside the same seconds without steel (the filter's recovery).
"""

from __future__ import annotations

import argparse
import pickle
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.live import SAMPLES, Case, sample, simulated
from estimator.calibration.fit import calibrate_fit
from estimator.calibration.iron_fit import iron_from_figure8
from estimator.io.recording import Recording
from estimator.simulate import make_motion, simulate
from estimator.simulate.simulator import draw_glove
from estimator.simulate.steel import with_steel
from estimator.streaming import StreamingEstimator
from server.devices.simulated import GLOVE, simulated_rig

FloatArray = NDArray[np.float64]
CACHE = Path("/tmp/maghand-bench-disturbance")
STEEL_SPAN = (0.4, 0.6)  # the steel's stretch, as shares of the recording


@dataclass(frozen=True)
class Run:
    t: FloatArray
    residual: FloatArray  # (F,) µT
    disturbed: NDArray[np.bool_]
    error_mcp: FloatArray  # (F,) worst finger's MCP error, degrees
    noise_ut: float
    field_ut: FloatArray  # (F,) RMS magnets' field per reading at the estimated pose


def server_glove(seed: int, seconds: float) -> Case:
    """The server's simulated glove (server.devices.simulated) calibrated as the wizards do
    (figure-eight → iron, fitting gesture → fit), its therapy motion at 100 Hz."""
    rig = simulated_rig(8)
    opts = replace(GLOVE, seed=seed)
    measured = draw_glove(rig, opts).measured_rig
    figure8 = simulate(rig, make_motion("figure8", 100.0, 30.0),
                       replace(opts, orientation="figure8")).recording
    iron, _ = iron_from_figure8(figure8, measured)
    gesture = simulate(rig, make_motion("gesture", 100.0), opts).recording
    fit = calibrate_fit(measured, gesture, iron)
    test = simulate(rig, make_motion("therapy", 100.0, seconds), opts)
    return Case(f"server seed {seed}", measured, iron, fit, test.recording, test.truth.angles)


def cached(name: str, make: Callable[[], Case]) -> Case:
    """A case made once and kept in CACHE (calibrating a shared glove takes a minute)."""
    CACHE.mkdir(exist_ok=True)
    path = CACHE / (name.replace("/", "_").replace(" ", "_") + ".pkl")
    if path.is_file():
        stored: Case = pickle.loads(path.read_bytes())
        return stored
    case = make()
    path.write_bytes(pickle.dumps(case))
    return case


def run(case: Case, raw: FloatArray) -> Run:
    rec = case.test
    est = StreamingEstimator(case.rig, rec.sensor_ids, iron=case.iron, fit=case.fit)
    q = rec.quaternions
    poses = [est.feed(float(rec.t[f]), raw[f], None if q is None else q[f])
             for f in range(rec.n_frames)]
    angles = np.array([p.angles_deg for p in poses])
    states = np.ascontiguousarray(np.radians(np.nan_to_num(angles[:, :, [0, 1, 3]]))
                                  .reshape(len(poses), -1))
    predicted = est._model.predict(states)
    field = np.sqrt(np.mean(predicted ** 2, axis=1))
    error = np.nanmax(np.abs(angles - case.truth)[:, :, 0], axis=1)
    return Run(rec.t, np.array([p.residual_ut for p in poses]),
               np.array([p.status == "disturbed" for p in poses]), error, est.noise_ut, field)


def summary(label: str, r: Run, span: tuple[float, float] | None,
            clean: Run | None = None) -> str:
    ratio = r.residual / r.noise_ut
    inside = np.zeros_like(r.disturbed) if span is None else \
        (r.t >= span[0]) & (r.t < span[1])
    out = ~inside
    cells = [f"{label:>10}", f"σ {r.noise_ut:.2f}",
             "r/σ med/p99/max out {:.1f}/{:.1f}/{:.1f}".format(
                 *np.nanpercentile(ratio[out], [50, 99, 100]))]
    tail = np.zeros_like(inside)  # the frames after the steel until the first undisturbed
    if span is not None:
        after = np.flatnonzero((r.t >= span[1]) & ~r.disturbed)
        tail = (r.t >= span[1]) & (r.t < (r.t[after[0]] if after.size else np.inf))
    cells.append(f"false {int(np.sum(r.disturbed & out & ~tail)):4d}")
    if span is not None:
        cells.append("in {:.1f}/{:.1f}".format(*np.nanpercentile(ratio[inside], [10, 50])))
        hit = np.flatnonzero(r.disturbed & inside)
        cells.append(f"onset {r.t[hit[0]] - span[0]:.2f} s" if hit.size else "onset MISSED")
        cells.append(f"flagged {100 * np.mean(r.disturbed[inside]):5.1f}%")
        after = np.flatnonzero((r.t >= span[1]) & ~r.disturbed)
        cells.append(f"end {r.t[after[0]] - span[1]:.2f} s" if after.size else "end NEVER")
        end = r.t[after[0]] if after.size else np.inf  # the error once the end is told
        second = (r.t >= end) & (r.t < end + 1.0)
        late = (r.t >= end + 1.0) & (r.t < end + 3.0)
        cells.append(f"MCP err in/1 s after the end/1–3 s after {np.nanmedian(r.error_mcp[inside]):.0f}/"
                     f"{np.nanmax(r.error_mcp[second]):.0f}/{np.nanmax(r.error_mcp[late]):.0f}°")
        if clean is not None:
            cells.append(f"(normal {np.nanmax(clean.error_mcp[second]):.0f}/"
                         f"{np.nanmax(clean.error_mcp[late]):.0f}°)")
    return "  ".join(cells)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", nargs="+", default=["server", "4/8-still", "4/8-harder",
                                                       "1/4-turning", "4/8-clinical"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--steel", type=float, nargs="*", default=[20.0, 50.0, 100.0])
    parser.add_argument("--phone", type=float, nargs="*", default=[2.0, 5.0],
                        help="extra noise σ (µT) over the same stretch: a phone")
    parser.add_argument("--samples", nargs="*", default=["harsh4x8-1", "clinic4x8-1",
                                                         "real4x8-1"])
    parser.add_argument("--no-samples", action="store_true")
    parser.add_argument("--data", type=Path, default=SAMPLES, help="the shared data folder")
    parser.add_argument("--save", type=Path, help="write every run's residuals (npz)")
    args = parser.parse_args()
    def made(name: str) -> Callable[[], Case]:
        if name == "server":
            return lambda: server_glove(args.seed, 40.0)
        return lambda: simulated(name, args.seed, args.seconds)

    def shared(name: str) -> Callable[[], Case]:
        return lambda: sample(args.data / "gloves" / name)
    cases = [cached(f"{name} {args.seed} {args.seconds}", made(name)) for name in args.cases]
    if not args.no_samples:
        cases += [cached(n, shared(n)) for n in args.samples if (args.data / "gloves" / n).is_dir()]
    saved: dict[str, FloatArray] = {}
    for case in cases:
        rec: Recording = case.test
        span = (STEEL_SPAN[0] * float(rec.t[-1]), STEEL_SPAN[1] * float(rec.t[-1]))
        print(f"{case.name} ({rec.n_frames} frames, steel {span[0]:.1f}–{span[1]:.1f} s)")
        clean = run(case, rec.raw)
        print(summary("normal", clean, None), flush=True)
        saved[f"{case.name}|0|t"] = clean.t
        saved[f"{case.name}|0|r"] = clean.residual / clean.noise_ut
        saved[f"{case.name}|0|m"] = clean.field_ut
        for size in args.steel:
            r = run(case, with_steel(rec.raw, rec.t, *span, size, seed=1))
            print(summary(f"{size:g} µT", r, span, clean), flush=True)
            saved[f"{case.name}|{size:g}|r"] = r.residual / r.noise_ut
            saved[f"{case.name}|{size:g}|e"] = r.error_mcp
            saved[f"{case.name}|{size:g}|m"] = r.field_ut
        for noise in args.phone:
            inside = ((rec.t >= span[0]) & (rec.t < span[1]))[:, None, None]
            rng = np.random.default_rng(7)
            r = run(case, rec.raw + inside * rng.normal(0.0, noise, rec.raw.shape))
            print(summary(f"phone {noise:g}", r, span, clean), flush=True)
    if args.save:
        np.savez(args.save, **saved)  # type: ignore[arg-type]


if __name__ == "__main__":
    main()
