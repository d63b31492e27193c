"""The package's shape: controllers never load MuJoCo, imports go one way with no cycle at
any level (imports inside functions included), and the closed-form model lives in one
module. These tests read the source (ast) or run a fresh interpreter; they are the
checks docs/design.md promises."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import scara_mj

PKG = Path(scara_mj.__file__).resolve().parent

# Lower layers first; a module may import its own layer or a lower one, never a higher one.
# A module's layer is that of the longest key it starts with. The simulation layer (3) has
# rooms of its own (3.0 to 3.5, the table of docs/design.md): the worlds and the scenario's
# data and loading sit below the simulation core, which they must not import; building a
# scenario's simulation sits on the core, and running it on the build.
LAYERS = {
    "scara_mj": 0,
    "scara_mj._lazy": 0,
    "scara_mj._numba": 0,
    "scara_mj._progress": 0,
    "scara_mj.atomic": 0,
    "scara_mj.scenarios": 0,
    "scara_mj.schema": 0,
    "scara_mj.plugins": 0,
    "scara_mj.model": 1,
    "scara_mj.control": 2,
    "scara_mj.sim.rates": 3.0,
    "scara_mj.sim.choices": 3.0,
    "scara_mj.sim.hooks": 3.0,
    "scara_mj.sim.worlds": 3.1,
    "scara_mj.sim.scenario.data": 3.2,
    "scara_mj.sim.scenario.load": 3.2,
    "scara_mj.sim": 3.3,
    "scara_mj.sim.scenario.build": 3.4,
    "scara_mj.sim.scenario": 3.5,
    "scara_mj.sim.runner": 3.5,
    "scara_mj.sim.plugin_check": 3.5,
    "scara_mj.outputs": 4,
    "scara_mj.studies": 5,
    "scara_mj.apps": 6,
    "scara_mj.envs": 5,
}


def _modules() -> dict[str, Path]:
    out = {}
    for f in PKG.rglob("*.py"):
        rel = f.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Internal modules ``name`` imports, at module level or inside functions. ``from P
    import X`` counts as importing P.X when that is a module, else P."""
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("scara_mj"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                mod = ".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("scara_mj"):
                continue
            for a in node.names:
                sub = f"{mod}.{a.name}"
                found.add(sub if sub in MODULES else mod)
    found.discard(name)
    return {m for m in found if m in MODULES}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(mod: str) -> float:
    best = max((k for k in LAYERS if mod == k or mod.startswith(k + ".")), key=len)
    return LAYERS[best]


def test_the_import_walk_sees_function_level_imports():
    # The walker must see imports inside functions (the loop the restructuring removed went
    # through them): the CLI's command groups import the scenario's rooms and the model's check
    # inside their command functions only.
    assert "scara_mj.sim.scenario" in GRAPH["scara_mj.apps.cli.simulate"]
    assert "scara_mj.model.validate" in GRAPH["scara_mj.apps.cli.model"]


def test_the_design_pages_table_of_rooms_is_the_layer_map():
    # docs/design.md promises the rule this file enforces: its table (layer, room, modules, ...)
    # read back must give LAYERS exactly, each module name in the row of its layer.
    text = (PKG.parent / "docs" / "design.md").read_text()
    section = text.split("## Layers\n", 1)[1].split("\n## ", 1)[0]
    table: dict[str, float] = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or not cells[0].replace(".", "", 1).isdigit():
            continue
        for name in re.findall(r"`(scara_mj[\w.]*)`", cells[2]):
            assert name not in table, f"{name} in two rows"
            table[name] = float(cells[0])
    assert table == LAYERS


def test_no_import_cycle():
    # Tarjan's strongly connected components over every internal import.
    index, low, on, stack, sccs, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted(comp))

    for v in GRAPH:
        if v not in index:
            visit(v)
    assert sccs == []


def test_imports_go_down_the_layers_only():
    bad = [
        (a, b)
        for a, deps in GRAPH.items()
        for b in deps
        if _layer(b) > _layer(a) and not (a == "scara_mj" or b.startswith(a + "."))
    ]
    assert bad == []


def test_controllers_never_load_mujoco():
    # A fresh interpreter: import the control layer, reset every built-in on an analytic
    # model, take a control step and build its compiled law; MuJoCo must stay unloaded.
    code = """
import sys
import numpy as np
from scara_mj.control import Reference, make_controller
from scara_mj.control.controllers.motor import CascadeController, VoltageSDREController
from scara_mj.model.drives import pololu_37d_drives, with_drives
from scara_mj.model.dynamics import AnalyticModel
from scara_mj.model.params import preset
p = preset("paper")
ref = Reference(np.array([0.1, 0.2, 0.05]), np.zeros(3), np.zeros(3))
laws = 0
for name, kw in [("pd", {}), ("pd", {"integral": True}), ("computed_torque", {}), ("lqr", {}),
                 ("lqr", {"integral": True}), ("sdre", {}), ("sdre", {"integral": True}),
                 ("sdre", {"structure": "paper"}), ("sdre", {"solver": "scipy"})]:
    c = make_controller(name, **kw)
    c.reset(AnalyticModel(p), 1e-3)
    if hasattr(c, "set_goal"):
        c.set_goal(ref.q)
    tau = c(0.0, np.zeros(3), np.zeros(3), ref)
    assert tau.shape == (3,) and np.all(np.isfinite(tau)), (name, tau)
    law = getattr(c, "compiled_law", lambda: None)()
    laws += law is not None
dr = pololu_37d_drives()
for c in (CascadeController(dr, "sdre"), VoltageSDREController(dr)):
    c.reset(AnalyticModel(with_drives(p, dr)), 1e-3)
    c.observe({"current": np.zeros(3)})
    assert np.all(np.isfinite(c(0.0, np.zeros(3), np.zeros(3), ref)))
assert laws == 7, laws
print("mujoco" in sys.modules, any(m.startswith("scara_mj.sim") for m in sys.modules))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "False"]


def test_only_model_modules_import_mujoco_below_the_simulation():
    users = {
        m
        for m, f in MODULES.items()
        if any(
            isinstance(n, (ast.Import, ast.ImportFrom))
            and (any(a.name == "mujoco" for a in n.names) if isinstance(n, ast.Import) else n.module == "mujoco")
            for n in ast.walk(ast.parse(f.read_text()))
        )
    }
    assert not {m for m in users if _layer(m) == 2}, "the control layer must not import mujoco"
    assert {m for m in users if _layer(m) <= 1} <= {"scara_mj.model.mjcf", "scara_mj.model.validate"}


# Modules allowed to evaluate sin/cos: the closed form, and geometry that is not M, C, G
# (kinematics, the trajectory's Cartesian lines, drawing); the symbolic derivation and the
# paper's equations as printed are the documented exceptions.
TRIG_ALLOWED = {
    "scara_mj.model.closed_form",
    "scara_mj.model.kinematics",
    "scara_mj.model.derive",
    "scara_mj.model.paper_equations",
    "scara_mj.control.trajectory",
    "scara_mj.control.excitation",
    "scara_mj.outputs.plots",
    "scara_mj.outputs.render",
    "scara_mj.outputs.viewer",  # circles of the drawn cylinders and spheres
    "scara_mj.studies.errata",
}


def test_the_closed_form_lives_in_one_module():
    users = set()
    for m, f in MODULES.items():
        for n in ast.walk(ast.parse(f.read_text())):
            if isinstance(n, ast.Call):
                fn = n.func
                name = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
                if name in ("sin", "cos"):
                    users.add(m)
    assert users <= TRIG_ALLOWED, users - TRIG_ALLOWED
    # The lumped constant b (m2 L1 lc2 + m3 L1 L2) is formed in closed_form only.
    formed = [m for m, f in MODULES.items() if "L1 * lc2" in f.read_text() or "L1 * L2 * m3" in f.read_text()]
    assert formed == ["scara_mj.model.closed_form"]


def test_every_consumer_evaluates_the_same_closed_form():
    # One source: the numpy API, the SDRE kernel's SDC and the feedforward kernel give the
    # same bits for M and C (no re-typed copy that could drift by rounding).
    from scara_mj.control.laws import feedforward_into
    from scara_mj.control.sdre_kernel import sdc_kernel
    from scara_mj.model import closed_form as cf
    from scara_mj.model.dynamics import AnalyticModel
    from scara_mj.model.params import random_params

    rng = np.random.default_rng(3)
    for _ in range(20):
        p = random_params(rng)
        m = AnalyticModel(p)
        q, qd = rng.uniform(p.lower, p.upper), rng.normal(size=3)
        M, C, G, pas = m.terms(q, qd)
        np.testing.assert_array_equal(M, m.M(q))
        np.testing.assert_array_equal(C, m.C(q, qd))
        A, B = np.zeros((6, 6)), np.zeros((6, 3))
        sdc_kernel(m.constants, q[1], qd[0], qd[1], A, B)
        np.testing.assert_allclose(B[3:], np.linalg.inv(M), rtol=1e-12)
        u = np.empty(3)
        feedforward_into(m.constants, q, qd, q, qd, np.zeros(3), np.empty(cf.N_TERMS), u)
        # With the reference at the state and no acceleration: u = C qd + G - passive.
        np.testing.assert_allclose(u, C @ qd + G - pas, rtol=1e-12, atol=1e-14)


def _code_lines(fn: ast.FunctionDef, src: list[str]) -> int:
    """Non-blank, non-comment lines of a function's body, its docstring left out."""
    doc = range(0)
    first = fn.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        doc = range(first.lineno, first.end_lineno + 1)
    return sum(
        1
        for i in range(fn.lineno + 1, fn.end_lineno + 1)
        if i not in doc and src[i - 1].strip() and not src[i - 1].strip().startswith("#")
    )


# Data tables aside: the MJCF template is the model's XML written out, one element a line.
DATA_TABLES = {("scara_mj.model.mjcf", "mjcf_text")}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_function_over_80_lines(name):
    text = MODULES[name].read_text()
    src = text.splitlines()
    long = [
        (n.name, _code_lines(n, src))
        for n in ast.walk(ast.parse(text))
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
        and _code_lines(n, src) > 80
        and (name, n.name) not in DATA_TABLES
    ]
    assert long == []


def test_importing_the_package_changes_nothing_in_the_host_process():
    """Every module imported in a fresh interpreter: the environment, matplotlib's backend and
    the loggers are what they were (the third-party libraries are imported first, so what
    they do on import is not counted)."""
    code = textwrap.dedent("""
        import importlib, logging, os, pkgutil
        for lib in ("numpy", "scipy", "matplotlib", "mujoco", "numba", "toppra", "imageio", "tqdm", "gymnasium",
                    "llvmlite.binding"):
            try:
                importlib.import_module(lib)
            except ImportError:
                pass
        import matplotlib
        env = dict(os.environ)
        backend = matplotlib.rcParams._get_backend_or_none()
        def levels():
            return {n: (getattr(l, "level", None), len(getattr(l, "handlers", []))) for n, l in
                    logging.root.manager.loggerDict.items()}
        before, root = levels(), (logging.root.level, len(logging.root.handlers))
        import scara_mj
        names = [m.name for m in pkgutil.walk_packages(scara_mj.__path__, "scara_mj.")]
        for name in names:
            importlib.import_module(name)
        after = levels()
        changed = {n: v for n, v in after.items() if n in before and before[n] != v}
        new = {n: v for n, v in after.items() if n not in before and v not in ((0, 0), (None, 0))}
        print(len(names))
        print(dict(os.environ) == env, matplotlib.rcParams._get_backend_or_none() == backend,
              (logging.root.level, len(logging.root.handlers)) == root, changed == {}, new == {})
    """)
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    n, flags = r.stdout.strip().splitlines()
    assert int(n) >= 60 and flags.split() == ["True"] * 5, r.stdout


def test_the_tests_mirror_the_package():
    """A module's tests live in the folder of its package (``tests/sim/engine/`` for
    ``scara_mj/sim/engine/``); the stories a user lives through (``tests/stories/``) and the
    rules on the whole package (``tests/package/``) are their own folders."""
    tests = Path(__file__).resolve().parents[1]
    files = sorted(tests.rglob("test_*.py"))
    assert len(files) > 50  # (the walk found the suite)
    for f in files:
        rel = f.parent.relative_to(tests)
        assert rel.parts, f"tests/{f.name}: move it into the folder of the package it tests"
        if rel.parts[0] in ("stories", "package"):
            continue
        assert (PKG / rel).is_dir(), f"tests/{rel}/{f.name}: no scara_mj/{rel} (the tests mirror the package)"
