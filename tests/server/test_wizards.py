"""server.wizards: a fitting gesture on a bracket that sees too little says where to put it."""

from __future__ import annotations

import pytest

from bench.common import FOUR, rig_with, toward_wrist
from estimator.simulate import SimulationOptions, make_motion, simulate
from estimator.simulate.simulator import draw_glove
from server.wizards import finish


@pytest.mark.slow
def test_a_bracket_far_from_the_knuckles_is_named_in_the_fit_result() -> None:
    """Four fingers on four sensors 25 mm nearer the wrist than the bench's bracket (like
    sample-real4x8's back row): the fit is made, and its result names the fingers the
    sensors barely tell from a neighbour and suggests the bracket nearer the knuckles."""
    rig = toward_wrist(rig_with(4, FOUR), 25.0)
    opts = SimulationOptions(noise_ut=0.5, caliper_error_mm=3.0, magnet_offset_mm=3.0,
                             remanence_scale=0.96, seed=1)
    measured = draw_glove(rig, opts).measured_rig
    gesture = simulate(rig, make_motion("gesture", 50.0, 14.0), opts).recording
    glide = simulate(rig, make_motion("glide", 50.0), opts).recording
    result = finish("gesture", gesture, measured, None, None, other=glide)
    assert result.data is not None, result.rejected
    assert result.quality["with_glide"] is True
    told = result.quality["barely_told_apart"]
    assert "ring from" in told and "middle from" in told, told
    assert "nearer the knuckles" in result.quality["note"]
    assert result.data["observability"]["ambiguous"], result.data["observability"]
