"""The one declaration of what a slot of the compiled engine holds, and its packing.

A slot is one simulation as the step kernel sees it: the MuJoCo arm (:data:`PLANT_FIELDS`),
the law (:data:`scara_mj.control.laws.LAW_FIELDS`), a plug-in's arrays
(:data:`PLUGIN_FIELDS`), the per-step inputs (:data:`INPUT_FIELDS`), the log
(:data:`LOG_FIELDS`) and the run's scalars (:data:`SLOT_FIELDS`). Every field has a kind:
``"int"``, ``"bool"``, ``"float"`` (scalars) or ``"f1"``, ``"f2"``, ``"f3"``, ``"i1"``, ``"b1"``
(C-contiguous arrays: float64 of 1-3 dimensions, int64, bool).

From this declaration alone come

- the columns: an array field is a column of the address table ``A`` (int64) and of the
  shape table ``D`` (its shape padded to 3); an int or bool field a column of ``SI``
  (int64); a float field a column of ``SF`` (float64). One row of each per slot
  (:class:`SlotTable`);
- the namedtuples the kernel works with (:data:`PlantArgs`, :data:`InputArgs`, ...);
- the numba function that turns a row back into those namedtuples, generated as the source
  of :mod:`scara_mj.sim.engine._unpack` (``python -m scara_mj.sim.engine.generate --write``;
  a test checks that the file is what this declaration generates).

So the argument order is written once, here: adding a per-step input is a line in
:data:`INPUT_FIELDS`, the code that fills it in the stepper and the code that reads it in
the kernel.
"""

from __future__ import annotations

import sys
from collections import namedtuple
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...control.laws import LAW_FIELDS


def _record(name: str, fields: list[str]) -> Any:
    """A namedtuple class of the declared fields (typed Any: its fields come from data)."""
    return namedtuple(name, fields)


__all__ = [
    "PLANT_FIELDS",
    "INPUT_FIELDS",
    "LOG_FIELDS",
    "PLUGIN_FIELDS",
    "SLOT_FIELDS",
    "GROUPS",
    "PlantArgs",
    "InputArgs",
    "LogArgs",
    "PluginArgs",
    "SlotArgs",
    "Column",
    "COLUMNS",
    "N_ARRAYS",
    "N_INTS",
    "N_FLOATS",
    "SlotTable",
    "unpack_source",
]

#: The MuJoCo side: model and data pointers, views of qpos, qvel, ctrl and site_xpos (valid
#: while the MjData lives), the tool site, physics substeps per control step, the input
#: limits (3,), the address of the watched span of ``mjData.warning`` and its length.
PLANT_FIELDS = (
    ("mptr", "int"),
    ("dptr", "int"),
    ("qpos", "f1"),
    ("qvel", "f1"),
    ("ctrl", "f1"),
    ("site_xpos", "f2"),
    ("site", "int"),
    ("nsub", "int"),
    ("lim", "f1"),
    ("warn", "int"),
    ("nwarn", "int"),
)
#: Per-step inputs: the reference rows (n_steps, 9) = q, qd, qdd; this stretch's noise rows
#: (steps, 6) or (0, 6); the delay ring buffer (d, 3) and its head (1,); the force from
#: outside, one row (1, 3) added at every step of the call, or (0, 3); whether a law runs
#: (False: the force from outside is the command).
INPUT_FIELDS = (
    ("ref", "f2"),
    ("noise", "f2"),
    ("delay", "f2"),
    ("head", "i1"),
    ("force", "f2"),
    ("use_law", "bool"),
)
#: The log the loop writes (rows k): q, qd, the command, the applied force, the tool point,
#: saturation, the full qpos ((0, 0) when not kept), the diagnostics block, and where its
#: columns come from (the law's counters, then a plug-in's state entries).
LOG_FIELDS = (
    ("q", "f2"),
    ("qd", "f2"),
    ("cmd", "f2"),
    ("tau", "f2"),
    ("tool", "f2"),
    ("saturated", "b1"),
    ("qpos", "f2"),
    ("diag", "f2"),
    ("diag_index", "i1"),
    ("state_index", "i1"),
)
#: A plug-in law: whether it runs, its model constants, parameters and state, and
#: ``raised`` (1,), set non-zero when its kernel raised (numba's C wrapper of a kernel
#: swallows the exception; the stepper's ``sys.unraisablehook`` sets the flag).
PLUGIN_FIELDS = (
    ("use", "bool"),
    ("constants", "f1"),
    ("params", "f1"),
    ("state", "f1"),
    ("raised", "f1"),
)
#: The slot's run: the control period (s) and the mjtState spec of its state row (state
#: rows only).
SLOT_FIELDS = (
    ("dt", "float"),
    ("spec", "int"),
)

#: (group, namedtuple name, fields), in the order the kernel's unpack returns them.
GROUPS = (
    ("plant", "PlantArgs", PLANT_FIELDS),
    ("law", "LawArgs", LAW_FIELDS),
    ("plug", "PluginArgs", PLUGIN_FIELDS),
    ("inputs", "InputArgs", INPUT_FIELDS),
    ("log", "LogArgs", LOG_FIELDS),
    ("slot", "SlotArgs", SLOT_FIELDS),
)

PlantArgs = _record("PlantArgs", [f for f, _ in PLANT_FIELDS])
InputArgs = _record("InputArgs", [f for f, _ in INPUT_FIELDS])
LogArgs = _record("LogArgs", [f for f, _ in LOG_FIELDS])
PluginArgs = _record("PluginArgs", [f for f, _ in PLUGIN_FIELDS])
SlotArgs = _record("SlotArgs", [f for f, _ in SLOT_FIELDS])

_ARRAY_KINDS = {
    "f1": (np.float64, 1),
    "f2": (np.float64, 2),
    "f3": (np.float64, 3),
    "i1": (np.int64, 1),
    "b1": (np.bool_, 1),
}
_SCALAR_KINDS = ("int", "bool", "float")


@dataclass(frozen=True)
class Column:
    """Where a field lives: ``table`` ``"A"`` (an array: also its shape in ``D``), ``"SI"`` or
    ``"SF"``, and its column ``index``; ``kind`` as declared."""

    table: str
    index: int
    kind: str


def _columns() -> dict[tuple[str, str], Column]:
    cols: dict[tuple[str, str], Column] = {}
    count = {"A": 0, "SI": 0, "SF": 0}
    for group, _, fields in GROUPS:
        for name, kind in fields:
            if kind in _ARRAY_KINDS:
                table = "A"
            elif kind in ("int", "bool"):
                table = "SI"
            elif kind == "float":
                table = "SF"
            else:  # pragma: no cover - a declaration error, caught by the tests' import
                raise ValueError(f"field {group}.{name}: kind {kind!r} is not one of the layout's kinds")
            cols[(group, name)] = Column(table, count[table], kind)
            count[table] += 1
    return cols


#: (group, field) -> :class:`Column`
COLUMNS = _columns()
N_ARRAYS = sum(c.table == "A" for c in COLUMNS.values())
N_INTS = sum(c.table == "SI" for c in COLUMNS.values())
N_FLOATS = sum(c.table == "SF" for c in COLUMNS.values())
_GROUP_COLUMNS = {g: [(name, COLUMNS[(g, name)]) for name, _ in fields] for g, _, fields in GROUPS}


class SlotTable:
    """The packed slots of one stepper: ``rows`` rows of the tables ``A`` (addresses), ``D``
    (shapes), ``SI`` (integer scalars) and ``SF`` (float scalars), and the arrays the
    addresses point to, kept alive here.

    Parameters
    ----------
    rows : int
        Slots (and, with state rows, one more row per thread for the thread's MjData).
    """

    def __init__(self, rows: int):
        self.A = np.zeros((rows, N_ARRAYS), dtype=np.int64)
        self.D = np.zeros((rows, N_ARRAYS, 3), dtype=np.int64)
        self.SI = np.zeros((rows, N_INTS), dtype=np.int64)
        self.SF = np.zeros((rows, N_FLOATS))
        #: per row, the arrays its addresses point to (kept alive here)
        self.arrays: list[list] = [[None] * N_ARRAYS for _ in range(rows)]

    def put(self, row: int, group: str, values) -> None:
        """Every field of ``group`` in ``row`` from ``values`` (its namedtuple, or any object
        with those attributes).

        Raises
        ------
        ValueError
            An array of another dtype, number of dimensions, or not C-contiguous (naming the
            field).
        """
        for name, col in _GROUP_COLUMNS[group]:
            self._set(row, group, name, col, getattr(values, name))

    def put_field(self, row: int, group: str, name: str, value) -> None:
        """One field of ``row`` (see :meth:`put`)."""
        self._set(row, group, name, COLUMNS[(group, name)], value)

    def _set(self, row: int, group: str, name: str, col: Column, value) -> None:
        if col.table == "A":
            dtype, ndim = _ARRAY_KINDS[col.kind]
            if not (
                isinstance(value, np.ndarray)
                and value.dtype == dtype
                and value.ndim == ndim
                and value.flags.c_contiguous
            ):
                got = f"{value.dtype} {value.shape}" if isinstance(value, np.ndarray) else type(value).__name__
                raise ValueError(
                    f"{group}.{name}: expected a C-contiguous {np.dtype(dtype).name} array of {ndim} "
                    f"dimension(s), got {got}"
                )
            self.A[row, col.index] = value.ctypes.data
            d = self.D[row, col.index]
            d[:] = 0
            d[:ndim] = value.shape
            self.arrays[row][col.index] = value
        elif col.table == "SI":
            self.SI[row, col.index] = int(value)
        else:
            self.SF[row, col.index] = float(value)

    def grown(self, rows: int) -> SlotTable:
        """A table of ``rows`` rows (>= this one's) whose first rows are this one's."""
        n = len(self.arrays)
        t = SlotTable(rows)
        t.A[:n], t.D[:n], t.SI[:n], t.SF[:n] = self.A, self.D, self.SI, self.SF
        t.arrays[:n] = [list(k) for k in self.arrays]
        return t


# ---- the generated unpack ------------------------------------------------------------------
_ACCESSOR = {"f1": "view_f1", "f2": "view_f2", "f3": "view_f3", "i1": "view_i1", "b1": "view_b1"}
UNPACK_FILE = Path(__file__).with_name("_unpack.py")


def _field_expr(col: Column) -> str:
    if col.table == "A":
        return f"{_ACCESSOR[col.kind]}(a[{col.index}], d[{col.index}])"
    if col.kind == "bool":
        return f"si[{col.index}] != 0"
    return f"{'si' if col.table == 'SI' else 'sf'}[{col.index}]"


def _constructor(group: str, tuple_name: str) -> list[str]:
    lines = [f"    {group} = {tuple_name}("]
    for name, col in _GROUP_COLUMNS[group]:
        lines.append(f"        {_field_expr(col)},  # {name}")
    lines.append("    )")
    return lines


def unpack_source() -> str:
    """The source of :mod:`scara_mj.sim.engine._unpack`, generated from :data:`GROUPS`."""
    names = ", ".join(sorted({t for _, t, _ in GROUPS if t != "LawArgs"}))
    out = [
        '"""Generated by ``python -m scara_mj.sim.engine.generate --write`` from the declaration in',
        ":mod:`scara_mj.sim.engine.layout`: do not edit (a test compares this file with what the",
        'declaration generates)."""',
        "",
        "# fmt: off",
        "from ..._numba import njit_internal",
        "from ...control.laws import LawArgs",
        f"from .layout import {names}",
        "from .pointers import view_b1, view_f1, view_f2, view_f3, view_i1",
        "",
        "",
        "@njit_internal",
        "def unpack(a, d, si, sf):",
        '    """One slot\'s row (addresses ``a``, shapes ``d``, scalars ``si``, ``sf``) as the',
        '    namedtuples of its groups: (plant, law, plug, inputs, log, slot)."""',
    ]
    for group, tuple_name, _ in GROUPS:
        out += _constructor(group, tuple_name)
    out.append("    return " + ", ".join(g for g, _, _ in GROUPS))
    out += [
        "",
        "",
        "@njit_internal",
        "def unpack_plant(a, d, si, sf):",
        '    """The plant group of a row alone (a thread\'s MjData with state rows)."""',
    ]
    out += _constructor("plant", "PlantArgs")
    out.append("    return plant")
    return "\n".join(out) + "\n"


def main(argv: list[str]) -> int:
    """``--write``: regenerate the unpack module; ``--check``: exit 1 if it is stale."""
    text = unpack_source()
    if argv == ["--write"]:
        UNPACK_FILE.write_text(text)
        return 0
    if argv == ["--check"]:
        stale = not UNPACK_FILE.exists() or UNPACK_FILE.read_text() != text
        if stale:
            print(f"{UNPACK_FILE} is stale: run python -m scara_mj.sim.engine.generate --write", file=sys.stderr)
        return int(stale)
    print("usage: python -m scara_mj.sim.engine.generate --write | --check", file=sys.stderr)
    return 2
