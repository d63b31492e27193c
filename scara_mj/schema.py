"""The one set of field validators of every file the package reads (scenarios, sweeps,
parameter files) and the schemas built from them (the lowest layer: imports nothing of the
package).

A schema is a mapping ``key -> Field``: the kind of value, whether it is required, its
default (the one place a default is written), its unit and a line of documentation. The
messages name the file, the table and the key, and say what was expected::

    runs/a.toml: [trajectory] duration = -1.0: must be > 0

:func:`check_table` checks a whole table (unknown keys, missing keys, every value);
:func:`check_value` one value; :func:`with_source` leads a message with the file it is
about. The documentation of the scenario files is generated from the same schemas
(``docs/``), so it cannot drift from what is checked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "Field",
    "KINDS",
    "Bounds",
    "bounds",
    "expected",
    "check_value",
    "check_table",
    "table_doc",
    "SchemaError",
    "with_source",
]


class SchemaError(ValueError):
    """A value a file may not hold: one line naming the file, the table and the key."""


def with_source(source: str, error: BaseException | str, table: str = "") -> str:
    """The message of ``error`` on one line, led by ``source`` (and ``table``) unless it
    already starts with ``source`` (the code that raised it named the file itself).

    Parameters
    ----------
    source : str
        What the message is about: a file's path, ``"shipped scenario 'paper_path'"``.
    error : BaseException or str
        The error (its ``str``) or a message.
    table : str
        The table to name after ``source`` (``"[params]"``), or "" for none.

    Returns
    -------
    str
        ``"source: table message"``, or the message as it was when it starts with ``source``;
        runs of whitespace (line breaks included) are one space.
    """
    msg = " ".join(str(error).split())
    if msg.startswith(source):
        return msg
    return f"{source}: {table} {msg}" if table else f"{source}: {msg}"


#: Each kind of value, and how a message says what it expects.
KINDS = {
    "str": "a string",
    "bool": "true or false",
    "int": "an integer >= 0",
    "count": "an integer in [1, 1000]",
    "pos": "a finite number > 0",
    "nonneg": "a finite number >= 0",
    "unit": "a finite number in [0, 1]",
    "real": "a finite number",
    "xy": "[x, y], 2 finite numbers",
    "vec3": "a list of 3 finite numbers",
    "vec3nonneg": "a list of 3 finite numbers >= 0",
    "vec3pos": "a list of 3 finite numbers > 0",
    "vec3list": "a non-empty list of [x, y, z] / [q1, q2, q3]",
    "poslist": "a non-empty list of durations > 0",
    "ints3": "3 integers in [1, 100]",
    "rows3": "3 lists of numbers of the same length (one per joint)",
    "tablelist": "an array of tables",
    "table": "a table",
    "any": "anything (the code that reads it checks it)",
}
#: The kinds ``low`` and ``high`` apply to (a vector's: to each entry).
NUMBER_KINDS = ("int", "count", "pos", "nonneg", "unit", "real", "xy", "vec3", "vec3nonneg", "vec3pos")


@dataclass(frozen=True)
class Field:
    """One key of a table.

    kind : one of :data:`KINDS`
    required : the key must be given
    default : the value when it is not (None: no default; the code decides, and ``doc`` says how)
    unit : e.g. "s", "Hz", "rad, rad, m"
    doc : one line: what it means
    choices : for a string, the values allowed
    low, high : for a number, or each entry of a vector (:data:`NUMBER_KINDS`), the closed
    range allowed within the kind's own (None: unbounded); the integer kinds' replace it
    """

    kind: str
    required: bool = False
    default: Any = None
    unit: str = ""
    doc: str = ""
    choices: tuple = ()
    low: float | None = None
    high: float | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Field kind {self.kind!r}: one of {', '.join(KINDS)}")
        if (self.low is not None or self.high is not None) and self.kind not in NUMBER_KINDS:
            raise ValueError(f"Field kind {self.kind!r}: low and high apply to {', '.join(NUMBER_KINDS)} only")


def _num(x: float) -> str:
    """A bound as a reader writes it: 1000000, not 1e+06; 0.5; 1e-09."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


@dataclass(frozen=True)
class Bounds:
    """The range a number may take: ``low``, ``high`` (None: unbounded), each included
    unless ``*_open``. :attr:`text` is how messages and the generated docs state it."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    @property
    def text(self) -> str:
        """``">= 0"``, ``"> 0"``, ``"<= 5"``, ``"in (0, 3600]"``, or "" when unbounded."""
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            return f"in {'(' if self.low_open else '['}{_num(lo)}, {_num(hi)}{')' if self.high_open else ']'}"
        if lo is not None:
            return f"{'>' if self.low_open else '>='} {_num(lo)}"
        if hi is not None:
            return f"{'<' if self.high_open else '<='} {_num(hi)}"
        return ""

    def violation(self, unit: str = "") -> str:
        """What a message says of a number outside: ``"must be > 0"``, ``"must lie in [1, 10] Hz"``."""
        t = self.text
        return f"must lie {t}" + (f" {unit}" if unit else "") if t.startswith("in ") else f"must be {t}"

    def contains(self, x: float) -> bool:
        """``x`` (a finite number) lies within."""
        lo_ok = self.low is None or (x > self.low if self.low_open else x >= self.low)
        hi_ok = self.high is None or (x < self.high if self.high_open else x <= self.high)
        return lo_ok and hi_ok

    def within(self, low: float | None, high: float | None) -> Bounds:
        """These bounds narrowed by the closed range [low, high] (None: no narrowing)."""
        b = self
        if low is not None and (b.low is None or low > b.low or (low == b.low and not b.low_open)):
            b = Bounds(low, b.high, False, b.high_open)
        if high is not None and (b.high is None or high < b.high or (high == b.high and not b.high_open)):
            b = Bounds(b.low, high, b.low_open, False)
        return b


#: The range each number kind implies before a field's ``low`` and ``high``.
_KIND_BOUNDS = {
    "pos": Bounds(0.0, low_open=True),
    "nonneg": Bounds(0.0),
    "unit": Bounds(0.0, 1.0),
    "real": Bounds(),
    "vec3": Bounds(),
    "vec3nonneg": Bounds(0.0),
    "vec3pos": Bounds(0.0, low_open=True),
    "xy": Bounds(),
    "int": Bounds(0.0),
    "count": Bounds(1.0, 1000.0),
}


def bounds(f: Field) -> Bounds:
    """The range a number of ``f`` (or each entry of its vector) must lie in: its kind's,
    narrowed by ``low`` and ``high`` (the integer kinds: replaced by them, so a count may
    go past 1000)."""
    base = _KIND_BOUNDS.get(f.kind, Bounds())
    if f.kind in ("int", "count"):
        return Bounds(base.low if f.low is None else f.low, base.high if f.high is None else f.high)
    return base.within(f.low, f.high)


def expected(f: Field) -> str:
    """What a value of ``f`` must be, its range included: "a finite number in (0, 3600]"."""
    b = bounds(f).text
    if f.kind in ("pos", "nonneg", "unit", "real"):
        return "a finite number" + (f" {b}" if b else "")
    if f.kind in ("int", "count"):
        return "an integer" + (f" {b}" if b else "")
    if f.kind == "xy":
        return "[x, y], 2 finite numbers" + (f", each {b}" if b else "")
    if f.kind in ("vec3", "vec3nonneg", "vec3pos"):
        return "a list of 3 finite numbers" + (f" {b}" if b else "")
    return KINDS[f.kind]


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _vector(where: str, key: str, label: str, value, n: int, f: Field) -> list[float]:
    """A list of ``n`` finite numbers within ``f``'s bounds; the message names the entry."""
    what = expected(f)
    if not isinstance(value, (list, tuple)) or len(value) != n:
        got = f", got {len(value)}" if isinstance(value, (list, tuple)) else ""
        raise SchemaError(f"{label}: expected {what}{got}")
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise SchemaError(f"{where} {key}[{i}] = {v!r} is not a number; expected {what}")
        if not math.isfinite(v):
            raise SchemaError(f"{where} {key}[{i}] = {v!r} is not finite; expected {what}")
    b = bounds(f)
    bad = [i for i, v in enumerate(value) if not b.contains(v)]
    if bad:
        raise SchemaError(f"{label}: entries {b.violation()} ({key}[{bad[0]}] = {value[bad[0]]!r})")
    return [float(v) for v in value]


def check_value(where: str, key: str, value: Any, field: Field | str):
    """``value`` checked against ``field`` (or a bare kind) and normalised (numbers to float,
    vectors to lists of floats); :class:`SchemaError` naming ``where`` and ``key`` (the entry
    of a list: ``key[1]``) and the range allowed else."""
    f = Field(field) if isinstance(field, str) else field
    label = f"{where} {key} = {value!r}"
    if f.kind in _SCALARS:
        return _check_scalar(label, value, f)
    return _check_composite(where, key, label, value, f)


_SCALARS = ("any", "table", "str", "bool", "int", "count", "pos", "nonneg", "unit", "real")


def _check_scalar(label: str, value: Any, f: Field):
    kind = f.kind
    if kind == "any" or kind == "table" and isinstance(value, Mapping):
        return value
    if kind == "table":
        raise SchemaError(f"{label}: expected a table")
    if kind == "str":
        if not isinstance(value, str):
            raise SchemaError(f"{label}: expected a string")
        if f.choices and value not in f.choices:
            raise SchemaError(f"{label}: choose one of {', '.join(map(str, f.choices))}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise SchemaError(f"{label}: expected true or false")
        return value
    b = bounds(f)
    if kind in ("int", "count"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise SchemaError(f"{label}: expected {expected(f)}")
        if not b.contains(value):
            raise SchemaError(f"{label}: {b.violation()}")
        return value
    if not _finite(value):
        raise SchemaError(f"{label}: expected {expected(f)}" + (f" {f.unit}" if f.unit and b.text else ""))
    x = float(value)
    if not b.contains(x):
        raise SchemaError(f"{label}: {b.violation(f.unit)}")
    return x


def _check_composite(where: str, key: str, label: str, value: Any, f: Field):
    kind = f.kind
    if kind == "xy":
        return _vector(where, key, label, value, 2, f)
    if kind in ("vec3", "vec3nonneg", "vec3pos"):
        return _vector(where, key, label, value, 3, f)
    if kind == "vec3list":
        if not isinstance(value, list) or not value:
            raise SchemaError(f"{label}: expected a non-empty list of [x, y, z] / [q1, q2, q3]")
        return [check_value(where, f"{key}[{i}]", v, "vec3") for i, v in enumerate(value)]
    if kind == "poslist":
        if not isinstance(value, list) or not value:
            raise SchemaError(f"{label}: expected a non-empty list of durations > 0")
        return [check_value(where, f"{key}[{i}]", v, "pos") for i, v in enumerate(value)]
    if kind == "ints3":
        if (
            not isinstance(value, list)
            or len(value) != 3
            or not all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 100 for v in value)
        ):
            raise SchemaError(f"{label}: expected 3 integers in [1, 100]")
        return list(value)
    if kind == "rows3":
        if (
            not isinstance(value, list)
            or len(value) != 3
            or not all(isinstance(r, list) and r for r in value)
            or len({len(r) for r in value}) != 1
        ):
            raise SchemaError(f"{label}: expected 3 non-empty lists of the same length (one per joint)")
        return [
            [check_value(where, f"{key}[{i}][{j}]", x, "real") for j, x in enumerate(r)] for i, r in enumerate(value)
        ]
    if kind == "tablelist":
        if not isinstance(value, list) or not value or not all(isinstance(v, Mapping) for v in value):
            raise SchemaError(f"{label}: expected an array of tables ([[...]])")
        return [dict(v) for v in value]
    raise AssertionError(kind)  # pragma: no cover - Field checks the kind


def check_table(
    where: str, table: Mapping[str, Any], schema: Mapping[str, Field], *, what: str = "", defaults: bool = False
) -> dict:
    """``table`` checked against ``schema``: an unknown key, a missing required key or a value
    of the wrong kind is a :class:`SchemaError` naming ``where`` (e.g. ``"file.toml: [sim]"``)
    and the key; ``what`` (e.g. ``"for type 'hold'"``) is added to the unknown-key message.
    Returns the checked values (with the schema's defaults where ``defaults``)."""
    if not isinstance(table, Mapping):
        raise SchemaError(f"{where} must be a table")
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise SchemaError(
            f"{where} unknown key(s) {', '.join(map(repr, unknown))}{' ' + what if what else ''}; "
            f"allowed: {', '.join(schema)}"
        )
    out = {}
    for key, f in schema.items():
        if key in table:
            out[key] = check_value(where, key, table[key], f)
        elif f.required:
            raise SchemaError(f"{where} missing key {key!r}{' ' + what if what else ''}")
        elif defaults and f.default is not None:
            out[key] = f.default
    return out


def table_doc(schema: Mapping[str, Field]) -> list[tuple[str, str, str, str, str]]:
    """Rows (key, kind, required or default, unit, doc) of a schema, for generated docs (the
    kind with its range, as the messages state it)."""
    rows = []
    for key, f in schema.items():
        need = "required" if f.required else ("" if f.default is None else f"default {f.default!r}")
        kind = expected(f) + (f" (one of {', '.join(map(repr, f.choices))})" if f.choices else "")
        rows.append((key, kind, need, f.unit, f.doc))
    return rows
