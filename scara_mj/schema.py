"""The one set of field validators of every file the package reads (scenarios, sweeps,
parameter files) and the schemas built from them (the lowest layer: imports nothing of the
package).

A schema is a mapping ``key -> Field``: the kind of value, whether it is required, its
default (the one place a default is written), its unit and a line of documentation. The
messages name the file, the table and the key, and say what was expected::

    runs/a.toml: [trajectory] duration = -1.0: must be > 0

:func:`check_table` checks a whole table (unknown keys, missing keys, every value);
:func:`check_value` one value. The documentation of the scenario files is generated from the
same schemas (``docs/``), so it cannot drift from what is checked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["Field", "KINDS", "check_value", "check_table", "table_doc", "SchemaError"]


class SchemaError(ValueError):
    """A value a file may not hold: one line naming the file, the table and the key."""


#: Each kind of value, and how a message says what it expects.
KINDS = {
    "str": "a string",
    "bool": "true or false",
    "int": "an integer >= 0",
    "count": "an integer in [1, 1000]",
    "pos": "a finite number > 0",
    "nonneg": "a finite number >= 0",
    "unit": "a number in [0, 1]",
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
    "any": "anything",
}


@dataclass(frozen=True)
class Field:
    """One key of a table.

    kind : one of :data:`KINDS`
    required : the key must be given
    default : the value when it is not (None: no default; the code decides, and ``doc`` says how)
    unit : e.g. "s", "Hz", "rad, rad, m"
    doc : one line: what it means
    choices : for a string, the values allowed
    low, high : for a number, the closed range allowed (None: unbounded)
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


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _vector(label: str, value, n: int, what: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != n or not all(_finite(v) for v in value):
        raise SchemaError(f"{label}: expected {what}")
    return [float(v) for v in value]


def check_value(where: str, key: str, value: Any, field: Field | str):
    """``value`` checked against ``field`` (or a bare kind) and normalised (numbers to float,
    vectors to lists of floats); :class:`SchemaError` naming ``where`` and ``key`` else."""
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
    if kind in ("int", "count"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise SchemaError(f"{label}: expected an integer")
        low: float = 1 if kind == "count" else 0
        high: float | None = 1000 if kind == "count" else None
        lo = f.low if f.low is not None else low
        hi = f.high if f.high is not None else high
        if value < lo or (hi is not None and value > hi):
            raise SchemaError(
                f"{label}: must be >= {lo:g}" if hi is None else f"{label}: expected an integer in [{lo:g}, {hi:g}]"
            )
        return value
    if not _finite(value):
        raise SchemaError(f"{label}: expected a finite number")
    x = float(value)
    if kind == "pos" and x <= 0:
        raise SchemaError(f"{label}: must be > 0")
    if kind == "nonneg" and x < 0:
        raise SchemaError(f"{label}: must be >= 0")
    if kind == "unit" and not 0 <= x <= 1:
        raise SchemaError(f"{label}: must lie in [0, 1]")
    if (f.low is not None and x < f.low) or (f.high is not None and x > f.high):
        lo_text = "-inf" if f.low is None else f"{f.low:g}"
        hi_text = "inf" if f.high is None else f"{f.high:g}"
        raise SchemaError(f"{label}: must lie in [{lo_text}, {hi_text}]" + (f" {f.unit}" if f.unit else ""))
    return x


def _check_composite(where: str, key: str, label: str, value: Any, f: Field):
    kind = f.kind
    if kind == "xy":
        return _vector(label, value, 2, "[x, y] in m")
    if kind in ("vec3", "vec3nonneg", "vec3pos"):
        v = _vector(label, value, 3, "a list of 3 finite numbers")
        if kind == "vec3nonneg" and any(x < 0 for x in v):
            raise SchemaError(f"{label}: entries must be >= 0")
        if kind == "vec3pos" and any(x <= 0 for x in v):
            raise SchemaError(f"{label}: entries must be > 0")
        return v
    if kind == "vec3list":
        if not isinstance(value, list) or not value:
            raise SchemaError(f"{label}: expected a non-empty list of [x, y, z] / [q1, q2, q3]")
        return [check_value(where, f"{key}[{i}]", v, "vec3") for i, v in enumerate(value)]
    if kind == "poslist":
        if not isinstance(value, list) or not value:
            raise SchemaError(f"{label}: expected a non-empty list of durations")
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
            raise SchemaError(f"{label}: expected 3 lists of the same length (one per joint)")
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
    """Rows (key, kind, required or default, unit, doc) of a schema, for generated docs."""
    rows = []
    for key, f in schema.items():
        need = "required" if f.required else ("" if f.default is None else f"default {f.default!r}")
        kind = KINDS[f.kind] + (f" (one of {', '.join(map(repr, f.choices))})" if f.choices else "")
        if f.low is not None or f.high is not None:
            kind += f", in [{'-inf' if f.low is None else f'{f.low:g}'}, {'inf' if f.high is None else f'{f.high:g}'}]"
        rows.append((key, kind, need, f.unit, f.doc))
    return rows
