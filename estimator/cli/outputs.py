"""The files a command writes: checked before any work, complete or not there at all.

Each output is checked up front — its folder exists, it is not a folder, it is neither one of
the command's inputs nor another of its outputs — then written to a temporary file beside it
and renamed into place only once the whole command has succeeded. A failure or Ctrl-C on the
way removes the temporary files: a failed command leaves nothing new behind, and a file that
was there before is replaced only by a complete one.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType

from estimator.errors import InputError


def _same(a: Path, b: Path) -> bool:
    """The same file: the same resolved path, or (both existing) the same inode."""
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


class Outputs:
    """A context manager: `add` each output (it returns the temporary path to write to); on a
    clean exit every temporary file is renamed to its output, on any exception removed.
    inputs: option → path of every file the command reads (None: not given)."""

    def __init__(self, inputs: dict[str, str | None]) -> None:
        self.inputs = {option: Path(p) for option, p in inputs.items() if p}
        self.pending: list[tuple[Path, Path]] = []  # (temporary, final)

    def add(self, path: str, what: str, option: str) -> Path:
        try:
            return self._add(Path(path), what, option)
        except OSError as exc:  # a name too long, a folder not searchable
            shown = path if len(path) <= 60 else path[:57] + "..."
            raise InputError(option, f"cannot write the {what} '{shown}' ({exc.strerror})"
                             ) from None

    def _add(self, out: Path, what: str, option: str) -> Path:
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir():
            raise InputError(str(out), f"cannot write the {what}: folder '{parent}' does not "
                             "exist")
        if out.is_dir():
            raise InputError(str(out), f"cannot write the {what}: it is a folder")
        for given, source in self.inputs.items():
            if _same(out, source):
                raise InputError(option, f"the {what} '{out}' is the file given as {given}: "
                                 "an output never replaces one of the command's inputs")
        for _, other in self.pending:
            if _same(out, other):
                raise InputError(option, f"'{out}' is named for two outputs")
        # beside the output (a rename stays on one file system), its name within NAME_MAX
        temporary = out.with_name(f".{out.name[:200]}.{os.getpid()}.partial")
        self.pending.append((temporary, out))
        return temporary

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 trace: TracebackType | None) -> None:
        if kind is None:
            for temporary, final in self.pending:
                os.replace(temporary, final)
        else:
            for temporary, _ in self.pending:
                temporary.unlink(missing_ok=True)
        self.pending = []
