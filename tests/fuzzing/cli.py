"""The command line: the commands the fuzzers run (COMMANDS) and check_cli, the invariant
for one run of `maghand`: exit 0 with complete outputs, or exit 2 with one line naming the
file or option; nothing else raised, no hang, no input changed, no partial output left."""

from __future__ import annotations

import contextlib
import hashlib
import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from estimator.calibration.gesture import load_fit
from estimator.calibration.iron import load_iron
from estimator.cli import main as cli_main
from estimator.io import read_poses, read_recording
from estimator.rig import load_rig
from tests.fuzzing.base import Hang, Violation, environment, exception_violation, time_limit
from tests.fuzzing.seeds import SENSOR_IDS

#: A command gets this long on the fuzzers' small inputs (estimate ≈ 0.1 s, calibrate fit ≈ 2 s).
CLI_LIMIT_S = 20.0


#: placeholder → (path, kind) of a command's outputs
Outputs = dict[str, tuple[Path, str]]


@dataclass(frozen=True)
class Command:
    """An argv template ({slot} = a workspace file, {out}... = an output) and how to check
    each output of a successful run."""

    argv: tuple[str, ...]
    outputs: dict[str, str]  # placeholder → kind (poses, recording, truth, iron, fit, rig)
    limit_s: float = CLI_LIMIT_S


COMMANDS: dict[str, Command] = {
    "estimate": Command(("estimate", "{rec}", "--rig", "{rig}", "--iron", "{iron}", "--fit",
                         "{fit}", "-o", "{out}", "--quiet"), {"out": "poses"}),
    "calibrate_iron": Command(("calibrate", "iron", "{figure8}", "--rig", "{rig}", "-o", "{out}",
                               "--min-coverage", "0", "--quiet"), {"out": "iron"}),
    "calibrate_fit": Command(("calibrate", "fit", "{gesture}", "--rig", "{rig}", "-o", "{out}",
                              "--quiet"), {"out": "fit"}),
    "simulate": Command(("simulate", "--rig", "{rig}", "--duration", "0.2", "-o", "{out}",
                         "--truth", "{truth}", "--measured-rig", "{measured}", "--true-iron",
                         "{true_iron}"),
                        {"out": "recording", "truth": "truth", "measured": "rig",
                         "true_iron": "iron"}),
}


def command_argv(folder: Path, files: dict[str, Path], template: tuple[str, ...] | list[str],
                 extra: list[str] | None = None,
                 outputs: dict[str, Path] | None = None) -> list[str]:
    """Fill a template: {slot} → a workspace file, any other {name} → folder/out-name (or the
    path given in `outputs`)."""
    argv = []
    for token in [*template, *(extra or [])]:
        if token.startswith("{") and token.endswith("}"):
            name = token[1:-1]
            if outputs and name in outputs:
                token = str(outputs[name])
            elif name in files:
                token = str(files[name])
            else:
                token = str(folder / f"out-{name}{'.json' if name in ('measured', 'true_iron') else '.csv'}")
        argv.append(token)
    return argv


def _snapshot(folder: Path) -> dict[str, str]:
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def check_cli(argv: list[str], folder: Path, outputs: Outputs | None = None,
              target: str = "cli", limit_s: float = CLI_LIMIT_S,
              rec_path: Path | None = None) -> Violation | None:
    """Run `maghand argv` in-process with every file it may touch inside `folder` and check
    the invariant. `outputs` (placeholder → (path, kind)) are checked for completeness after
    exit 0; without it only the rest of the invariant is checked. Files in `folder` before the
    run are inputs: none may change (unless argv names it only as an output), and after a
    failure no new file may remain. The command runs in `folder`, so that relative paths land
    there too."""
    before = _snapshot(folder)
    stderr = io.StringIO()
    argparse_exit = False
    try:
        with (time_limit(limit_s), environment(MAGHAND_NO_PROGRESS="1"), contextlib.chdir(folder),
              contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO())):
            code: object = cli_main(argv)
    except SystemExit as exc:  # argparse: usage and a message
        code, argparse_exit = exc.code, True
    except Hang as exc:
        return Violation(target, "hang", f"{exc}; argv {argv}")
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # any other exception is the bug looked for
        return exception_violation(target, exc)
    after = _snapshot(folder)
    changed = [p for p, digest in before.items()
               if after.get(p) != digest and not _named_only_as_output(p, argv)]
    if changed:
        return Violation(target, "changed input", f"{', '.join(changed)} changed (exit {code}); "
                         f"argv {argv}", _role(changed[0], argv))
    lines = stderr.getvalue().strip().split("\n")  # line breaks a terminal shows
    if code == 0:
        if argparse_exit or outputs is None:
            return None
        for name, (path, kind) in outputs.items():
            try:
                OUTPUT_CHECKS[kind](path, outputs, rec_path)
            except Exception as exc:  # an unreadable output is the finding
                return Violation(target, "incomplete output", f"exit 0 but {name} ({path}): "
                                 f"{type(exc).__name__}: {str(exc)[:200]}; argv {argv}", kind)
        return None
    if code != 2:
        return Violation(target, "exit code", f"exit {code!r}; stderr {lines[-3:]}; argv {argv}",
                         str(code))
    new = sorted(set(after) - set(before))
    if new:
        return Violation(target, "partial output", f"exit 2 left {', '.join(new)} behind "
                         f"(stderr {lines[-1:] if lines else []}); argv {argv}",
                         _role(new[0], argv))
    if argparse_exit:
        if not lines or not (lines[-1].startswith("maghand") and ": error: " in lines[-1]):
            return Violation(target, "message", f"argparse said {lines[-2:]}", "argparse")
        return None
    if len(lines) != 1 or not lines[0].startswith("maghand: error: "):
        return Violation(target, "message", f"stderr is not one 'maghand: error:' line: "
                         f"{lines[:4]}; argv {argv}", f"{len(lines)} lines")
    if not _names_file_or_option(lines[0], argv, folder):
        return Violation(target, "message", f"names no file or option: {lines[0]!r}; argv {argv}",
                         lines[0].split(": ")[2][:30] if lines[0].count(": ") > 1 else "")
    return None


#: Options whose value the command writes.
OUTPUT_OPTIONS = ("-o", "--output", "--truth", "--measured-rig", "--true-iron")


def _named_only_as_output(path: str, argv: list[str]) -> bool:
    """The file is given only as the value of output options: overwriting it was asked for."""
    named = [i for i, token in enumerate(argv)
             if token == path or any(token == f"{o}={path}" for o in OUTPUT_OPTIONS)]
    return bool(named) and all(argv[i] != path or (i and argv[i - 1] in OUTPUT_OPTIONS)
                               for i in named)


def _role(path: str, argv: list[str]) -> str:
    """The option that gave this path ('--rig'), or 'positional'/'derived'."""
    for i, token in enumerate(argv):
        if token == path:
            return argv[i - 1] if i and argv[i - 1].startswith("-") else "positional"
    return "derived"


#: the short options of the command line, with the long name its messages use
SHORT_OPTIONS = {"-o": "--output"}


def _names_file_or_option(line: str, argv: list[str], folder: Path) -> bool:
    text = line.removeprefix("maghand: error: ")
    if str(folder) in text:
        return True
    for token in argv:
        if token.startswith("--") and (token in text or token[2:].replace("-", "_") in text):
            return True
        if token and not token.startswith("-") and text.startswith(f"{token}: "):
            return True  # a file named as given, relative or not
        if token in SHORT_OPTIONS and text.startswith(f"{SHORT_OPTIONS[token]}: "):
            return True  # -o given, --output named
    return False


def _check_poses(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    """Complete poses: readable, one row per frame of the recording estimated."""
    poses = read_poses(path)
    if rec_path is not None and poses.t.size != read_recording(rec_path).n_frames:
        raise AssertionError(f"{poses.t.size} pose rows for "
                             f"{read_recording(rec_path).n_frames} frames")


def _check_recording(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    """A complete simulation: the recording and its true poses, frame for frame."""
    truth = outputs.get("truth", (path.with_name(path.stem + ".truth.csv"), "truth"))[0]
    rec, poses = read_recording(path), read_poses(truth)
    if rec.n_frames != poses.t.size:
        raise AssertionError(f"{rec.n_frames} frames, {poses.t.size} true poses")


def _check_truth(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    read_poses(path)


def _check_iron(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    load_iron(path)


def _check_fit(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    load_fit(path, SENSOR_IDS, [])


def _check_rig(path: Path, outputs: Outputs, rec_path: Path | None) -> None:
    load_rig(path)


OUTPUT_CHECKS: dict[str, Callable[[Path, Outputs, Path | None], None]] = {
    "poses": _check_poses, "recording": _check_recording, "truth": _check_truth,
    "iron": _check_iron, "fit": _check_fit, "rig": _check_rig,
}


def run_command(name: str, folder: Path, files: dict[str, Path], extra: list[str] | None = None,
                outputs: dict[str, Path] | None = None) -> Violation | None:
    """Run one of COMMANDS in a workspace (`files` from write_workspace) and check it."""
    command = COMMANDS[name]
    argv = command_argv(folder, files, command.argv, extra, outputs)
    filled = {}
    for placeholder, kind in command.outputs.items():
        path = (outputs or {}).get(placeholder) or Path(
            command_argv(folder, files, ["{" + placeholder + "}"])[0])
        filled[placeholder] = (path, kind)
    rec = files["rec"] if name == "estimate" else None
    if outputs and rec is not None and any(p == rec for p in outputs.values()):
        rec = None  # the output is the recording itself: only its readability is checked
    return check_cli(argv, folder, filled, name, command.limit_s, rec)
