"""Property-based fuzzing of every reader and of the command line (issue 12: bad input never
costs data).

Valid files of every kind (tests/fuzzing/seeds.py) are mutated the ways real files go wrong:
wrong types, missing keys, huge, NaN, infinite and negative numbers, unicode, a BOM, semicolons,
truncated lines, binary bytes, deep nesting. Each reader must return a sound result or raise
InputError naming the file, quickly and without touching it; each command must exit 0 with
complete outputs or exit 2 with one line naming the file or option, and leave its inputs
as they were and no partial output behind. Commands run in a forked child with a memory cap,
so that an input that makes them allocate without bound fails the test instead of the
machine. The examples are derandomized: a failure here reproduces on every run.
"""

from __future__ import annotations

import tempfile
import tracemalloc
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from estimator.io.csvtable import read_table
from tests import fuzzing
from tests.fuzzing import (
    COMMANDS,
    HUGE,
    RAW_JSON_VALUES,
    READER_SEEDS,
    Violation,
    byte_damage,
    check_reader,
    isolated,
    mutated_csv,
    mutated_json,
    run_command,
    with_raw,
)
from tests.tiers import examples

#: Readers take milliseconds an example; commands up to a few tenths of a second.
READER_SETTINGS = settings(max_examples=examples(120), deadline=None, derandomize=True,
                           suppress_health_check=[HealthCheck.too_slow,
                                                  HealthCheck.data_too_large])
CLI_SETTINGS = settings(max_examples=examples(20), deadline=None, derandomize=True,
                        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def scratch() -> Iterator[Path]:
    """A folder for the readers' input files (module-scoped: Hypothesis reruns the test)."""
    with tempfile.TemporaryDirectory(prefix="maghand-fuzz-") as name:
        yield Path(name)


def _check(name: str, scratch: Path, data: bytes) -> None:
    path = scratch / ("input.json" if name.startswith(("load", "read_json")) else "input.csv")
    path.write_bytes(data)
    violation = check_reader(name, path)
    assert violation is None, str(violation)


# --- the readers -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(READER_SEEDS))
def test_seeds_are_read(name: str, scratch: Path) -> None:
    """The strategies start from files the readers accept."""
    _check(name, scratch, READER_SEEDS[name]())


@READER_SETTINGS
@given(data=mutated_csv(fuzzing.seed_table()))
@example(data=b"t," + ",".join(f"c{i}" for i in range(300)).encode() + b"\n0" + b",1" * 300
         + b"\n\xff\n")
@example(data=b't,"a\nb"\n0,x\n')  # a header cell quoted across lines: still a one-line message
def test_read_table(scratch: Path, data: bytes) -> None:
    _check("read_table", scratch, data)


@READER_SETTINGS
@given(data=mutated_csv(fuzzing.seed_table()))
@example(data=b"t,a_x,a_y,a_z,qw,qx,qy,qz\n0,1,2,3,1e200,0,0,0\n")
def test_read_recording(scratch: Path, data: bytes) -> None:
    _check("read_recording", scratch, data)


@READER_SETTINGS
@given(data=mutated_csv(fuzzing.seed_table()))
def test_read_recording_with_rig(scratch: Path, data: bytes) -> None:
    _check("read_recording_rig", scratch, data)


@READER_SETTINGS
@given(data=mutated_csv(fuzzing.seed_pose_table()))
def test_read_poses(scratch: Path, data: bytes) -> None:
    _check("read_poses", scratch, data)


@READER_SETTINGS
@given(data=mutated_json(fuzzing.seed_rig()))
@example(data=b"\xff\xfe{}")
@example(data=b"[" * 5000)
@example(data=with_raw(fuzzing.seed_rig(), ("sensors", 0, "position_mm", 0), HUGE))
@example(data=with_raw(fuzzing.seed_rig(), ("id",), "NaN"))  # an extra key is written back
@example(data=with_raw(fuzzing.seed_rig(), ("id",), HUGE))
def test_load_rig(scratch: Path, data: bytes) -> None:
    _check("load_rig", scratch, data)


@READER_SETTINGS
@given(data=mutated_json(fuzzing.seed_iron()))
@example(data=with_raw(fuzzing.seed_iron(), ("sensors", "s0", "offset_uT", 0), HUGE))
@example(data=with_raw(fuzzing.seed_iron(), ("field_uT",), HUGE))
def test_load_iron(scratch: Path, data: bytes) -> None:
    _check("load_iron", scratch, data)


@READER_SETTINGS
@given(data=mutated_json(fuzzing.seed_fit()))
@example(data=with_raw(fuzzing.seed_fit(), ("background_H_uT", 0), HUGE))
@example(data=with_raw(fuzzing.seed_fit(), ("sensors", "s1", "background_uT"), "[" * 3000 + "]" * 3000))
def test_load_fit(scratch: Path, data: bytes) -> None:
    _check("load_fit", scratch, data)


@READER_SETTINGS
@given(data=st.binary(max_size=200)
       | RAW_JSON_VALUES.map(lambda text: text.encode("utf-8", "surrogatepass")))
@example(data=b"9" * 5000)
def test_read_json(scratch: Path, data: bytes) -> None:
    _check("read_json", scratch, data)


@READER_SETTINGS
@given(quaternion=st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=4,
                           max_size=4))
def test_recording_quaternions_come_out_unit_or_are_refused(scratch: Path,
                                                            quaternion: list[float]) -> None:
    """Any finite quaternion cells: the reader refuses them or returns a unit quaternion."""
    rows = [["t", "a_x", "a_y", "a_z", "qw", "qx", "qy", "qz"],
            ["0", "1", "2", "3", *map(repr, quaternion)]]
    _check("read_recording", scratch, fuzzing.csv_text(rows).encode())


@settings(max_examples=examples(25), deadline=None, derandomize=True)
@given(columns=st.integers(min_value=1, max_value=400),
       blank_lines=st.integers(min_value=0, max_value=4000))
@example(columns=400, blank_lines=4000)
def test_read_table_memory_follows_the_file_size(scratch: Path, columns: int,
                                                 blank_lines: int) -> None:
    """Reading takes memory in proportion to the file, whatever its shape: a header of many
    columns over many blank lines is a small file and must not become a large array (at a
    few MB, that is an out-of-memory crash)."""
    header = ",".join(["t", *[f"c{i}" for i in range(columns)]])
    path = scratch / "wide.csv"
    path.write_text(header + "\n" + "0" + ",1" * columns + "\n" + "\n" * blank_lines)
    tracemalloc.start()
    try:
        read_table(path, ["t"])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    size = path.stat().st_size
    assert peak < 200 * size + (1 << 20), f"{peak / 1e6:.1f} MB to read a {size / 1e3:.1f} kB file"


# --- the command line ------------------------------------------------------------------------

#: The input slots each command reads; the JSON ones and their seeds.
COMMAND_INPUTS = {"estimate": ["rec", "rig", "iron", "fit"], "calibrate_iron": ["figure8", "rig"],
                  "calibrate_fit": ["gesture", "rig"], "simulate": ["rig"]}
JSON_SLOTS = {"rig": fuzzing.seed_rig, "iron": fuzzing.seed_iron, "fit": fuzzing.seed_fit}


def _table(slot: str) -> list[list[str]]:
    """A few rows of a simulated take as cells (long files make every example slow)."""
    lines = fuzzing.seed_files()[slot].decode().splitlines()
    head = 8 if slot == "rec" else len(lines)
    return [line.split(",") for line in lines[:head]]


def _run(command: str, overrides: dict[str, bytes] | None = None,
         extra: list[str] | None = None, outputs: dict[str, str] | None = None) -> Violation | None:
    """One command in a fresh workspace, isolated; `outputs` maps an output to an input slot
    (the output is then that file), to another output's placeholder (both the same file) or
    to 'missing' (a folder that does not exist)."""
    with tempfile.TemporaryDirectory(prefix="maghand-cli-") as name:
        folder = Path(name)
        files = fuzzing.write_workspace(folder, overrides)
        paths = {}
        for placeholder, slot in (outputs or {}).items():
            if slot == "missing":
                paths[placeholder] = folder / "nowhere" / "out.file"
            elif slot in files:
                paths[placeholder] = files[slot]
            else:  # another output of the same command
                paths[placeholder] = Path(fuzzing.command_argv(folder, files, [f"{{{slot}}}"])[0])
        limit = COMMANDS[command].limit_s
        return isolated(lambda: run_command(command, folder, files, extra, paths or None),
                        command, limit)


@CLI_SETTINGS
@given(data=st.data(), command=st.sampled_from(["estimate", "calibrate_iron", "simulate"]))
def test_cli_on_mutated_input_files(data: st.DataObject, command: str) -> None:
    slot = data.draw(st.sampled_from(COMMAND_INPUTS[command]), label="slot")
    if slot in JSON_SLOTS:
        content = data.draw(mutated_json(JSON_SLOTS[slot]()), label="content")
    else:
        content = data.draw(mutated_csv(_table(slot)), label="content")
    violation = _run(command, {slot: content})
    assert violation is None, str(violation)


@settings(CLI_SETTINGS, max_examples=examples(3))
@given(data=st.data())
def test_cli_calibrate_fit_on_mutated_input_files(data: st.DataObject) -> None:
    """Fewer examples, and the thesis method: a gesture that is still valid takes a second or
    two to self-calibrate (bench/fuzz.py fuzzes that one)."""
    slot = data.draw(st.sampled_from(["rig", "gesture"]), label="slot")
    if slot == "rig":
        content = data.draw(mutated_json(fuzzing.seed_rig()), label="content")
    else:
        content = data.draw(byte_damage(fuzzing.seed_files()["gesture"]), label="content")
    violation = _run("calibrate_fit", {slot: content}, extra=["--method", "thesis"])
    assert violation is None, str(violation)


VALUES = st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e-9", "1e9", "1e300", "x", "",
                         "index,index", "s0,s9", ","]) | st.text(max_size=6)
SIMULATE_OPTIONS = ["--duration", "--rate", "--noise-ut", "--quantisation-ut", "--hard-iron-ut",
                    "--soft-iron", "--earth-field-ut", "--turning-deg", "--caliper-error-mm",
                    "--sensor-error-mm", "--magnet-offset-mm", "--remanence-scale", "--dropout",
                    "--seed"]
ESTIMATE_OPTIONS = ["--noise-ut", "--accel-psd", "--abd-prior-deg", "--fingers", "--sensors"]


def _check_option(command: str, option: str, value: str) -> None:
    violation = _run(command, extra=[option, value])
    assert violation is None, str(violation)


@CLI_SETTINGS
@given(option=st.sampled_from(SIMULATE_OPTIONS), value=VALUES)
@example(option="--duration", value="1e9")
@example(option="--rate", value="1e9")
@example(option="--rate", value="inf")
@example(option="-o", value="x" * 300)  # a name longer than the file system takes
def test_cli_simulate_on_bad_option_values(option: str, value: str) -> None:
    _check_option("simulate", option, value)


@CLI_SETTINGS
@given(option=st.sampled_from(ESTIMATE_OPTIONS), value=VALUES)
@example(option="--noise-ut", value="1e300")
def test_cli_estimate_on_bad_option_values(option: str, value: str) -> None:
    _check_option("estimate", option, value)


@settings(CLI_SETTINGS, max_examples=examples(8))
@given(value=VALUES)
def test_cli_calibrate_iron_on_bad_option_values(value: str) -> None:
    _check_option("calibrate_iron", "--min-coverage", value)


#: Each command's output placeholders (tests/fuzzing.COMMANDS).
OUTPUT_NAMES = {name: sorted(command.outputs) for name, command in COMMANDS.items()
                if name != "calibrate_fit"}


@CLI_SETTINGS
@given(data=st.data(), command=st.sampled_from(sorted(OUTPUT_NAMES)))
def test_cli_outputs_never_overwrite_inputs_or_stay_half_written(data: st.DataObject,
                                                                 command: str) -> None:
    """An output named as one of the command's own input files, as another of its outputs, or
    in a folder that does not exist: exit 2 with the inputs untouched and no other output
    left behind (or exit 0 with every output complete)."""
    output = data.draw(st.sampled_from(OUTPUT_NAMES[command]), label="output")
    others = [o for o in OUTPUT_NAMES[command] if o != output]
    onto = data.draw(st.sampled_from([*COMMAND_INPUTS[command], *others, "missing"]), label="onto")
    violation = _run(command, outputs={output: onto})
    assert violation is None, str(violation)
