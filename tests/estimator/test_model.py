"""The measurement model: compiled vs numpy, the Jacobian, and the independent sample data."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from estimator.io import read_poses, read_recording
from estimator.model import compiled_model, geometry, predict_readings
from estimator.rig import Rig, load_rig
from tests.samples import Sample, magpylib_readings


def with_magnet_offsets(rig: Rig) -> Rig:
    """The rig with a different mounting offset (along, lateral, dorsal) on every finger."""
    rng = np.random.default_rng(7)
    fingers = {name: replace(f, magnet_offset=tuple(rng.uniform(-0.004, 0.004, 3)))
               for name, f in rig.fingers.items()}
    return replace(rig, fingers=fingers)


@pytest.mark.parametrize("offsets", [False, True])
@pytest.mark.parametrize("model", ["cylinder", "dipole"])
def test_compiled_readings_match_numpy(example_rig: Rig, model: str, offsets: bool) -> None:
    geom = geometry(with_magnet_offsets(example_rig) if offsets else example_rig)
    rng = np.random.default_rng(0)
    states = rng.uniform(geom.lower, geom.upper, size=(200, 4, 3))
    ref = predict_readings(geom, states, model).reshape(200, -1)  # type: ignore[arg-type]
    fast = compiled_model(geom, model).predict(np.ascontiguousarray(states.reshape(200, -1)))  # type: ignore[arg-type]
    np.testing.assert_allclose(fast, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("offsets", [False, True])
@pytest.mark.parametrize("model", ["cylinder", "dipole"])
def test_jacobian_matches_finite_differences_of_reference(example_rig: Rig, model: str,
                                                          offsets: bool) -> None:
    geom = geometry(with_magnet_offsets(example_rig) if offsets else example_rig)
    cm = compiled_model(geom, model)  # type: ignore[arg-type]
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = rng.uniform(geom.lower, geom.upper).ravel()
        jac = cm.jacobian(x)
        numeric = np.zeros_like(jac)
        h = 1e-6
        for j in range(x.size):
            e = np.zeros_like(x)
            e[j] = h
            plus = predict_readings(geom, (x + e).reshape(4, 3), model)  # type: ignore[arg-type]
            minus = predict_readings(geom, (x - e).reshape(4, 3), model)  # type: ignore[arg-type]
            numeric[:, j] = (plus - minus).ravel() / (2 * h)
        assert np.max(np.abs(jac - numeric)) < 1e-6 * np.abs(numeric).max()


def test_sensor_rotation_reads_field_in_sensor_axes(example_rig: Rig) -> None:
    rot = Rotation.from_euler("xyz", [20, -35, 70], degrees=True).as_matrix()
    sensors = list(example_rig.sensors)
    sensors[1] = replace(sensors[1], rotation=tuple(tuple(r) for r in rot))
    rotated = replace(example_rig, sensors=tuple(sensors))
    x = np.radians([[30, 40, 5], [10, 0, 0], [60, 20, -5], [0, 0, 0]])
    plain = predict_readings(geometry(example_rig), x)
    turned = predict_readings(geometry(rotated), x)
    np.testing.assert_allclose(turned[1], rot.T @ plain[1])
    np.testing.assert_allclose(turned[0], plain[0])
    fast = compiled_model(geometry(rotated)).predict(np.ascontiguousarray(x.reshape(1, -1)))
    np.testing.assert_allclose(fast[0].reshape(4, 3), turned, rtol=1e-9)


def test_model_reproduces_independent_sample_readings(ideal4: Sample) -> None:
    """The sample was made by another implementation of the physics (the shared one by another
    code base, ours by magpylib): our readings at the true poses must match it (the truth is
    rounded to 1e-4°)."""
    folder = ideal4.folder
    rig = load_rig(folder / "rig.json")
    rec = read_recording(folder / "test.csv", rig)
    truth = read_poses(folder / "truth.csv")
    states = np.radians(truth.angles[:, :, [0, 1, 3]])
    predicted = predict_readings(geometry(rig), states)
    # µT, against signals up to ~800 µT (shared) or ~1150 µT (ours)
    assert np.max(np.abs(predicted - rec.raw)) < ideal4.limit(own=0.012, shared=0.02)


def test_model_matches_magpylib_with_turned_sensors_and_reversed_magnets(example_rig: Rig) -> None:
    """The self-made sample's reference (magpylib) and our model agree where that sample does
    not go: a turned sensor and magnets of reversed polarity, at random states."""
    rot = Rotation.from_euler("xyz", [20, -35, 70], degrees=True).as_matrix()
    sensors = list(example_rig.sensors)
    sensors[1] = replace(sensors[1], rotation=tuple(tuple(r) for r in rot))
    rig = replace(example_rig, sensors=tuple(sensors),
                  magnet=replace(example_rig.magnet, polarity=-1))
    geom = geometry(rig)
    states = np.random.default_rng(3).uniform(geom.lower, geom.upper, size=(100, 4, 3))
    reference = magpylib_readings(rig, states)
    np.testing.assert_allclose(predict_readings(geom, states), reference,
                               atol=1e-9 * np.abs(reference).max())


def test_tilted_magnets_match_magpylib(example_rig: Rig) -> None:
    """Magnets tilted on their rings (rig key magnet_tilt_deg): the numpy model, the compiled
    one and its Jacobian agree with magpylib's cylinders turned the same way."""
    tilts = {"index": (4.0, -3.0), "middle": (-6.0, 8.0), "ring": (0.0, 12.0), "pinky": (9.0, 0.0)}
    fingers = {name: replace(f, magnet_tilt=tuple(np.radians(tilts[name])))
               for name, f in example_rig.fingers.items()}
    rig = replace(example_rig, fingers=fingers)
    geom = geometry(rig)
    states = np.random.default_rng(5).uniform(geom.lower, geom.upper, size=(60, 4, 3))
    reference = magpylib_readings(rig, states)
    untilted = magpylib_readings(example_rig, states)
    assert np.max(np.abs(reference - untilted)) > 20.0  # µT: the tilt is seen
    np.testing.assert_allclose(predict_readings(geom, states), reference,
                               atol=1e-9 * np.abs(reference).max())
    cm = compiled_model(geom)
    flat = np.ascontiguousarray(states.reshape(60, -1))
    np.testing.assert_allclose(cm.predict(flat), reference.reshape(60, -1),
                               atol=1e-9 * np.abs(reference).max())
    h = 1e-7
    for x in flat[:5]:
        numeric = np.column_stack([(cm.predict((x + h * e)[None])[0] - cm.predict((x - h * e)[None])[0])
                                   / (2 * h) for e in np.eye(x.size)])
        assert np.max(np.abs(cm.jacobian(x) - numeric)) < 1e-6 * np.abs(numeric).max()


def test_jacobians_of_many_states_are_each_states_jacobian(example_rig: Rig) -> None:
    geom = geometry(example_rig)
    cm = compiled_model(geom)
    states = np.random.default_rng(7).uniform(geom.lower, geom.upper, size=(6, 4, 3)).reshape(6, -1)
    many = cm.jacobians(np.ascontiguousarray(states))
    assert many.shape == (6, cm.n_out, 12)
    for f in range(6):
        np.testing.assert_array_equal(many[f], cm.jacobian(np.ascontiguousarray(states[f])))
