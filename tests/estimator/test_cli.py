"""The command line as a user runs it: a subprocess of the installed `maghand`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from estimator.io import read_poses
from tests.samples import Sample

MAGHAND = [sys.executable, "-m", "estimator.cli"]


def run(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*MAGHAND, *map(str, args)], capture_output=True, text=True,
                          timeout=300, env={"MAGHAND_NO_PROGRESS": "1", "PATH": "/usr/bin:/bin"})


def test_estimate_reproduces_sample_ideal4(ideal4: Sample, tmp_path: Path) -> None:
    folder = ideal4.folder
    out = tmp_path / "poses.csv"
    proc = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "-o", out)
    assert proc.returncode == 0, proc.stderr
    poses, truth = read_poses(out), read_poses(folder / "truth.csv")
    assert poses.fingers == truth.fingers
    np.testing.assert_array_equal(poses.t, truth.t)
    error = np.abs(poses.angles - truth.angles)
    assert np.mean(error) < ideal4.limit(own=0.03, shared=0.1)
    assert np.percentile(error, 99) < ideal4.limit(own=0.4, shared=1.0)
    assert f"{truth.t.size} of {truth.t.size} frames" in proc.stderr


def test_estimate_subsets_of_fingers_and_sensors(ideal4: Sample, tmp_path: Path) -> None:
    folder = ideal4.folder
    out = tmp_path / "poses.csv"
    proc = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "-o", out,
               "--fingers", "index,middle", "--sensors", "s0,s1,s2", "--prior", "filter")
    assert proc.returncode == 0, proc.stderr
    header = out.read_text().splitlines()[0]
    assert header == ("t,index_mcp,index_pip,index_dip,index_abd,"
                      "middle_mcp,middle_pip,middle_dip,middle_abd")


def test_simulate_then_estimate_round_trip(tmp_path: Path) -> None:
    rec = tmp_path / "rec.csv"
    proc = run("simulate", "--motion", "thesis", "--duration", "20", "-o", rec,
               "--noise-ut", "0.3", "--quantisation-ut", "0.16", "--seed", "2")
    assert proc.returncode == 0, proc.stderr
    truth = read_poses(tmp_path / "rec.truth.csv")
    rig = Path(__file__).resolve().parents[2] / "estimator" / "data" / "default_rig.json"
    out = tmp_path / "poses.csv"
    proc = run("estimate", rec, "--rig", rig, "-o", out, "--fingers", "index")
    assert proc.returncode == 0, proc.stderr
    error = np.abs(read_poses(out).angles[:, 0] - truth.finger("index"))
    assert np.mean(error[:, [0, 1, 3]]) < 1.0


def test_estimate_neighbour_prior_option(tmp_path: Path) -> None:
    """--neighbour-abd-deg: a bad pair is refused at exit 2 naming the option; 0 0 (the
    one-finger Gaussian for several fingers) estimates."""
    rec = tmp_path / "rec.csv"
    assert run("simulate", "--motion", "spread", "--duration", "2", "-o", rec).returncode == 0
    rig = Path(__file__).resolve().parents[2] / "estimator" / "data" / "default_rig.json"
    out = tmp_path / "poses.csv"
    proc = run("estimate", rec, "--rig", rig, "-o", out, "--neighbour-abd-deg", "4", "-8")
    assert proc.returncode == 2 and "neighbour_abd_deg" in proc.stderr and not out.exists()
    proc = run("estimate", rec, "--rig", rig, "-o", out, "--neighbour-abd-deg", "0", "0",
               "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert read_poses(out).angles.shape[1] == 4


def test_simulate_writes_imu_and_measured_rig(tmp_path: Path) -> None:
    rec = tmp_path / "rec.csv"
    proc = run("simulate", "--motion", "figure8", "--duration", "4", "-o", rec, "--imu",
               "--orientation", "figure8", "--earth-field-ut", "48", "--hard-iron-ut", "30",
               "--caliper-error-mm", "3", "--measured-rig", tmp_path / "measured.json",
               "--true-iron", tmp_path / "iron.json")
    assert proc.returncode == 0, proc.stderr
    header = rec.read_text().splitlines()[0].split(",")
    assert header[-4:] == ["qw", "qx", "qy", "qz"]
    measured = json.loads((tmp_path / "measured.json").read_text())
    assert measured["fingers"]["index"]["bones_mm"] != [46.0, 26.0, 18.0]
    assert set(json.loads((tmp_path / "iron.json").read_text())["sensors"]) == {"s0", "s1", "s2", "s3"}


@pytest.mark.parametrize(("mutate", "expected"), [
    (lambda d: d["sensors"][0].pop("position_mm"), "sensors[0].position_mm"),
    (lambda d: d["fingers"]["index"].update(bones_mm=[46, "x", 18]), "fingers.index.bones_mm"),
    (lambda d: d.update(magnets_on=["thumb"]), "magnets_on"),
    (lambda d: d["magnet"].update(polarity=3), "magnet.polarity"),
])
def test_estimate_rejects_malformed_rig(ideal4: Sample, tmp_path: Path, mutate, expected) -> None:
    folder = ideal4.folder
    data = json.loads((folder / "rig.json").read_text())
    mutate(data)
    rig = tmp_path / "rig.json"
    rig.write_text(json.dumps(data))
    proc = run("estimate", folder / "test.csv", "--rig", rig, "-o", tmp_path / "p.csv")
    assert proc.returncode == 2
    assert expected in proc.stderr and str(rig) in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "p.csv").exists()


def test_estimate_bad_recording_and_options(ideal4: Sample, tmp_path: Path) -> None:
    folder = ideal4.folder
    lines = (folder / "test.csv").read_text().splitlines()
    missing = tmp_path / "missing.csv"
    missing.write_text("\n".join([lines[0].replace("s2_y", "s2_w"), *lines[1:5]]) + "\n")
    proc = run("estimate", missing, "--rig", folder / "rig.json", "-o", tmp_path / "p.csv")
    assert proc.returncode == 2 and "missing column 's2_y'" in proc.stderr

    garbled = tmp_path / "garbled.csv"
    garbled.write_text("\n".join([lines[0], lines[1], lines[2].replace(",", ",abc", 1)]) + "\n")
    proc = run("estimate", garbled, "--rig", folder / "rig.json", "-o", tmp_path / "p.csv")
    assert proc.returncode == 2 and "line 3" in proc.stderr and "'abc" in proc.stderr

    proc = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "-o",
               tmp_path / "p.csv", "--sensors", "s0,s7")
    assert proc.returncode == 2 and "unknown sensor id 's7'" in proc.stderr

    proc = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "-o",
               tmp_path / "nowhere" / "p.csv")
    assert proc.returncode == 2 and "does not exist" in proc.stderr

    proc = run("estimate", folder / "nope.csv", "--rig", folder / "rig.json", "-o", tmp_path / "p.csv")
    assert proc.returncode == 2 and "nope.csv" in proc.stderr

    proc = run("estimate", folder / "test.csv", "--rig", folder / "rig.json", "-o",
               tmp_path / "p.csv", "--model", "sphere")
    assert proc.returncode == 2 and "--model" in proc.stderr
