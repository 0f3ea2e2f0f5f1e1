"""The `maghand` command line: simulate, calibrate, estimate (estimator.cli.app).

This package imports nothing heavy: numpy, SciPy and the compiled core take a second or two
to load, and a Ctrl-C in that time ends with "interrupted" and exit status 130 like one later,
not with a traceback.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from typing import NoReturn

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser, with every command."""
    from estimator.cli.app import build_parser as build
    return build()


def main(argv: Sequence[str] | None = None, parser: argparse.ArgumentParser | None = None) -> int:
    """Run a command; `parser` lets a front end (the server's `maghand`) add its own."""
    try:
        from estimator.cli.app import run
    except KeyboardInterrupt:
        print("maghand: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return run(argv, parser)


def exit_with(code: int) -> NoReturn:
    """End the process with a command's status. The command is done: a Ctrl-C from here on,
    while the interpreter shuts down, would otherwise end it killed by SIGINT (status -2)
    with its outputs complete."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(code)
