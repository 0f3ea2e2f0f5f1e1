"""Independent compiled work side by side: the solver, tracker and model release the GIL, so
plain threads share the cores. A Runner maps a function over items and returns the results in
the items' order, so what is computed does not depend on the number of threads."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")

#: threads per runner (1: none are started)
DEFAULT_WORKERS = max(1, min(4, os.cpu_count() or 1))
WORKERS = DEFAULT_WORKERS


class Runner(Protocol):
    """map(fn, items) → the results in the items' order."""

    def __call__(self, fn: Callable[[T], R], items: Sequence[T]) -> list[R]: ...


class _Threads:
    def __init__(self, pool: ThreadPoolExecutor) -> None:
        self.pool = pool

    def __call__(self, fn: Callable[[T], R], items: Sequence[T]) -> list[R]:
        return list(self.pool.map(fn, items))


def serial(fn: Callable[[T], R], items: Sequence[T]) -> list[R]:
    """A Runner on the calling thread (live use: one session, one core)."""
    return [fn(item) for item in items]


@contextmanager
def runner() -> Iterator[Runner]:
    """A Runner over WORKERS threads (no thread with one)."""
    if WORKERS == 1:
        yield serial
        return
    with ThreadPoolExecutor(WORKERS) as pool:
        yield _Threads(pool)
