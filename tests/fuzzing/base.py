"""What every check of tests/fuzzing shares: the wall-time limit (Hang, time_limit), a
temporary environment, and Violation, the broken promise a check returns instead of raising
(with the innermost project frame that tells distinct failures apart)."""

from __future__ import annotations

import contextlib
import os
import signal
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType, TracebackType

ROOT = Path(__file__).resolve().parents[2]


class Hang(BaseException):
    """Raised by time_limit; a BaseException so that no `except Exception` swallows it."""


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise Hang in the main thread after `seconds` of wall time (SIGALRM)."""

    def alarm(signum: int, frame: FrameType | None) -> None:
        raise Hang(f"still running after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def environment(**values: str) -> Iterator[None]:
    """Set environment variables for the block only."""
    before = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in before.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@dataclass(frozen=True)
class Violation:
    """One broken promise: which target, what kind, the details, and the innermost project
    frame (or the message's shape) that tells distinct failures apart."""

    target: str
    kind: str  # exception, hang, slow, message, exit code, changed input, partial output, ...
    detail: str
    where: str = ""

    @property
    def key(self) -> str:
        """Same key, same failure: for counting distinct findings."""
        return f"{self.target}|{self.kind}|{self.where}"

    def __str__(self) -> str:
        at = f" at {self.where}" if self.where else ""
        return f"[{self.target}] {self.kind}{at}: {self.detail}"


def innermost_frame(tb: TracebackType | None) -> str:
    """'estimator/x.py:12 func' of the deepest traceback frame inside this project."""
    where = ""
    for frame in traceback.extract_tb(tb):
        path = Path(frame.filename)
        if ROOT in path.parents and "tests" not in path.relative_to(ROOT).parts[:1]:
            where = f"{path.relative_to(ROOT)}:{frame.lineno} {frame.name}"
    return where


def exception_violation(target: str, exc: BaseException) -> Violation:
    detail = f"{type(exc).__name__}: {str(exc)[:300]}"
    where = f"{type(exc).__name__} {innermost_frame(exc.__traceback__)}"
    return Violation(target, "exception", detail, where)
