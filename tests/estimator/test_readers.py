"""Every reader rejects bad input with a message naming the file, line or key."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from estimator.calibration.iron import load_iron
from estimator.errors import InputError
from estimator.io import read_poses, read_recording
from estimator.rig import Rig, load_rig, rig_from_dict


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_rig_round_trip(example_rig: Rig) -> None:
    again = rig_from_dict(example_rig.to_dict())
    assert again == example_rig
    index = replace(example_rig.fingers["index"], magnet_offset=(0.0, -0.001, 0.0025))
    offset = replace(example_rig, fingers={**example_rig.fingers, "index": index})
    data = offset.to_dict()
    assert data["fingers"]["index"]["magnet_offset_mm"] == [0.0, -1.0, 2.5]
    assert "magnet_offset_mm" not in data["fingers"]["middle"]
    assert rig_from_dict(data) == offset


@pytest.mark.parametrize(("text", "message"), [
    ("{not json", "not valid JSON (line 1"),
    ("[]", "must be a JSON object"),
    ('{"sensors": []}', "missing key 'fingers'"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3]}}, "sensors": []}',
     "at least one sensor"),
    ('{"fingers": {"index": {"mcp_mm": [1,2], "bones_mm": [1,2,3]}}, "sensors": [{"id": "a", '
     '"position_mm": [0,0,0]}]}', "fingers.index.mcp_mm' must be a list of three numbers"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,-2,3]}}, "sensors": [{"id": "a", '
     '"position_mm": [0,0,0]}]}', "positive lengths"),
    ('{"fingers": {"thumb": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3]}}, "sensors": []}',
     "unknown finger 'thumb'"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3], "magnet_offset_mm": '
     '[0, 50, 0]}}, "sensors": [{"id": "a", "position_mm": [0,0,0]}]}',
     "fingers.index.magnet_offset_mm' must be within ±30 mm"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3], "magnet_offset_mm": '
     '"x"}}, "sensors": [{"id": "a", "position_mm": [0,0,0]}]}',
     "magnet_offset_mm' must be a list of three numbers"),
    ('{"fingers": {}, "sensors": [{"id": "a", "position_mm": [0,0,0]}, {"id": "a", '
     '"position_mm": [1,0,0]}]}', "duplicate sensor id 'a'"),
    ('{"fingers": {}, "sensors": [{"id": "a", "position_mm": [0,0,0], "rotation": '
     '[[2,0,0],[0,1,0],[0,0,1]]}]}', "sensors[0].rotation' is not a proper rotation"),
    ('{"fingers": {}, "sensors": [{"id": "a", "position_mm": [0,0,0], "range_uT": -4}]}',
     "range_uT' must be positive"),
    ('{"fingers": {}, "sensors": [{"id": "a", "position_mm": [0,0,0]}], "magnet": '
     '{"remanence_T": 0}}', "remanence_T' must be positive"),
])
def test_rig_reader_rejects(tmp_path: Path, text: str, message: str) -> None:
    path = _write(tmp_path, "rig.json", text)
    with pytest.raises(InputError) as info:
        load_rig(path)
    assert message in str(info.value) and str(path) in str(info.value)


def test_recording_reader(tmp_path: Path, example_rig: Rig) -> None:
    header = "t," + ",".join(f"s{i}_{a}" for i in range(4) for a in "xyz")
    row = ",".join(["0.0"] + ["1.5"] * 12)
    row2 = ",".join(["0.02", ""] + ["2.5"] * 11)
    rec = read_recording(_write(tmp_path, "r.csv", f"{header},extra\n{row},9\n{row2},9\n"),
                         example_rig)
    assert rec.raw.shape == (2, 4, 3) and np.isnan(rec.raw[1, 0, 0]) and rec.raw[1, 0, 1] == 2.5
    assert rec.quaternions is None


@pytest.mark.parametrize(("body", "message"), [
    ("", "empty file"),
    ("t,s0_x\n0,1\n", "missing column 's0_y'"),
    ("{h}\n", "no data rows"),
    ("{h}\n0,1,2\n", "line 2: 3 cells, the header has 13"),
    ("{h}\n{r0}\n{r0}\n", "does not increase"),
    ("{h}\n{rnan}\n", "is not a finite number"),
    ("{h},qw,qx\n{r0},1,0\n", "quaternion column 'qy' is missing"),
    ("{h},qw,qx,qy,qz\n{r0},1,1,0,0\n", "quaternion norm 1.4142 is not 1"),
    ("{h},t\n{r0},1\n", "column 't' appears twice"),
])
def test_recording_reader_rejects(tmp_path: Path, example_rig: Rig, body: str, message: str) -> None:
    header = "t," + ",".join(f"s{i}_{a}" for i in range(4) for a in "xyz")
    r0 = ",".join(["0.0"] + ["1.5"] * 12)
    rnan = ",".join(["0.0", "nan"] + ["1.5"] * 11)
    path = _write(tmp_path, "r.csv", body.format(h=header, r0=r0, rnan=rnan))
    with pytest.raises(InputError) as info:
        read_recording(path, example_rig)
    assert message in str(info.value) and str(path) in str(info.value)


def test_poses_reader_rejects(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="missing column 'index_abd'"):
        read_poses(_write(tmp_path, "p.csv", "t,index_mcp,index_pip,index_dip\n0,1,2,3\n"))
    with pytest.raises(InputError, match="no pose columns"):
        read_poses(_write(tmp_path, "q.csv", "t,other\n0,1\n"))


def test_iron_reader(tmp_path: Path) -> None:
    good = {"method": "ellipsoid", "field_uT": 48.1,
            "sensors": {"s0": {"offset_uT": [1, 2, 3], "soft_iron_inv": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}}}
    cal = load_iron(_write(tmp_path, "i.json", json.dumps(good)))
    np.testing.assert_array_equal(cal.sensors["s0"].offset_ut, [1, 2, 3])
    with pytest.raises(InputError, match="no calibration for sensor 's1'"):
        load_iron(tmp_path / "i.json", ["s0", "s1"])
    bad = dict(good, sensors={"s0": {"offset_uT": [1, 2]}})
    with pytest.raises(InputError, match=r"sensors\.s0\.offset_uT' must be three numbers"):
        load_iron(_write(tmp_path, "j.json", json.dumps(bad)))
    singular = dict(good, sensors={"s0": {"offset_uT": [1, 2, 3], "soft_iron_inv": [[0] * 3] * 3}})
    with pytest.raises(InputError, match="singular"):
        load_iron(_write(tmp_path, "k.json", json.dumps(singular)))
