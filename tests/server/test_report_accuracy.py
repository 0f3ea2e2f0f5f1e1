"""The report of the simulated glove's therapy session (motions.therapy, as the server's glove
acts it: each finger to MCP 65° / PIP 45°, a fist twice to 80° / 95°, a spread; never past
straight) on the bench's four-finger, eight-sensor glove, estimated offline from its own
iron and fit (gesture + glide), against the simulator's truth: no hyperextension that is not
there, the fist peaks within the report's own uncertainty (2 sd), that uncertainty at most 3°
(issue 33). And on the shared clinic gloves (an independent implementation's physics, MCPs to
−30…−45°), the real hyperextension is still reported.

It needs the estimator's per-angle sd (issue 33 part 1). Without it the test is marked
xfail(strict=True) at run time, with that reason: it then fails as expected (the report says
"uncertainty unknown"), and once the sd lands it runs for real, and strict means a pass is no
longer excused."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from bench.common import FOUR
from bench.live import sample
from bench.pipeline import Scenario, make_takes
from estimator.io.poses import Poses
from estimator.pipeline import estimate_recording
from estimator.rig import Rig
from estimator.solver import EstimateOptions
from estimator.solver.result import STATUS_NAMES, EstimateResult
from server.exports.model import SessionData
from server.reports import session_report

pytestmark = pytest.mark.accuracy
THERAPY = Scenario("4/8-therapy", 8, FOUR, "still", False, 3.0, "therapy")
FIST = {"mcp": 80.0, "pip": 95.0, "dip": 95.0 * 2.0 / 3.0}


def as_session(rig: Rig, result: EstimateResult) -> SessionData:
    """The estimate as the server stores it (status names), for session_report."""
    poses = result.poses()
    return SessionData("sess", "pat", "Glove", "right", datetime(2026, 12, 24, tzinfo=UTC), rig,
                       Poses(poses.t, poses.fingers, poses.angles),
                       [STATUS_NAMES[s] for s in result.status], result.residual_ut, "final")


@pytest.fixture(scope="module")
def estimated() -> tuple[SessionData, np.ndarray | None, np.ndarray]:
    takes = make_takes(THERAPY, 5, 40.0, glide=True)
    result = estimate_recording(takes.measured_rig, takes.test.recording, EstimateOptions(),
                                iron=takes.iron, fit=takes.glide_fit or takes.fit)
    return as_session(takes.measured_rig, result), result.sd_deg, takes.test.truth.angles


def test_the_therapy_report_against_the_truth(
        estimated: tuple[SessionData, np.ndarray | None, np.ndarray],
        request: pytest.FixtureRequest) -> None:
    data, sd, truth = estimated
    if sd is None or not np.any(np.isfinite(sd)):
        request.applymarker(pytest.mark.xfail(
            strict=True, reason="the estimator gives no per-angle sd yet (issue 33 part 1): "
                                "the report's uncertainty is unknown"))
    assert np.nanmin(truth[:, :, :3]) >= -1e-6 and np.nanmax(truth[:, :, 0]) == pytest.approx(80.0, abs=0.1)
    report = session_report(data, sd=sd)
    assert report["uncertainty"] != "unknown", "no sd: the report cannot state its uncertainty"
    for finger, entry in report["fingers"].items():
        for joint, peak in FIST.items():
            j = entry["joints"][joint]
            assert j["past_straight"] != "hyperextension", (finger, joint, j["statement"])
            assert j["max_sd"] is not None and j["max_sd"] <= 3.0, (finger, joint, j["max_sd"])
            assert abs(j["max"] - peak) <= 2.0 * j["max_sd"], (finger, joint, j["max"], j["max_sd"])


@pytest.mark.parametrize("glove", ["clinic4x8-1", "clinic4x8-2"])
def test_real_hyperextension_is_still_reported(shared_data: Path, glove: str) -> None:
    """Every MCP the truth takes past −20° is charted as hyperextension (with or without the
    estimator's sd: a real −30…−45° stands out of any uncertainty of a few degrees)."""
    case = sample(shared_data / "gloves" / glove)
    result = estimate_recording(case.rig, case.test, EstimateOptions(), iron=case.iron,
                                fit=case.fit)
    report = session_report(as_session(case.rig, result), sd=result.sd_deg)
    for k, (finger, entry) in enumerate(report["fingers"].items()):
        mcp = entry["joints"]["mcp"]
        assert np.min(case.truth[:, k, 0]) < -20.0
        assert mcp["past_straight"] == "hyperextension", (finger, mcp["statement"])
        assert mcp["hyperextension"] > 10.0, (finger, mcp["statement"])
