"""Stage timings for the benchmarks: recorded only inside a Timings, per context."""

from __future__ import annotations

import time

from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.solver import EstimateOptions
from estimator.timing import Timings, stage


def test_stages_add_up_inside_a_timings_only() -> None:
    with stage("outside"):
        pass  # no Timings: nothing to record into, and no error
    with Timings() as outer:
        with stage("a"):
            time.sleep(0.01)
        with Timings() as inner, stage("a"):
            pass
        with stage("a"):
            time.sleep(0.01)
    assert outer.runs == {"a": 2} and inner.runs == {"a": 1}
    assert outer.seconds["a"] >= 0.02 > inner.seconds["a"]


def test_the_pipeline_reports_its_stages(example_rig: Rig) -> None:
    sim = simulate(example_rig, make_motion("individual", 50.0, 4.0),
                   SimulationOptions(noise_ut=0.5))
    with Timings() as timings:
        estimate_recording(example_rig, sim.recording, EstimateOptions())
    assert {"calibrations applied", "tracking", "repair"} <= set(timings.seconds)
    assert all(s > 0 for s in timings.seconds.values())
