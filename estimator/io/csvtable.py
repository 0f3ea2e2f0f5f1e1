"""A strict numeric CSV reader: header row, numbers or empty cells, clear errors."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import TextIO

import numpy as np
from numpy.typing import NDArray

from estimator.errors import InputError

FloatArray = NDArray[np.float64]
#: Columns of the server's session exports that hold text (the frame's UTC time, its status):
#: the pose and recording readers leave them out (their values read as NaN).
TEXT_COLUMNS = ("utc", "status")


def read_table(path: str | Path, required: list[str],
               max_abs: Callable[[str], float] | None = None,
               why: str = "", progress: Callable[[int], None] | None = None,
               text: Collection[str] = ()) -> tuple[list[str], FloatArray]:
    """Header and values (rows × columns, NaN for empty cells) of a numeric CSV file.

    Every column named in `required` must be present; cells must be numbers or empty, and no
    larger in magnitude than max_abs(column name) when given (`why` says why, in the message).
    A UTF-8 byte-order mark (Excel's "CSV UTF-8") is accepted. `progress` is told the
    characters of every line read. Columns named in `text` are not parsed (NaN).
    """
    source = str(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            rows = list(csv.reader(handle if progress is None else _told(handle, progress)))
    except OSError as exc:
        raise InputError(source, f"cannot read file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise InputError(source, f"not a UTF-8 text file (byte {exc.start}): a CSV file is "
                         "text") from None
    except csv.Error as exc:
        raise InputError(source, f"not a readable CSV text file ({exc})") from None
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise InputError(source, "empty file: expected a header row")
    if len(rows[0]) == 1 and ";" in rows[0][0]:
        raise InputError(source, "line 1: one column, with ';' in it: the columns are "
                         "separated by ',' (save as comma-separated CSV, not with ';')")
    header = [cell.strip() for cell in rows[0]]
    broken = next((name for name in header if "\n" in name or "\r" in name), None)
    if broken is not None:
        raise InputError(source, f"line 1: a column name holds a line break "
                         f"({broken.splitlines()[0][:40]!r}...)")
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise InputError(source, f"line 1: column '{name}' appears twice")
        seen.add(name)
    missing = [name for name in required if name not in seen]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise InputError(source, f"line 1: missing column '{missing[0]}'{more}")
    width = len(header)
    limits = [math.inf if max_abs is None else max_abs(name) for name in header]
    parsed = [name not in text for name in header]
    data = [(number, row) for number, row in enumerate(rows[1:], start=2)
            if row and not (len(row) == 1 and not row[0].strip())]  # blank lines skipped
    if not data:
        raise InputError(source, "no data rows after the header")
    values = np.full((len(data), width), np.nan)
    for out, (number, row) in zip(values, data, strict=True):
        if len(row) != width:
            raise InputError(source, f"line {number}: {len(row)} cells, the header has {width}")
        for col, cell in enumerate(row):
            cell_text = cell.strip()
            if not cell_text or not parsed[col]:
                continue
            try:
                value = float(cell_text)
            except ValueError:
                raise InputError(source, f"line {number}, column '{header[col]}': "
                                 f"{cell_text!r} is not a number") from None
            if not math.isfinite(value):
                raise InputError(source, f"line {number}, column '{header[col]}': "
                                 f"{cell_text!r} is not a finite number")
            if limits[col] < abs(value):
                raise InputError(source, f"line {number}, column '{header[col]}': {cell_text} is "
                                 f"beyond ±{limits[col]:g}{why}")
            out[col] = value
    return header, values


def _told(lines: TextIO, progress: Callable[[int], None]) -> Iterator[str]:
    """The lines of a text file, telling `progress` the length of each."""
    for line in lines:
        progress(len(line))
        yield line


def check_time(source: str, t: FloatArray) -> None:
    """t must be present in every row and strictly increasing."""
    bad = np.flatnonzero(np.isnan(t))
    if bad.size:
        raise InputError(source, f"data row {bad[0] + 1}: column 't' is empty")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        raise InputError(source, f"data row {bad[0] + 2}: t = {t[bad[0] + 1]:g} does not "
                         f"increase (previous {t[bad[0]]:g})")


def format_cell(value: float, digits: int) -> str:
    return "" if math.isnan(value) else f"{value:.{digits}f}"


def write_table(path: str | Path, header: list[str], values: FloatArray,
                digits: list[int]) -> None:
    """Write a numeric table; NaN becomes an empty cell."""
    with open(path, "w", encoding="utf-8", newline="") as handle:
        write_rows(handle, header, values, digits)


def write_rows(handle: TextIO, header: list[str], values: FloatArray, digits: list[int]) -> None:
    """Write a numeric table to an open text stream (a file, io.StringIO); NaN = empty cell."""
    handle.write(",".join(header) + "\n")
    for row in values:
        handle.write(",".join(format_cell(float(v), d) for v, d in zip(row, digits, strict=True))
                     + "\n")
