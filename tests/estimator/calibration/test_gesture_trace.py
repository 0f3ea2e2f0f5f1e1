"""The gesture's quick knuckle trace against magpylib readings of a known MCP sweep, with a
constant background field the trace must remove from the rest."""

from __future__ import annotations

import numpy as np

from estimator.calibration.gesture_trace import knuckle_trace
from estimator.rig import default_rig
from tests.samples import magpylib_readings


def test_trace_follows_a_90_degree_knuckle_sweep_under_a_background_field() -> None:
    rig = default_rig()
    t = np.arange(0.0, 8.0, 0.02)
    truth = np.where(t < 2.0, 0.0, 90.0 * np.sin(np.pi * (t - 2.0) / 6.0) ** 2)  # rest, bend, back
    states = np.zeros((t.size, len(rig.magnets_on), 3))
    states[:, :, 0] = np.radians(truth)[:, None]
    y = magpylib_readings(rig, states) + np.array([12.0, -30.0, 41.0])  # earth + iron offset
    y[::7, 1] = np.nan  # a sensor that misses readings now and then

    trace = knuckle_trace(t, y, rig.sensor_ids, rig)

    at = np.searchsorted(t - t[0], trace.t)
    err = np.abs(trace.mcp_deg - truth[np.minimum(at, t.size - 1)])
    assert trace.t.size == 300 and np.all(np.isfinite(trace.mcp_deg))
    assert np.max(err) <= 2.0, np.max(err)  # the 1° grid and the interpolation of the truth
    assert np.max(trace.mcp_deg) >= 88.0


def test_trace_is_empty_without_frames_or_readings() -> None:
    rig = default_rig()
    empty = knuckle_trace(np.zeros(0), np.zeros((0, len(rig.sensors), 3)), rig.sensor_ids, rig)
    assert empty.t.size == 0
    t = np.arange(0.0, 1.0, 0.1)
    blind = knuckle_trace(t, np.full((t.size, len(rig.sensors), 3), np.nan), rig.sensor_ids, rig)
    assert np.all(np.isnan(blind.mcp_deg))
