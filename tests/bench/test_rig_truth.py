"""bench/rig_truth.py's truth: what each reported rig parameter is on the true hand."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bench.pipeline import make_takes, scenario
from bench.rig_truth import KINDS, caliper_in, kind, true_rig, true_values
from estimator.rig import Rig, default_rig


def test_a_rig_against_itself_is_the_caliper_value_everywhere() -> None:
    rig = default_rig()
    values = true_values(rig, rig)
    assert values.pop("gain") == 1.0
    assert values and all(v == 0.0 for v in values.values())


def perturbed(caliper: Rig) -> Rig:
    """The caliper rig with one of each kind of difference."""
    index = caliper.fingers["index"]
    s0 = caliper.sensors[0]
    truth: Rig = replace(
        caliper, magnet=replace(caliper.magnet, remanence=caliper.magnet.remanence * 0.97),
        fingers={**caliper.fingers, "index": replace(
            index, mcp=(index.mcp[0] + 0.002, index.mcp[1], index.mcp[2] - 0.001),
            bones=(index.bones[0], index.bones[1] - 0.0015, index.bones[2]),
            magnet_offset=(0.0, 0.0005, 0.003))},
        sensors=(replace(s0, position=(s0.position[0], s0.position[1] + 0.0004,
                                       s0.position[2])), *caliper.sensors[1:]))
    return truth


def test_each_difference_lands_on_its_parameter() -> None:
    caliper = default_rig()
    s0 = caliper.sensors[0]
    values = true_values(caliper, perturbed(caliper))
    expected = {"gain": 0.97, "index_mcp_x_mm": 2.0, "index_mcp_z_mm": -1.0,
                "index_middle_mm": -1.5, "index_magnet_lateral_mm": 0.5,
                "index_magnet_dorsal_mm": 3.0, f"{s0.id}_position_y_mm": 0.4}
    for key, value in values.items():
        assert value == pytest.approx(expected.get(key, 0.0), abs=1e-9), key


@pytest.mark.parametrize("which", sorted(set(KINDS.values())))
def test_caliper_in_puts_back_one_kind_only(which: str) -> None:
    caliper = default_rig()
    truth = perturbed(caliper)
    full = true_values(caliper, truth)
    back = true_values(caliper, caliper_in(truth, caliper, which))
    changed = [k for k in full if full[k] != back[k]]
    assert changed and all(kind(k) == which for k in changed)
    assert all(back[k] == pytest.approx(1.0 if k == "gain" else 0.0) for k in changed)


@pytest.mark.slow
def test_every_parameter_a_fit_reports_has_a_true_value() -> None:
    """The fit's identifiability names (fit.json) are the ones true_values gives, so no
    parameter drops out of the comparison unnoticed (the background and the held tilt are
    not rig parameters)."""
    takes = make_takes(scenario("4/8-still"), 0, 5.0)
    assert takes.fit is not None, takes.fit_error
    values = true_values(takes.measured_rig, takes.test.true_rig)
    reported = {k for k in takes.fit.extra["identifiability"] if not k.startswith("background_")}
    assert reported and reported <= set(values)
    moved = [abs(values[k]) for k in reported if k != "gain"]
    assert max(moved) > 0.5, "the simulator's caliper errors should show"


def test_the_shared_gloves_truth_reads_as_a_rig(shared_data: Path) -> None:
    rig = true_rig("real4x8-1")
    assert len(rig.fingers) == 4 and len(rig.sensors) == 8
    offsets = np.array([f.magnet_offset for f in rig.fingers.values()])
    assert np.all(offsets[:, 2] > 0.0) and np.all(offsets[:, :2] == 0.0)  # on the nail
    assert 1.0 < rig.magnet.remanence < 1.4
