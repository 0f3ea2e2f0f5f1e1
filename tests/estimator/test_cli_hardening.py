"""Bad input never costs data (issue 12): outputs never replace inputs, a failed or interrupted
command leaves nothing new, impossible values are named, a model that does not fit warns."""

from __future__ import annotations

import hashlib
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from estimator import __version__
from estimator.calibration.iron import load_iron
from estimator.io import read_poses, read_recording, write_recording
from estimator.pipeline import estimate_recording
from estimator.rig import load_rig
from estimator.solver import EstimateOptions
from estimator.solver.result import FrameStatus
from tests.estimator.test_cli import MAGHAND, run

RIG = Path(__file__).resolve().parents[2] / "estimator" / "data" / "default_rig.json"


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def one_line_error(proc: subprocess.CompletedProcess[str], *parts: str) -> None:
    """Exit 2 with one error line on stderr, the last, naming every part, and no traceback
    (a line saying what the command set out to do may come before it)."""
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("maghand: error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0], proc.stderr
    assert "Traceback" not in proc.stderr and len(lines) <= 2, proc.stderr
    for part in parts:
        assert part in errors[0], (part, errors[0])


@pytest.fixture(scope="module")
def glove(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A simulated one-finger glove: figure-eight, iron, a short test, and another glove's iron."""
    folder = tmp_path_factory.mktemp("glove")
    rig = folder / "rig.json"
    rig.write_text(RIG.read_text().replace('"magnets_on": ["index", "middle", "ring", "pinky"]',
                                           '"magnets_on": ["index"]'))
    files = {"rig": rig}
    for name, seed in (("figure8", 1), ("other8", 2)):
        out = folder / f"{name}.csv"
        done = run("simulate", "--rig", rig, "--motion", "figure8", "--duration", "20", "-o", out,
                   "--hard-iron-ut", "40", "--soft-iron", "0.03", "--earth-field-ut", "48",
                   "--noise-ut", "0.5", "--seed", str(seed))
        assert done.returncode == 0, done.stderr  # --motion figure8 turns the hand by itself
        files[name] = out
    for name in ("figure8", "other8"):
        iron = folder / f"{name}.iron.json"
        done = run("calibrate", "iron", files[name], "--rig", rig, "-o", iron)
        assert done.returncode == 0, done.stderr
        files[f"{name}.iron"] = iron
    test = folder / "test.csv"
    done = run("simulate", "--rig", rig, "--motion", "individual", "--duration", "6", "-o", test,
               "--hard-iron-ut", "40", "--soft-iron", "0.03", "--earth-field-ut", "48",
               "--noise-ut", "0.5", "--seed", "1")
    assert done.returncode == 0, done.stderr
    files["test"] = test
    return files


def test_an_output_never_replaces_an_input(glove: dict[str, Path], tmp_path: Path) -> None:
    before = {name: digest(path) for name, path in glove.items()}
    cases: list[tuple[list[str | Path], str]] = [
        (["estimate", glove["test"], "--rig", glove["rig"], "-o", glove["test"]], "RECORDING"),
        (["estimate", glove["test"], "--rig", glove["rig"], "--iron", glove["figure8.iron"],
          "-o", glove["figure8.iron"]], "--iron"),
        (["calibrate", "iron", glove["figure8"], "-o", glove["figure8"]], "RECORDING"),
        (["calibrate", "fit", glove["test"], "--rig", glove["rig"], "-o", glove["rig"]], "--rig"),
        (["simulate", "--rig", glove["rig"], "-o", glove["rig"]], "--rig"),
    ]
    for args, option in cases:
        one_line_error(run(*args), "is the file given as " + option, "never replaces")
    one_line_error(run("simulate", "-o", tmp_path / "a.csv", "--truth", tmp_path / "a.csv"),
                   "--truth", "named for two outputs")
    one_line_error(run("simulate", "-o", tmp_path / "a.csv", "--measured-rig",
                       tmp_path / "a.csv"), "--measured-rig", "named for two outputs")
    assert {name: digest(path) for name, path in glove.items()} == before
    assert list(tmp_path.iterdir()) == []


def test_a_failed_command_keeps_the_old_output_and_leaves_nothing_new(
        glove: dict[str, Path], tmp_path: Path) -> None:
    old = tmp_path / "poses.csv"
    old.write_text("earlier poses\n")
    bad_fit = tmp_path / "fit.json"
    bad_fit.write_text('{"version": 1, "gain": 1.0, "background_H_uT": [1, 2, 3], "sensors": {}}')
    one_line_error(run("estimate", glove["test"], "--rig", glove["rig"], "--fit", bad_fit,
                       "-o", old), str(bad_fit))
    assert old.read_text() == "earlier poses\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fit.json", "poses.csv"]


@pytest.mark.slow
def test_ctrl_c_leaves_no_partial_poses(glove: dict[str, Path], tmp_path: Path) -> None:
    """Interrupted at some point of its run: either no poses file or a complete one, never a
    temporary file left behind."""
    long = tmp_path / "long.csv"
    rec = read_recording(glove["test"])
    reps = 150  # long enough that both delays land mid-run (an uncalibrated index: ~12k frames/s)
    rec.t = np.concatenate([rec.t + i * (rec.t[-1] + rec.t[1]) for i in range(reps)])
    rec.raw = np.concatenate([rec.raw] * reps)
    write_recording(long, rec)
    out = tmp_path / "poses.csv"
    for delay in (1.5, 4.0):
        proc = subprocess.Popen([*MAGHAND, "estimate", str(long), "--rig", str(glove["rig"]),
                                 "-o", str(out)], stderr=subprocess.PIPE, text=True,
                                env={"MAGHAND_NO_PROGRESS": "1", "PATH": "/usr/bin:/bin"})
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert "Traceback" not in err
        left = sorted(p.name for p in tmp_path.iterdir())
        assert not any(name.endswith(".partial") for name in left), left
        if proc.returncode == 0:  # finished before the signal: complete
            assert read_poses(out).t.size == rec.t.size
        else:
            assert proc.returncode == 130 and "interrupted" in err, err
            assert not out.exists()


def test_simulate_names_what_it_cannot_make(tmp_path: Path) -> None:
    out = tmp_path / "a.csv"
    one_line_error(run("simulate", "-o", out, "--seed", "-1"), "--seed", "≥ 0")
    one_line_error(run("simulate", "-o", out, "--caliper-error-mm", "100"),
                   "--caliper-error-mm must be at most 20")
    one_line_error(run("simulate", "-o", out, "--duration", "1e9"), "frames")
    one_line_error(run("simulate", "-o", out, "--rate", "1e12", "--duration", "10"), "--rate")
    one_line_error(run("simulate", "-o", out, "--rate", "9000", "--duration", "200"), "frames")
    assert list(tmp_path.iterdir()) == []


def test_version_and_module_entry_point() -> None:
    for command in ([*MAGHAND, "--version"], [MAGHAND[0], "-m", "estimator", "--version"]):
        done = subprocess.run(command, capture_output=True, text=True, timeout=60)
        assert done.returncode == 0 and done.stdout.strip() == f"maghand {__version__}"


def test_iron_drops_and_reports_a_glitch(glove: dict[str, Path], tmp_path: Path) -> None:
    rec = read_recording(glove["figure8"])
    rec.raw[100, 0] = [65535.0, 65535.0, 65535.0]  # a bus error's full-scale word
    glitched = tmp_path / "glitch.csv"
    write_recording(glitched, rec)
    done = run("calibrate", "iron", glitched, "-o", tmp_path / "iron.json")
    assert done.returncode == 0, done.stderr
    assert "warning: sensor 's0': left out 1 reading(s) far off its sphere" in done.stderr
    assert "data row(s) 101 of" in done.stderr
    rec.raw[100, 0] = [1e200, 0.0, 0.0]  # no magnetometer reads this: the file is wrong
    write_recording(glitched, rec)
    start = time.perf_counter()
    one_line_error(run("calibrate", "iron", glitched, "-o", tmp_path / "iron2.json"),
                   str(glitched), "line 102, column 's0_x'", "beyond ±100000")
    assert time.perf_counter() - start < 30
    one_line_error(run("calibrate", "iron", glove["figure8"], "-o", tmp_path / "i3.json",
                       "--min-coverage", "-0.5"), "--min-coverage", "from 0 to 1")


def test_names_are_checked_before_the_files_that_use_them(glove: dict[str, Path],
                                                          tmp_path: Path) -> None:
    one_line_error(run("estimate", glove["test"], "--rig", glove["rig"], "--iron",
                       glove["figure8.iron"], "--sensors", "s9", "-o", tmp_path / "p.csv"),
                   "--sensors", "unknown sensor id 's9'")


def test_a_model_that_does_not_fit_warns_and_names_the_iron(glove: dict[str, Path],
                                                            tmp_path: Path) -> None:
    right = run("estimate", glove["test"], "--rig", glove["rig"], "--iron", glove["figure8.iron"],
                "-o", tmp_path / "right.csv")
    assert right.returncode == 0 and "warning" not in right.stderr, right.stderr
    wrong = run("estimate", glove["test"], "--rig", glove["rig"], "--iron", glove["other8.iron"],
                "-o", tmp_path / "wrong.csv")
    assert wrong.returncode == 0, wrong.stderr
    warnings = [line for line in wrong.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1, wrong.stderr
    assert "does not fit" in warnings[0] and str(glove["other8.iron"]) in warnings[0]
    assert "RuntimeWarning" not in wrong.stderr


def test_a_large_file_shows_progress_while_it_is_read(glove: dict[str, Path],
                                                      tmp_path: Path) -> None:
    rec = read_recording(glove["figure8"])
    reps = 60  # about 6 MB: above the 5 MB from which reading shows a bar
    rec.t = np.concatenate([rec.t + i * (rec.t[-1] + rec.t[1]) for i in range(reps)])
    rec.raw = np.concatenate([rec.raw] * reps)
    big = tmp_path / "big.csv"
    write_recording(big, rec)
    assert big.stat().st_size > 5_000_000
    done = subprocess.run([*MAGHAND, "calibrate", "iron", str(big), "-o", str(tmp_path / "i.json")],
                          capture_output=True, text=True, timeout=300,
                          env={"PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    assert re.search(r"reading big\.csv: +[1-9][0-9]*%", done.stderr), done.stderr  # it moved


def test_a_fit_without_iron_says_so_first(glove: dict[str, Path], tmp_path: Path) -> None:
    """A gesture with 40 µT of hard iron, no --iron: the message leads with the missing iron,
    not with the fingers."""
    gesture = tmp_path / "gesture.csv"
    done = run("simulate", "--rig", glove["rig"], "--motion", "gesture", "-o", gesture,
               "--hard-iron-ut", "40", "--soft-iron", "0.03", "--earth-field-ut", "48",
               "--noise-ut", "0.5", "--seed", "1")
    assert done.returncode == 0, done.stderr
    without = run("calibrate", "fit", gesture, "--rig", glove["rig"], "-o", tmp_path / "f.json")
    one_line_error(without, f"{gesture}: no --iron was given", "calibrate iron")
    with_iron = run("calibrate", "fit", gesture, "--rig", glove["rig"], "--iron",
                    glove["figure8.iron"], "-o", tmp_path / "f.json")
    assert with_iron.returncode == 0, with_iron.stderr


def test_the_frames_status_says_misfit_too(glove: dict[str, Path]) -> None:
    rig = load_rig(glove["rig"])
    rec = read_recording(glove["test"], rig)
    for iron, expect in (("figure8.iron", False), ("other8.iron", True)):
        result = estimate_recording(rig, rec, EstimateOptions(),
                                    iron=load_iron(glove[iron], rig.sensor_ids))
        share = float(np.mean(result.status == FrameStatus.MISFIT))
        assert (share > 0.5) if expect else (share == 0.0), (iron, share)
        assert result.misfit_culprit == ("offsets" if expect else "")
        assert np.all(result.status[result.misfit] == FrameStatus.MISFIT)


def test_a_ctrl_c_after_the_command_is_done_changes_nothing() -> None:
    """A Ctrl-C while the interpreter shuts down (here: waiting for a thread) neither prints a
    traceback nor turns the command's status into a kill by SIGINT."""
    script = ("import os, signal, threading, time\n"
              "from estimator.cli import exit_with\n"
              "threading.Thread(target=time.sleep, args=(0.5,)).start()\n"
              "threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT)).start()\n"
              "exit_with(0)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 0 and "KeyboardInterrupt" not in done.stderr, done.stderr
