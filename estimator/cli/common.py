"""Shared pieces of the subcommands: list options, progress bars."""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Iterator

from tqdm import tqdm

from estimator.solver.sequence import Progress

#: Recordings longer than this many frames show a progress bar on stderr.
PROGRESS_MIN_FRAMES = 2000


def name_list(text: str) -> list[str]:
    """'index,middle' → ['index', 'middle'] for argparse."""
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


@contextlib.contextmanager
def progress_bar(total: int, label: str, quiet: bool) -> Iterator[Progress | None]:
    """A tqdm bar on stderr for long jobs; yields its update function, or None."""
    if quiet or total < PROGRESS_MIN_FRAMES or os.environ.get("MAGHAND_NO_PROGRESS"):
        yield None
        return
    with tqdm(total=total, desc=label, unit="frame", leave=False, dynamic_ncols=True) as bar:

        def update(frames: int) -> None:
            bar.update(frames)

        yield update
