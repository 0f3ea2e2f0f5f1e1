"""The built-in motions reach what their names promise (angles in degrees, extension < 0)."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.simulate import MOTIONS, make_motion


@pytest.mark.parametrize("name", sorted(MOTIONS))
def test_every_motion_is_smooth_and_finite(name: str) -> None:
    m = make_motion(name, 50.0)
    assert m.states.shape == (m.t.size, 4, 3) and np.all(np.isfinite(m.states))
    assert np.all(np.diff(m.t) > 0)
    assert np.degrees(np.abs(np.diff(m.states, axis=0))).max() < 5.0  # < 250°/s at 50 Hz


def test_the_clinical_session_goes_past_straight_and_spreads() -> None:
    deg = np.degrees(make_motion("clinical", 50.0).states)
    mcp, pip, abd = deg[..., 0], deg[..., 1], deg[..., 2]
    assert mcp[:, :3].min(axis=0) == pytest.approx([-30, -30, -30], abs=0.1)
    assert mcp[:, 3].min() == pytest.approx(-45, abs=0.1)  # the little finger alone
    assert pip.min() == pytest.approx(-8, abs=0.1)
    assert abd[:, 0].max() >= 21.9 and abd[:, 3].min() <= -25.9  # a spread past ±20°
    both = (np.abs(abd[:, 0]) > 15) & (mcp[:, 0] > 50)  # the index flexes while abducted
    assert both.any() and mcp.max() >= 79.9 and pip.max() >= 94.9  # and a fist
