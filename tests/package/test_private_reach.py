"""No module reads or writes a private attribute of another module's object: in the rooms that
drive the engine (sim, envs, studies, apps), ``obj._name`` is allowed only on ``self``,
``cls``, ``super()`` or a module. Truth: the source itself, parsed with ``ast``."""

from __future__ import annotations

import ast
from pathlib import Path

import scara_mj

PKG = Path(scara_mj.__file__).resolve().parent
ROOMS = ("sim", "envs", "studies", "apps")
#: Private names that third-party APIs give only that way: MuJoCo's bindings expose the raw
#: mjModel / mjData pointers as ``_address``; numba's struct proxies give their LLVM value
#: as ``_getvalue()`` (the engine's array views are built with one).
THIRD_PARTY = ("_address", "_getvalue")


def _reach_ins(path: Path, root: Path = PKG) -> list[str]:
    tree = ast.parse(path.read_text())
    modules = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            modules |= {a.asname or a.name for a in node.names}
    hits = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")):
            continue
        if node.attr in THIRD_PARTY:
            continue
        v = node.value
        if isinstance(v, ast.Name) and (v.id in ("self", "cls") or v.id in modules):
            continue
        if isinstance(v, ast.Call) and isinstance(v.func, ast.Name) and v.func.id == "super":
            continue
        hits.append(f"{path.relative_to(root)}:{node.lineno}: {ast.unparse(node)}")
    return hits


def test_no_private_attribute_of_another_object_is_reached():
    hits = [h for room in ROOMS for f in sorted((PKG / room).rglob("*.py")) for h in _reach_ins(f)]
    assert hits == [], "\n".join(hits)


def test_the_check_finds_a_reach_in(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import numpy as np\n\ndef g(sim):\n    np._x\n    return sim._compiled\n")
    assert [h.split(": ")[1] for h in _reach_ins(f, tmp_path)] == ["sim._compiled"]
