"""What stood in a plug-in author's way (issue 33, items 13, 16, 17 and 18): a module beside a
scenario is that file (a name that resolves to another file is refused, naming both), the
compiled law checked against its Python reference step by step, the compile notice only when
something compiles, and an exception inside a plug-in named by its file and line (the full
traceback on --traceback). Each as the author meets it: the console script where it is one."""

from __future__ import annotations

import inspect
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from scara_mj._numba import COMPILING_NOTICE
from scara_mj.scenarios import scenario_path
from scara_mj.sim.errors import ControllerError
from scara_mj.sim.scenario import load_scenario, run, scenario_controller

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "scara_mj_plugin_example"
SCRIPT = Path(sys.executable).with_name("scara-mj")


def scara(*argv, cwd=None, timeout=900):
    exe = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "scara_mj.apps.cli"]
    return subprocess.run([*exe, *map(str, argv)], capture_output=True, text=True, timeout=timeout, cwd=cwd)


def one_line(r) -> str:
    """The one line of stderr (beside the compile notice: a new plug-in kernel compiles once)."""
    lines = [ln for ln in r.stderr.strip().splitlines() if ln != COMPILING_NOTICE]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


HOLD = """
[trajectory]
type = "hold"
q0 = [0.0, 0.0, 0.0]
target = [0.3, 0.5, 0.05]
duration = 0.05
"""

PD_MODULE = """
import numpy as np
from scara_mj import Controller


class PD(Controller):
    gain = {gain}

    def __call__(self, t, q, qd, ref):
        return self.gain * (ref.q - q) + 0.5 * (ref.qd - qd) + self.model.G(q)
"""


def line_of(source: str, marker: str) -> int:
    """The line number of ``marker`` in ``source`` (as the module written from it numbers it)."""
    return next(i for i, text in enumerate(source.splitlines(), 1) if marker in text)


def scenario(folder: Path, spec: str, module: str | None = None, name: str = "my_ctrl") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    if module is not None:
        (folder / f"{name}.py").write_text(textwrap.dedent(module))
    f = folder / "s.toml"
    f.write_text(f'name = "{folder.name}"\n[controller]\nname = "{spec}"\n' + HOLD)
    return f


@pytest.fixture
def clean_modules():
    """The module names these tests import, forgotten afterwards (one process runs them all)."""
    before = set(sys.modules)
    yield
    for name in set(sys.modules) - before:
        if name in ("my_ctrl", "helpers", "other_ctrl", "kern_ctrl", "diag_ctrl", "kexc_ctrl"):
            sys.modules.pop(name, None)


# ---- 13. a module beside a scenario is that file ----------------------------------------------------
def test_two_scenario_folders_with_a_module_of_the_same_name_are_not_mixed_up(tmp_path, clean_modules):
    a = scenario(tmp_path / "a", "my_ctrl:PD", PD_MODULE.format(gain=5.0))
    b = scenario(tmp_path / "b", "my_ctrl:PD", PD_MODULE.format(gain=7.0))
    ca = scenario_controller(load_scenario(a))
    assert Path(inspect.getfile(type(ca))) == (tmp_path / "a" / "my_ctrl.py").resolve() and ca.gain == 5.0
    # b's controller is b's file or nothing: today's main silently gave a's (the module cache)
    with pytest.raises(ValueError) as e:
        scenario_controller(load_scenario(b))
    msg = str(e.value)
    assert f"module 'my_ctrl' was imported from {(tmp_path / 'a' / 'my_ctrl.py').resolve()}" in msg
    assert f"not the file beside the scenario {(tmp_path / 'b' / 'my_ctrl.py').resolve()}" in msg
    assert "rename your module" in msg and "\n" not in msg
    # a again: the same module, found as before
    assert type(scenario_controller(load_scenario(a))) is type(ca)


def test_two_scenario_folders_in_one_command_are_refused_naming_both(tmp_path):
    a = scenario(tmp_path / "a", "my_ctrl:PD", PD_MODULE.format(gain=5.0))
    b = scenario(tmp_path / "b", "my_ctrl:PD", PD_MODULE.format(gain=7.0))
    r = scara("compare", "--scenario", a, "--scenario", b, "--controllers", "my_ctrl:PD", "--no-progress")
    line = one_line(r)
    assert r.returncode == 2
    assert (
        str((tmp_path / "a" / "my_ctrl.py").resolve()) in line
        and str((tmp_path / "b" / "my_ctrl.py").resolve()) in line
    )


def test_a_module_named_like_a_standard_one_names_the_file_imported(tmp_path, clean_modules):
    f = scenario(tmp_path / "c", "signal:PD", PD_MODULE.format(gain=5.0), name="signal")
    with pytest.raises(ValueError) as e:
        scenario_controller(load_scenario(f))
    msg = str(e.value)
    assert f"module 'signal' was imported from {Path(signal.__file__).resolve()}" in msg
    assert f"not the file beside the scenario {(tmp_path / 'c' / 'signal.py').resolve()}" in msg
    assert "rename your module" in msg and "has no attribute" not in msg


def test_a_neighbour_the_module_imports_is_the_file_beside_it(tmp_path, clean_modules):
    helper = "GAIN = {g}\n"
    user = "import numpy as np\nfrom helpers import GAIN\n" + textwrap.dedent(PD_MODULE.format(gain="GAIN")).replace(
        "import numpy as np\n", ""
    )
    a = scenario(tmp_path / "a", "my_ctrl:PD", user)
    (tmp_path / "a" / "helpers.py").write_text(helper.format(g=5.0))
    b = scenario(tmp_path / "b", "other_ctrl:PD", user, name="other_ctrl")
    (tmp_path / "b" / "helpers.py").write_text(helper.format(g=7.0))
    assert scenario_controller(load_scenario(a)).gain == 5.0
    with pytest.raises(ValueError) as e:  # main: b ran with a's helpers (GAIN 5)
        scenario_controller(load_scenario(b))
    msg = str(e.value)
    assert f"{(tmp_path / 'b' / 'other_ctrl.py').resolve()} imports 'helpers'" in msg
    assert (
        str((tmp_path / "a" / "helpers.py").resolve()) in msg and str((tmp_path / "b" / "helpers.py").resolve()) in msg
    )


def test_a_missing_attribute_names_the_file_the_module_came_from(tmp_path, clean_modules):
    f = scenario(tmp_path / "d", "my_ctrl:Nope", PD_MODULE.format(gain=5.0))
    with pytest.raises(ValueError) as e:
        scenario_controller(load_scenario(f))
    assert (
        f"module 'my_ctrl' (imported from {(tmp_path / 'd' / 'my_ctrl.py').resolve()}) has no attribute 'Nope'"
        in str(e.value)
    )


# ---- 16. the compiled law against __call__ ------------------------------------------------------------
KERNEL_MODULE = '''
import numpy as np
from scara_mj import Controller, PluginLaw, plugin_kernel
from scara_mj.model import closed_form as cf


@plugin_kernel
def pd_gravity(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):
    T = np.empty(cf.N_TERMS)
    cf.terms_into(constants, q, qd, T)
    for i in range(3):
        u[i] = params[i] * (rq[i] - q[i]) + params[3 + i] * (rqd[i] - qd[i]) + T[18 + i]
    return 0


@plugin_kernel
def raising(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):
    for i in range(3):
        u[i] = 0.0
    if t > 0.02:
        raise ValueError("kernel gave up")  # here: kernel
    return 0


class FastPD(Controller):
    def __init__(self):
        self.kp = np.array([4.0, 4.0, 150.0])
        self.kd = np.array([0.5, 0.25, 7.0])
        self.state = np.zeros(1)

    def __call__(self, t, q, qd, ref):
        return self.kp * (ref.q - q) + self.kd * (ref.qd - qd) + self.model.G(q)

    def compiled_law(self):
        return PluginLaw(pd_gravity, self.model.constants, np.concatenate([self.kp, self.kd]), self.state)


class ShortParams(FastPD):
    """kd left out of params: the kernel reads params[3..6] of a 3-entry array."""

    def compiled_law(self):
        return PluginLaw(pd_gravity, self.model.constants, self.kp, self.state)


class OtherGains(FastPD):
    """The kernel runs with kd doubled: not __call__'s law."""

    def compiled_law(self):
        return PluginLaw(pd_gravity, self.model.constants, np.concatenate([self.kp, 2 * self.kd]), self.state)


class Raising(FastPD):
    def compiled_law(self):
        return PluginLaw(raising, self.model.constants, self.kp, self.state)


class DiagMismatch(FastPD):
    def diagnostics(self):
        return {"calls": 0.0}

    def compiled_law(self):
        return PluginLaw(pd_gravity, self.model.constants, np.concatenate([self.kp, self.kd]), self.state,
                         ("steps",), np.array([0]))
'''


@pytest.fixture
def kern(tmp_path, clean_modules):
    (tmp_path / "kern_ctrl.py").write_text(KERNEL_MODULE)
    sys.path.insert(0, str(tmp_path))
    try:
        import kern_ctrl

        yield kern_ctrl
    finally:
        sys.path.remove(str(tmp_path))


def test_check_plugin_passes_the_example_plugin_and_a_correct_kernel(kern):
    from scara_mj import check_plugin

    sys.path.insert(0, str(EXAMPLE))
    try:
        from scara_plugin_example.controller import FeedforwardPD

        rep = check_plugin(FeedforwardPD(), "paper_path", steps=300)
    finally:
        sys.path.remove(str(EXAMPLE))
    assert rep.steps == 300 and rep.max_q <= 1e-11 and rep.bounds_checked
    assert rep.diagnostics == ("steps", "model_changes", "max_error")
    rep = check_plugin(kern.FastPD, steps=200)
    assert rep.steps == 200 and rep.max_q <= 1e-11 and "agree over 200 steps" in str(rep)


def test_a_kernel_reading_past_its_params_is_named_by_check_plugin(kern):
    from scara_mj import check_plugin
    from scara_mj.sim.plugin_check import PluginMismatch

    sc = load_scenario(scenario_path("paper_path"))
    # (the compiled engine runs it, on whatever memory follows the 3 entries, without a word)
    with pytest.raises(PluginMismatch) as e:
        check_plugin(kern.ShortParams, sc)
    assert e.value.step == 0 and "indexes past the end of an array at step 0" in str(e.value)
    assert "params has 3 entries" in str(e.value)


def test_a_kernel_that_is_not_its_call_is_named_at_the_first_step_and_joint(kern):
    from scara_mj import check_plugin
    from scara_mj.sim.plugin_check import PluginMismatch

    sc = load_scenario(scenario_path("paper_path"))
    a = run(sc, controller=kern.OtherGains(), engine="python", duration=0.01)
    b = run(sc, controller=kern.OtherGains(), engine="compiled", duration=0.01)
    # the truth, from the two engines run apart: the first step and joint whose command differs
    bad = np.abs(a.tau_cmd - b.tau_cmd) > 1e-9 * np.maximum(1.0, np.abs(a.tau_cmd))
    k, i = np.argwhere(bad)[0]
    with pytest.raises(PluginMismatch) as e:
        check_plugin(kern.OtherGains, sc, steps=10)
    msg = str(e.value)
    joint = ("theta1", "theta2", "d3")[i]
    assert e.value.step == k and f"differ first at step {k} (t = {k * 1e-3:.4f} s), command of {joint}" in msg
    assert f"Python __call__ {a.tau_cmd[k, i]:.9g}, compiled law {b.tau_cmd[k, i]:.9g}" in msg


def test_check_plugin_from_the_command_line(tmp_path):
    f = scenario(tmp_path / "e", "kern_ctrl:ShortParams", KERNEL_MODULE, name="kern_ctrl")
    r = scara("check-plugin", f, "--steps", "50")
    assert r.returncode == 1 and "FAIL" in one_line(r) and "indexes past the end of an array at step 0" in r.stderr
    r = scara("check-plugin", f, "--controller", "kern_ctrl:FastPD", "--steps", "50")
    assert r.returncode == 0, r.stderr
    assert "the Python and the compiled engine agree over 50 steps" in r.stdout


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_diagnostic_names_that_differ_between_the_engines_are_refused(kern, engine):
    sc = load_scenario(scenario_path("paper_path"))
    with pytest.raises(ValueError) as e:
        run(sc, controller=kern.DiagMismatch(), engine=engine, duration=0.01)
    assert "diagnostics() gives ('calls',) but its PluginLaw.diag_names are ('steps',)" in str(e.value)


def test_a_kernel_that_raises_in_the_compiled_engine_stops_the_run(kern, tmp_path):
    sc = load_scenario(scenario_path("paper_path"))
    with pytest.raises(ControllerError) as e:  # main: the run went on, printing "Exception ignored"
        run(sc, controller=kern.Raising(), engine="compiled", duration=0.1)
    msg = str(e.value)
    assert "its compiled kernel raised ValueError: kernel gave up" in msg
    assert f"(at {tmp_path / 'kern_ctrl.py'}:{line_of(KERNEL_MODULE, 'here: kernel')}, in raising)" in msg


# ---- 17. the compile notice only when something compiles ----------------------------------------------------
def test_the_compile_notice_is_not_printed_when_nothing_compiles(tmp_path):
    f = scenario(tmp_path / "f", "kern_ctrl:FastPD", KERNEL_MODULE, name="kern_ctrl")
    for out in ("o1", "o2"):  # (the first may compile: a kernel seen for the first time)
        r = scara("simulate", f, "--out", tmp_path / out, "--engine", "compiled", "--no-progress")
        assert r.returncode in (0, 1) and "loop engine: compiled" in r.stdout, r.stderr  # 1: the hold's verdict
    again = r
    assert COMPILING_NOTICE not in again.stderr  # main: printed again (the kernel's C wrapper compiled)
    sweep = tmp_path / "small.toml"
    sweep.write_text(
        'name = "small"\nscenario = "paper_path"\nmode = "grid"\nduration = 2.0\nsuccess_error = 1e-3\n'
        '[parameters]\npayload_mass = { values = [0.0, 0.03] }\ncontroller = { values = ["pd"] }\n'
    )
    for out in ("s1", "s2"):
        r = scara("sweep", sweep, "--out", tmp_path / out, "--workers", "1", "--no-progress")
        assert r.returncode == 0, r.stderr
    assert COMPILING_NOTICE not in r.stderr  # main: numba's typed-list helpers announced every time


# ---- 18. an exception inside a plug-in: its file and line, and --traceback ----------------------------
RAISING = """
import numpy as np
from scara_mj import Controller


class PD(Controller):
    def __call__(self, t, q, qd, ref):
        if t > 0.0105:
            return self.gain_table[3]  # here: call (no such attribute)
        return np.zeros(3)


class BadDiag(PD):
    def diagnostics(self):
        raise RuntimeError("sensor offline")  # here: diagnostics


class BadLaw(PD):
    def compiled_law(self):
        return {}["law"]  # here: law
"""


def test_an_exception_inside_a_plugin_names_its_file_and_line(tmp_path):
    f = scenario(tmp_path / "g", "my_ctrl:PD", RAISING)
    path = (tmp_path / "g" / "my_ctrl.py").resolve()
    r = scara("simulate", f, "--out", tmp_path / "o", "--no-progress")
    line = one_line(r)
    assert r.returncode == 1 and "AttributeError" in line
    assert f"(at {path}:{line_of(RAISING, 'here: call')}, in __call__)" in line
    f.write_text(f.read_text().replace("my_ctrl:PD", "my_ctrl:BadDiag"))
    line = one_line(scara("simulate", f, "--out", tmp_path / "o2", "--no-progress"))
    assert "diagnostics() failed at t = 0.0000 s: RuntimeError: sensor offline" in line
    assert f"(at {path}:{line_of(RAISING, 'here: diagnostics')}, in diagnostics)" in line
    f.write_text(f.read_text().replace("my_ctrl:BadDiag", "my_ctrl:BadLaw"))
    r = scara("simulate", f, "--out", tmp_path / "o3", "--no-progress")  # main: a KeyError traceback
    assert (
        r.returncode == 2
        and f"KeyError: 'law' (at {path}:{line_of(RAISING, 'here: law')}, in compiled_law)" in one_line(r)
    )


def test_an_import_error_of_a_plugin_names_its_file_and_line(tmp_path):
    f = scenario(tmp_path / "h", "my_ctrl:PD", "import numpy\n\nGAIN = 1 / 0\n")
    line = one_line(scara("simulate", f, "--out", tmp_path / "o", "--no-progress"))
    assert "importing 'my_ctrl' failed: ZeroDivisionError: division by zero" in line
    assert f"(at {(tmp_path / 'h' / 'my_ctrl.py').resolve()}:3, in <module>)" in line


@pytest.mark.parametrize("where", ["before", "after"])
def test_traceback_prints_the_whole_traceback_then_the_line(tmp_path, where):
    f = scenario(tmp_path / "i", "my_ctrl:PD", RAISING)
    path = (tmp_path / "i" / "my_ctrl.py").resolve()
    args = ["simulate", f, "--out", tmp_path / "o", "--no-progress"]
    r = scara(*(["--traceback", *args] if where == "before" else [*args, "--traceback"]))
    assert r.returncode == 1, r.stderr
    err = r.stderr.strip().splitlines()
    assert err[0] == "Traceback (most recent call last):"
    assert f'File "{path}", line {line_of(RAISING, "here: call")}, in __call__' in r.stderr  # the plug-in's frame
    assert err[-1].startswith("scara-mj simulate: run stopped: controller 'PD' failed at t = 0.0110 s")


# ---- a new user's trial: a raising kernel, check-plugin on it, the exception's class ----------------
KEXC_MODULE = """
import numpy as np
from scara_mj import Controller, PluginLaw, plugin_kernel
from scara_mj.model import closed_form as cf


@plugin_kernel
def pd_gravity(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):
    T = np.empty(cf.N_TERMS)
    cf.terms_into(constants, q, qd, T)
    for i in range(3):
        u[i] = params[i] * (rq[i] - q[i]) + params[3 + i] * (rqd[i] - qd[i]) + T[18 + i]
    state[0] += 1.0
    if t > 0.05:
        raise ValueError("boom in kernel")  # here: kernel
    return 0


class FastPD(Controller):
    def __init__(self):
        self.gains = np.array([40.0, 40.0, 1500.0, 5.0, 2.5, 70.0])
        self.state = np.zeros(1)

    def __call__(self, t, q, qd, ref):
        self.state[0] += 1.0
        if t > 0.05:
            raise ValueError("boom in call")
        return self.gains[:3] * (ref.q - q) + self.gains[3:] * (ref.qd - qd) + self.model.G(q)

    def compiled_law(self):
        return PluginLaw(pd_gravity, self.model.constants, self.gains, self.state)


class KernelOnly(FastPD):
    # only the kernel raises: __call__ runs the whole way

    def __call__(self, t, q, qd, ref):
        return self.gains[:3] * (ref.q - q) + self.gains[3:] * (ref.qd - qd) + self.model.G(q)
"""


@pytest.fixture
def kexc(tmp_path, clean_modules):
    (tmp_path / "kexc_ctrl.py").write_text(KEXC_MODULE)
    sys.path.insert(0, str(tmp_path))
    try:
        import kexc_ctrl

        yield kexc_ctrl
    finally:
        sys.path.remove(str(tmp_path))


def test_a_raising_kernel_keeps_the_log_up_to_the_step_that_raised_as_python_does(kexc, tmp_path):
    sc = load_scenario(scenario_path("paper_path"))
    logs, msgs = {}, {}
    for engine in ("python", "compiled"):
        with pytest.raises(ControllerError) as e:
            run(sc, controller=kexc.FastPD(), engine=engine, duration=0.2)
        logs[engine], msgs[engine] = e.value.log, str(e.value)
    a, b = logs["python"], logs["compiled"]
    # t > 0.05 first at step 51 (dt = 1 ms): steps 0 .. 50 completed (main: 0 rows, nothing saved)
    assert len(a.t) == 51 and len(b.t) == 51
    assert a.t[-1] == b.t[-1] == pytest.approx(0.050, abs=1e-12)
    for x, y in ((a.q, b.q), (a.qd, b.qd), (a.tau_cmd, b.tau_cmd), (a.tau, b.tau), (a.tool, b.tool)):
        np.testing.assert_allclose(y, x, rtol=1e-9, atol=1e-11)
    assert "failed at t = 0.0510 s: ValueError: boom in call" in msgs["python"]
    where = f"(at {tmp_path / 'kexc_ctrl.py'}:{line_of(KEXC_MODULE, 'here: kernel')}, in pd_gravity)"
    assert f"its compiled kernel raised ValueError: boom in kernel {where} at t = 0.0510 s" in msgs["compiled"]


def test_check_plugin_on_a_raising_kernel_names_the_exception_and_the_step(tmp_path):
    f = scenario(tmp_path / "k", "kexc_ctrl:KernelOnly", KEXC_MODULE, name="kexc_ctrl")
    r = scara("check-plugin", f, "--steps", "200")
    line = one_line(r)  # main: exit 2, "zero-size array to reduction operation maximum ..."
    assert r.returncode == 1 and "zero-size array" not in line
    path = (tmp_path / "k" / "kexc_ctrl.py").resolve()
    assert "the compiled run stopped at step 51 (t = 0.0510 s), the Python run did not" in line
    assert f"ValueError: boom in kernel (at {path}:{line_of(KEXC_MODULE, 'here: kernel')}, in pd_gravity)" in line


DIVIDING = """
import numpy as np
from scara_mj import Controller


class PD(Controller):
    def __call__(self, t, q, qd, ref):
        if t > 0.0105:
            return np.zeros(3) + 1.0 / 0.0  # here: divide
        return np.zeros(3)
"""


@pytest.mark.parametrize(
    "body, shown",
    [
        ("1.0 / 0.0", "ZeroDivisionError: float division by zero"),
        ("np.linalg.inv(np.zeros((3, 3)))[0]", "LinAlgError: Singular matrix"),
        ("int('x')", "ValueError: invalid literal for int() with base 10: 'x'"),
    ],
)
def test_a_plugin_exception_is_shown_with_its_class(tmp_path, body, shown):
    f = scenario(tmp_path / "z", "my_ctrl:PD", DIVIDING.replace("1.0 / 0.0", body))
    line = one_line(scara("simulate", f, "--out", tmp_path / "o", "--no-progress"))
    # main: "failed at t = 0.0110 s: float division by zero (at ...)", the class left out
    where = f"(at {(tmp_path / 'z' / 'my_ctrl.py').resolve()}:{line_of(DIVIDING, 'here')}, in __call__)"
    assert f"controller 'PD' failed at t = 0.0110 s: {shown} {where}" in line
