"""Iron methods recover known offsets and soft-iron matrices; coverage and spread."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.calibration.iron_fit import IRON_METHODS, coverage, fit_iron
from estimator.errors import InputError
from estimator.rig import Rig
from estimator.simulate import SimulationOptions, make_motion, simulate


def _figure8(rig: Rig, soft: float, seed: int = 4) -> tuple:  # type: ignore[type-arg]
    sim = simulate(rig, make_motion("figure8", 50.0, 20.0), SimulationOptions(
        hard_iron_ut=40, soft_iron=soft, earth_field_ut=48, orientation="figure8",
        noise_ut=0.5, quantisation_ut=0.16, seed=seed))
    return sim, np.isfinite(sim.recording.raw)


@pytest.mark.parametrize("method", IRON_METHODS)
def test_hard_iron_offsets_recovered(example_rig: Rig, method: str) -> None:
    sim, ok = _figure8(example_rig, 0.0)
    cal, report = fit_iron(sim.recording.raw, ok, sim.recording.sensor_ids, method)  # type: ignore[arg-type]
    for sid in sim.recording.sensor_ids:
        error = np.abs(cal.sensors[sid].offset_ut - sim.iron.sensors[sid].offset_ut)
        assert error.max() < 1.5, (method, sid, error)
    assert abs(cal.field_ut - 48.0) < 1.0
    assert report.min_coverage > 0.5
    assert report.max_spread < 0.03


def test_ellipsoid_recovers_soft_iron_and_beats_the_others(example_rig: Rig) -> None:
    sim, ok = _figure8(example_rig, 0.03)
    spreads = {}
    for method in IRON_METHODS:
        cal, report = fit_iron(sim.recording.raw, ok, sim.recording.sensor_ids, method)
        spreads[method] = report.max_spread
        if method == "ellipsoid":
            for sid in sim.recording.sensor_ids:
                true_inv = sim.iron.sensors[sid].soft_iron_inv
                fitted = cal.sensors[sid].soft_iron_inv * 48.0 / cal.field_ut
                assert np.abs(fitted - true_inv).max() < 0.03
                assert np.abs(cal.sensors[sid].offset_ut - sim.iron.sensors[sid].offset_ut).max() < 1.5
    assert spreads["ellipsoid"] < spreads["naive"]
    assert spreads["ellipsoid"] < 0.02  # 0.5 µT noise on 48 µT is about 1 %


def test_all_sensors_equalised_to_one_magnitude(example_rig: Rig) -> None:
    sim, ok = _figure8(example_rig, 0.03)
    cal, _ = fit_iron(sim.recording.raw, ok, sim.recording.sensor_ids, "ellipsoid")
    for n, sid in enumerate(sim.recording.sensor_ids):
        s = cal.sensors[sid]
        magnitude = np.linalg.norm((sim.recording.raw[:, n] - s.offset_ut) @ s.soft_iron_inv.T, axis=1)
        assert abs(np.mean(magnitude) / cal.field_ut - 1.0) < 0.005


def test_coverage_measure_and_rejection(example_rig: Rig) -> None:
    rng = np.random.default_rng(1)
    everywhere = rng.normal(size=(5000, 3))
    everywhere /= np.linalg.norm(everywhere, axis=1, keepdims=True)
    assert coverage(everywhere) > 0.95
    cap = everywhere[everywhere[:, 2] > 0.8]  # a small cap of directions
    assert coverage(cap) < 0.2
    turning = simulate(example_rig, make_motion("figure8", 50.0, 10.0), SimulationOptions(
        hard_iron_ut=40, earth_field_ut=48, orientation="turning", noise_ut=0.5))
    raw = turning.recording.raw
    with pytest.raises(InputError, match=r"covered .* of the orientations"):
        fit_iron(raw, np.isfinite(raw), turning.recording.sensor_ids, "freescale")
    still = simulate(example_rig, make_motion("figure8", 50.0, 10.0), SimulationOptions(
        hard_iron_ut=40, earth_field_ut=48, orientation="still", noise_ut=0.5))
    with pytest.raises(InputError, match="sensor 's0'"):
        fit_iron(still.recording.raw, np.isfinite(still.recording.raw), still.recording.sensor_ids)
