"""The `maghand` command line's parser and runner (estimator.cli imports it when run).

Bad input ends with a one-line message naming the file and the problem, and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

import numpy as np

from estimator import __version__
from estimator.cli import EXIT_BAD_INPUT, EXIT_INTERRUPTED
from estimator.cli import calibrate as calibrate_cmd
from estimator.cli import estimate as estimate_cmd
from estimator.cli import simulate as simulate_cmd
from estimator.errors import InputError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="maghand", description="MagHand: finger joint angles from fingertip magnets.")
    parser.add_argument("--version", action="version", version=f"maghand {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    simulate_cmd.add_parser(sub)
    calibrate_cmd.add_parser(sub)
    estimate_cmd.add_parser(sub)
    return parser


def run(argv: Sequence[str] | None = None, parser: argparse.ArgumentParser | None = None) -> int:
    """Run a command; `parser` lets a front end (the server's `maghand`) add its own."""
    parser = parser or build_parser()
    args = parser.parse_args(argv)
    try:
        # what the user reads is the summary and the warnings written for them, not numpy's
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            code: int = args.run(args)
    except InputError as exc:
        print(f"maghand: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("maghand: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return code
