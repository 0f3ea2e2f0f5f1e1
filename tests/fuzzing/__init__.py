"""The invariant of issue 12, "bad input never costs data", as checks that the Hypothesis
tests (tests/estimator/test_fuzz_readers.py) and the coverage-guided fuzzer (bench/fuzz.py)
share, with the valid seed files both start from.

For every input, a reader returns a sound result or raises InputError whose message starts
with the file's path; the command line exits 0 with complete outputs or exits 2 with one line
naming the file or option. Neither raises anything else, hangs, changes an input file or
leaves a partial output behind. A check returns a Violation (what broke, and where) instead
of raising, so that a fuzzer can count and keep going.

The package has a module a concern: base (Hang, time_limit, Violation), seeds (the valid
files), strategies (the Hypothesis strategies that damage them), readers (check_reader),
cli (COMMANDS, check_cli, run_command) and isolation (a forked child with a memory cap).
This module re-exports their public names: `from tests import fuzzing` and
`from tests.fuzzing import ...` see one namespace.
"""

from tests.fuzzing.base import (
    ROOT,
    Hang,
    Violation,
    environment,
    exception_violation,
    innermost_frame,
    time_limit,
)
from tests.fuzzing.cli import (
    CLI_LIMIT_S,
    COMMANDS,
    OUTPUT_CHECKS,
    OUTPUT_OPTIONS,
    SHORT_OPTIONS,
    Command,
    Outputs,
    check_cli,
    command_argv,
    run_command,
)
from tests.fuzzing.isolation import isolated
from tests.fuzzing.readers import READ_LIMIT_S, READER_SEEDS, READERS, check_reader, result_problem
from tests.fuzzing.seeds import (
    FINGER_NAMES,
    SENSOR_IDS,
    SLOT_NAMES,
    csv_text,
    json_bytes,
    seed_files,
    seed_fit,
    seed_iron,
    seed_pose_table,
    seed_rig,
    seed_table,
    simulated_takes,
    write_workspace,
)
from tests.fuzzing.strategies import (
    BOM,
    CELL_TOKENS,
    CELLS,
    HUGE,
    JSON_TOKENS,
    KEYS,
    RAW_JSON_VALUES,
    byte_damage,
    mutated_csv,
    mutated_json,
    slots_of,
    with_raw,
)

__all__ = ["BOM", "CELLS", "CELL_TOKENS", "CLI_LIMIT_S", "COMMANDS", "FINGER_NAMES", "HUGE", "JSON_TOKENS",
           "KEYS", "OUTPUT_CHECKS", "OUTPUT_OPTIONS", "RAW_JSON_VALUES", "READERS", "READER_SEEDS",
           "READ_LIMIT_S", "ROOT", "SENSOR_IDS", "SHORT_OPTIONS", "SLOT_NAMES", "Command", "Hang", "Outputs",
           "Violation", "byte_damage", "check_cli", "check_reader", "command_argv", "csv_text", "environment",
           "exception_violation", "innermost_frame", "isolated", "json_bytes", "mutated_csv", "mutated_json",
           "result_problem", "run_command", "seed_files", "seed_fit", "seed_iron", "seed_pose_table",
           "seed_rig", "seed_table", "simulated_takes", "slots_of", "time_limit", "with_raw",
           "write_workspace"]
