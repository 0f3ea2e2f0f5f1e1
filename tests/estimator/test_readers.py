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
    tilted = replace(index, magnet_tilt=(np.radians(2.5), np.radians(-4.0)))
    data = replace(example_rig, fingers={**example_rig.fingers, "index": tilted}).to_dict()
    assert data["fingers"]["index"]["magnet_tilt_deg"] == [2.5, -4.0]
    assert "magnet_tilt_deg" not in data["fingers"]["middle"]
    read_back = rig_from_dict(data).fingers["index"].magnet_tilt
    np.testing.assert_allclose(read_back, tilted.magnet_tilt, atol=1e-12)


@pytest.mark.parametrize(("text", "message"), [
    ("{not json", "not valid JSON (line 1"),
    ("[]", "must be a JSON object"),
    ('{"sensors": []}', "missing key 'fingers'"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3]}}, "sensors": []}',
     "at least one sensor"),
    ('{"fingers": {"index": {"mcp_mm": [1,2], "bones_mm": [1,2,3]}}, "sensors": [{"id": "a", '
     '"position_mm": [0,0,0]}]}', "fingers.index.mcp_mm' must be a list of three numbers"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,-2,3]}}, "sensors": [{"id": "a", '
     '"position_mm": [0,0,0]}]}', "bones_mm[1]': -2 mm is outside the 0–120 mm a finger bone can be"),
    ('{"fingers": {"thumb": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3]}}, "sensors": []}',
     "unknown finger 'thumb'"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3], "magnet_offset_mm": '
     '[0, 50, 0]}}, "sensors": [{"id": "a", "position_mm": [0,0,0]}]}',
     "fingers.index.magnet_offset_mm' must be within ±30 mm"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3], "magnet_offset_mm": '
     '"x"}}, "sensors": [{"id": "a", "position_mm": [0,0,0]}]}',
     "magnet_offset_mm' must be a list of three numbers"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3], "magnet_tilt_deg": '
     '[0, 45]}}, "sensors": [{"id": "a", "position_mm": [0,0,0]}]}',
     "fingers.index.magnet_tilt_deg' must be within ±30°"),
    ('{"fingers": {"index": {"mcp_mm": [1,2,3], "bones_mm": [1,2,3], "magnet_tilt_deg": '
     '[1, 2, 3]}}, "sensors": [{"id": "a", "position_mm": [0,0,0]}]}',
     "magnet_tilt_deg' must be two numbers (lateral, dorsal degrees)"),
    ('{"fingers": {}, "sensors": [{"id": "a", "position_mm": [0,0,0]}, {"id": "a", '
     '"position_mm": [1,0,0]}]}', "duplicate sensor id 'a'"),
    ('{"fingers": {}, "sensors": [{"id": "a", "position_mm": [0,0,0], "rotation": '
     '[[2,0,0],[0,1,0],[0,0,1]]}]}', "sensors[0].rotation' is not a proper rotation"),
    ('{"fingers": {}, "sensors": [{"id": "a", "position_mm": [0,0,0], "range_uT": -4}]}',
     "range_uT' must be positive"),
    ('{"fingers": {}, "sensors": [{"id": "a", "position_mm": [0,0,0]}], "magnet": '
     '{"remanence_T": 0}}', "remanence_T' must be between 0 and 2 T"),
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
    with pytest.raises(InputError, match="stretches the readings by 0–0"):
        load_iron(_write(tmp_path, "k.json", json.dumps(singular)))


def _rig_text(example_rig: Rig, **changes: object) -> str:
    data = {**example_rig.to_dict(), **changes}
    return json.dumps({k: v for k, v in data.items() if v is not None})


@pytest.mark.parametrize(("changes", "message"), [
    ({"magnets_on": None}, "missing key 'magnets_on'"),  # never a silent guess
    ({"magnet": None}, "missing key 'magnet'"),
    ({"magnets_on": []}, "must name at least one finger"),
    ({"magnet": {"length_mm": 15, "diameter_mm": 5, "remanence_T": 1000, "polarity": 1}},
     "remanence_T' must be between 0 and 2 T (NdFeB reaches about 1.45 T), not 1000"),
    ({"fingers": {"index": {"mcp_mm": [25, 27, -15], "bones_mm": [1e6, 26, 18]}}},
     "fingers.index.bones_mm[0]': 1e+06 mm is outside the 0–120 mm a finger bone can be"),
    ({"fingers": {"index": {"mcp_mm": [25e3, 27, -15], "bones_mm": [46, 26, 18]}}},
     "fingers.index.mcp_mm[0]' must be within ±300 mm"),
])
def test_rig_reader_rejects_what_no_hand_has(tmp_path: Path, example_rig: Rig,
                                             changes: dict[str, object], message: str) -> None:
    if "fingers" in changes:
        changes["magnets_on"] = ["index"]
    path = _write(tmp_path, "rig.json", _rig_text(example_rig, **changes))
    with pytest.raises(InputError) as info:
        load_rig(path)
    assert str(info.value) == f"{path}: {message}" or message in str(info.value)
    assert str(info.value).startswith(str(path))


def test_json_readers_name_binary_and_nested_files(tmp_path: Path, example_rig: Rig) -> None:
    binary = tmp_path / "rig.json"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    with pytest.raises(InputError, match=r"rig\.json: not a UTF-8 text file \(byte 0\)"):
        load_rig(binary)
    nested = _write(tmp_path, "iron.json", "[" * 100_000 + "]" * 100_000)
    with pytest.raises(InputError, match="nested too deeply"):
        load_iron(nested)
    bom = tmp_path / "bom.json"  # an editor's byte-order mark is fine
    bom.write_bytes(b"\xef\xbb\xbf" + _rig_text(example_rig).encode())
    assert load_rig(bom) == example_rig


def test_iron_reader_rejects_impossible_offsets(tmp_path: Path) -> None:
    far = {"sensors": {"s0": {"offset_uT": [1e9, 0, 0]}}}
    with pytest.raises(InputError, match=r"s0\.offset_uT' must be within ±100000 µT"):
        load_iron(_write(tmp_path, "i.json", json.dumps(far)))


def test_recording_reader_takes_excel_csv_and_names_semicolons(tmp_path: Path,
                                                               example_rig: Rig) -> None:
    header = "t," + ",".join(f"s{i}_{a}" for i in range(4) for a in "xyz")
    row = ",".join(["0.0"] + ["1.5"] * 12)
    excel = tmp_path / "excel.csv"  # Excel's "CSV UTF-8" starts with a byte-order mark
    excel.write_bytes(b"\xef\xbb\xbf" + f"{header}\r\n{row}\r\n".encode())
    assert read_recording(excel, example_rig).raw.shape == (1, 4, 3)
    semi = _write(tmp_path, "semi.csv", f"{header.replace(',', ';')}\n{row.replace(',', ';')}\n")
    with pytest.raises(InputError, match="separated by ','"):
        read_recording(semi, example_rig)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(bytes(range(256)))
    with pytest.raises(InputError, match="not a UTF-8 text file"):
        read_recording(binary, example_rig)


def test_recording_reader_rejects_what_no_magnetometer_reads(tmp_path: Path,
                                                             example_rig: Rig) -> None:
    header = "t," + ",".join(f"s{i}_{a}" for i in range(4) for a in "xyz")
    row = ",".join(["0.0"] + ["1.5"] * 12)
    huge = ",".join(["0.02", "1e200"] + ["1.5"] * 11)
    path = _write(tmp_path, "r.csv", f"{header}\n{row}\n{huge}\n")
    with pytest.raises(InputError) as info:
        read_recording(path, example_rig)
    assert str(info.value).startswith(f"{path}: line 3, column 's0_x': 1e200 is beyond ±100000")
    ok = _write(tmp_path, "ok.csv", f"{header}\n{row}\n{huge.replace('1e200', '-99999')}\n")
    assert read_recording(ok, example_rig).raw[1, 0, 0] == -99999
