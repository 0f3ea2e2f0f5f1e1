"""Shared pieces of the subcommands: list options, progress bars."""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Iterator

from tqdm import tqdm

from estimator.io.recording import Recording, read_recording
from estimator.rig import Rig
from estimator.solver.sequence import Progress

#: Recordings longer than this many frames show a progress bar on stderr.
PROGRESS_MIN_FRAMES = 2000
#: Files larger than this many bytes show a progress bar while they are read.
PROGRESS_MIN_BYTES = 5_000_000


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


def read_with_progress(path: str, rig: Rig | None, quiet: bool) -> Recording:
    """read_recording, with a bar on stderr while a large file is read."""
    try:
        size = os.path.getsize(path)
    except OSError:
        size = 0  # read_recording names the problem
    if quiet or size < PROGRESS_MIN_BYTES or os.environ.get("MAGHAND_NO_PROGRESS"):
        return read_recording(path, rig)
    with tqdm(total=size, desc=f"reading {os.path.basename(path)}", unit="B", unit_scale=True,
              leave=False, dynamic_ncols=True) as bar:

        def update(characters: int) -> None:
            bar.update(characters)

        recording = read_recording(path, rig, update)
        bar.refresh()  # a read shorter than the bar's redraw interval still shows it finished
        return recording
