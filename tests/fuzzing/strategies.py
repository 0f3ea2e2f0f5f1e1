"""The Hypothesis strategies: valid files damaged the ways real files get damaged (values
replaced, keys and rows dropped or added, other separators and line endings, bytes cut short
or re-encoded), and the tokens bench/fuzz.py's structure-aware mutator draws from."""

from __future__ import annotations

import copy
import json
from typing import Any

from hypothesis import strategies as st

from tests.fuzzing.seeds import csv_text

#: JSON values that break readers: wrong types, extreme numbers, odd strings (plain lists:
#: bench/fuzz.py's structure-aware mutator draws from them too).
JSON_TOKENS = ["NaN", "Infinity", "-Infinity", "1e999", "-1e999", "1e308", "-1e308", "0", "-0", "-1",
               "-1e-9", "1e-320", "true", "false", "null", '""', '"x"', '"\\u0000"', '"é µT ☃"',
               '"\\ud800"', "[]", "{}", "[1, 2]", "[1, 2, 3, 4]", '["1", "2", "3"]', "[[1, 2, 3]]",
               "[true, false, true]", "[1e308, 1e308, 1e308]", "[NaN, 0, 0]", '{"a": 1}']
#: Cells that break numeric tables.
CELL_TOKENS = ["", " ", "nan", "NaN", "inf", "-inf", "Infinity", "1e999", "-1e999", "1e308",
               "-1e308", "1e200", "-1e200", "1e-200", "1e-400", "-0", "0", "-1", "1_0", "0x1F",
               "1,5", "1;5", '"', '"1"', '"1', "\x00", "é", "µT", "１", "١٢", "+", "-", ".",
               "1.2.3", "1e", "\ufeff1", "\n", "\r", "1 2"]

#: JSON text that stands where a value was: the tokens, huge integers, deep nesting, any value.
RAW_JSON_VALUES = st.one_of(
    st.sampled_from(JSON_TOKENS),
    st.integers(min_value=310, max_value=5000).map(lambda n: "9" * n),  # huge integer literal
    st.integers(min_value=2, max_value=3000).map(lambda d: "[" * d + "1" + "]" * d),
    st.integers(min_value=2, max_value=3000).map(lambda d: '{"a": ' * d + "1" + "}" * d),
    st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
                 lambda inner: st.lists(inner, max_size=4)
                 | st.dictionaries(st.text(max_size=6), inner, max_size=3),
                 max_leaves=8).map(json.dumps),
)
KEYS = st.sampled_from(["hand", "fingers", "sensors", "magnet", "magnets_on", "id", "position_mm",
                        "rotation", "range_uT", "offset_uT", "soft_iron_inv", "gain",
                        "background_uT", "scale", "method", "missing_sensors", "index", "s0"]) \
    | st.text(max_size=6)

#: What a cell of a CSV file may hold instead of a number.
CELLS = st.one_of(
    st.sampled_from(CELL_TOKENS),
    st.floats().map(repr),
    st.integers().map(str),
    st.text(max_size=6),
)
BOM = b"\xef\xbb\xbf"
#: An integer literal too large for a float (JSON has no limit; Python's float() has).
HUGE = "1" + "0" * 400


@st.composite
def byte_damage(draw: st.DrawFn, data: bytes) -> bytes:
    """The file's bytes as saved, copied or cut short: often untouched."""
    how = draw(st.sampled_from(["none", "none", "none", "bom", "truncate", "insert", "replace",
                                "utf16", "latin1", "nul", "crlf", "cr"]))
    at = draw(st.integers(min_value=0, max_value=len(data)))
    if how == "bom":
        return BOM + data
    if how == "truncate":
        return data[:at]
    if how == "insert":
        return data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
    if how == "replace" and data:
        return data[:at] + draw(st.binary(min_size=1, max_size=1)) + data[at + 1:]
    if how == "utf16":
        return data.decode("utf-8", "surrogatepass").encode("utf-16", "surrogatepass")
    if how == "latin1":
        return data.replace(b"0", b"\xb5", 1)
    if how == "nul":
        return data[:at] + b"\x00" + data[at:]
    if how == "crlf":
        return data.replace(b"\n", b"\r\n")
    if how == "cr":
        return data.replace(b"\n", b"\r")
    return data


def with_raw(doc: Any, path: tuple[str | int, ...], raw: str) -> bytes:
    """The document as JSON with the value at `path` replaced by the raw text `raw` (which
    json.dumps cannot write: a 400-digit integer, deep nesting)."""
    doc = copy.deepcopy(doc)
    container = doc
    for key in path[:-1]:
        container = container[key]
    container[path[-1]] = "@@raw@@"
    return json.dumps(doc).replace('"@@raw@@"', raw).encode()


def slots_of(value: Any) -> list[tuple[Any, Any]]:
    """Every (container, key or index) in a parsed JSON document."""
    out: list[tuple[Any, Any]] = []
    if isinstance(value, dict):
        for key, item in value.items():
            out.append((value, key))
            out.extend(slots_of(item))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out.append((value, i))
            out.extend(slots_of(item))
    return out


@st.composite
def mutated_json(draw: st.DrawFn, seed: dict[str, Any]) -> bytes:
    """A valid JSON document with 1-3 values replaced, keys deleted or added, then maybe
    damaged as bytes."""
    doc = copy.deepcopy(seed)
    raw: dict[str, str] = {}
    whole = None
    for i in range(draw(st.integers(min_value=1, max_value=3))):
        token = f"@@{i}@@"
        raw[json.dumps(token)] = draw(RAW_JSON_VALUES)
        slots = slots_of(doc)
        op = draw(st.sampled_from(["replace", "replace", "delete", "add", "root"]))
        if op == "root" or not slots:
            whole = raw[json.dumps(token)]
            break
        container, key = draw(st.sampled_from(slots))
        if op == "delete":
            del container[key]
        elif op == "add" and isinstance(container, dict):
            container[draw(KEYS)] = token
        elif op == "add":
            container.append(token)
        else:
            container[key] = token
    text = whole if whole is not None else json.dumps(doc, indent=draw(st.sampled_from([None, 2])))
    for token, value in raw.items():
        text = text.replace(token, value)
    return draw(byte_damage(text.encode("utf-8", "surrogatepass")))


@st.composite
def mutated_csv(draw: st.DrawFn, seed: list[list[str]]) -> bytes:
    """A valid table (header first) with 1-4 cells, rows or columns changed, written with a
    separator and line ending that may not be ',' and '\\n', then maybe damaged as bytes."""
    rows = [list(row) for row in seed]
    for _ in range(draw(st.integers(min_value=1, max_value=4))):
        op = draw(st.sampled_from(["cell", "cell", "cell", "header", "drop_row", "dup_row",
                                   "short_row", "long_row", "blank", "drop_col", "swap_rows",
                                   "quaternion"]))
        r = draw(st.integers(min_value=1, max_value=max(1, len(rows) - 1)))
        c = draw(st.integers(min_value=0, max_value=len(rows[0]) - 1))
        if op == "cell" and r < len(rows) and c < len(rows[r]):
            rows[r][c] = draw(CELLS)
        elif op == "header":
            rows[0][c] = draw(st.sampled_from([rows[0][0], rows[0][c].upper(), rows[0][c] + " ",
                                               "\ufeff" + rows[0][c], "", "qw", "t"]) | CELLS)
        elif op == "drop_row" and len(rows) > 1:
            del rows[min(r, len(rows) - 1)]
        elif op == "dup_row" and r < len(rows):
            rows.insert(r, list(rows[r]))
        elif op == "short_row" and r < len(rows):
            rows[r] = rows[r][:c]
        elif op == "long_row" and r < len(rows):
            rows[r] = [*rows[r], draw(CELLS)]
        elif op == "blank":
            rows.insert(r, [draw(st.sampled_from(["", " ", "\t"]))])
        elif op == "drop_col":
            rows = [row[:c] + row[c + 1:] for row in rows]
        elif op == "swap_rows" and len(rows) > 2:
            rows[1], rows[-1] = rows[-1], rows[1]
        elif op == "quaternion" and r < len(rows) and "qw" in rows[0]:
            q = rows[0].index("qw")
            rows[r][q:q + 4] = [repr(draw(st.floats(allow_nan=False, allow_infinity=False)))
                                for _ in range(4)]
    sep = draw(st.sampled_from([",", ",", ",", ";", "\t"]))
    text = csv_text(rows, sep, draw(st.sampled_from(["\n", "\n", "\r\n", "\r"])))
    return draw(byte_damage(text.encode("utf-8", "surrogatepass")))
