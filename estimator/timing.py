"""Wall time per named stage of a pipeline run, for benchmarks (bench/stages.py).

Off unless a `Timings` is active in the calling context: `stage` then costs one context-variable
lookup. Stages may nest; each records its own wall time, and the same name adds up.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar, Token

_ACTIVE: ContextVar[Timings | None] = ContextVar("maghand_timings", default=None)


class Timings:
    """Seconds and runs per stage name, in the order the stages first ran;
    `with Timings() as t:`."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.runs: dict[str, int] = {}
        self._token: Token[Timings | None] | None = None

    def __enter__(self) -> Timings:
        self._token = _ACTIVE.set(self)
        return self

    def __exit__(self, *exc: object) -> None:
        assert self._token is not None
        _ACTIVE.reset(self._token)
        self._token = None

    def add(self, name: str, seconds: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds
        self.runs[name] = self.runs.get(name, 0) + 1


@contextmanager
def stage(name: str) -> Iterator[None]:
    """Time the block under `name` when a Timings is active."""
    timings = _ACTIVE.get()
    if timings is None:
        yield
        return
    start = time.perf_counter()
    try:
        yield
    finally:
        timings.add(name, time.perf_counter() - start)
