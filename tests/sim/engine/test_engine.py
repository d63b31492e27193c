"""The compiled engine's declarations (scara_mj.sim.engine): the slot layout and the generated
unpack, the law read again after an explicit change, hooks and diagnostics as declared, the
compile announcement of the Python API."""

from __future__ import annotations

import re
import sys
import warnings

import numpy as np
import pytest

from scara_mj.control.controllers import make_controller
from scara_mj.control.laws import LAW_FIELDS, LawArgs
from scara_mj.control.trajectory import Hold, Quintic, Segment, Trajectory
from scara_mj.model.params import preset
from scara_mj.sim import Hook, Simulation
from scara_mj.sim.engine import compiled_engine_blockers, layout

P = preset("paper")
TRAJ = Trajectory([Quintic([0.1, 0.4, 0.02], [0.6, -0.3, 0.07], 0.4), Hold([0.6, -0.3, 0.07], 0.2)])


def test_the_unpack_module_is_what_the_declaration_generates():
    assert layout.UNPACK_FILE.read_text() == layout.unpack_source()
    assert layout.main(["--check"]) == 0


def test_every_declared_field_has_one_column_and_the_tables_are_dense():
    declared = [(g, name) for g, _, fields in layout.GROUPS for name, _ in fields]
    assert sorted(layout.COLUMNS) == sorted(declared)
    for table, size in (("A", layout.N_ARRAYS), ("SI", layout.N_INTS), ("SF", layout.N_FLOATS)):
        idx = sorted(c.index for c in layout.COLUMNS.values() if c.table == table)
        assert idx == list(range(size))  # each column used once, none skipped
    assert LawArgs._fields == tuple(name for name, _ in LAW_FIELDS)


def test_a_packed_row_holds_each_arrays_address_and_shape():
    t = layout.SlotTable(2)
    q = np.zeros((7, 3))
    t.put_field(1, "log", "q", q)
    col = layout.COLUMNS[("log", "q")]
    assert t.A[1, col.index] == q.ctypes.data
    assert t.D[1, col.index].tolist() == [7, 3, 0]
    t.put_field(1, "law", "max_iter", 8)
    assert t.SI[1, layout.COLUMNS[("law", "max_iter")].index] == 8


@pytest.mark.parametrize(
    "bad, got",
    [(np.zeros((7, 3), dtype=np.float32), "float32"), (np.zeros(7), "float64 (7,)"), (np.zeros((3, 7)).T, "float64")],
)
def test_an_array_of_another_layout_is_refused_naming_the_field(bad, got):
    t = layout.SlotTable(1)
    with pytest.raises(
        ValueError, match=rf"log\.q: expected a C-contiguous float64 array of 2 dimension\(s\), got {re.escape(got)}"
    ):
        t.put_field(0, "log", "q", bad)


def _run_with_change(change, engine="compiled"):
    sim = Simulation(P, make_controller("lqr"), TRAJ, duration=0.6, engine=engine)
    sim.reset()
    sim.step(200)
    if change is not None:
        change(sim.controller)
    sim.step(sim.n_steps - sim.k)
    return sim.log


def _assign(c):
    c.K = 0.5 * c.K


def _in_place(c):
    c.K[0, 0] *= 0.5


@pytest.mark.parametrize("change", [_assign, _in_place], ids=["assigned", "in place"])
def test_a_gain_changed_mid_run_acts_in_the_compiled_engine_as_in_python(change):
    """Truth: the Python engine, which calls the controller every step. An assignment of a
    LawParameter (law_changed) and an edit in place of the shared array both reach the law."""
    compiled, python, unchanged = _run_with_change(change), _run_with_change(change, "python"), _run_with_change(None)
    assert not np.array_equal(compiled.tau, unchanged.tau)  # the change acted
    np.testing.assert_allclose(compiled.tau, python.tau, rtol=0, atol=1e-9 * np.abs(python.tau).max())


def test_assigning_a_law_parameter_counts_and_stores_a_shared_array():
    c = make_controller("pd")
    v = c.law_version
    c.kp = [1.0, 2.0, 3.0]
    assert c.law_version == v + 1
    assert isinstance(c.kp, np.ndarray) and c.kp.dtype == np.float64 and c.kp.flags.c_contiguous
    c.kp += 1.0  # the same array, edited in place: the law reads it, no new version needed
    assert c.law_version == v + 1
    c.dt = 0.001  # not a law parameter: nothing counted
    assert c.law_version == v + 1


class _EveryStep(Hook):
    def __call__(self, t, plant, controller):
        return None


class _Timed(Hook):
    acts_every_step = False

    def next_time(self, t):
        return 0.1 if t <= 0.1 else float("inf")


def test_a_hook_declares_whether_it_acts_every_step():
    sim = Simulation(P, make_controller("pd"), TRAJ, duration=0.6)
    sim.reset()
    assert any("acts every step" in b for b in compiled_engine_blockers(sim.plant, sim.controller, [_EveryStep()]))
    assert compiled_engine_blockers(sim.plant, sim.controller, [_Timed()]) == []
    log = Simulation(P, make_controller("pd"), TRAJ, duration=0.6, hooks=[_Timed()]).run()
    assert log.meta["engine"] == "compiled"
    log = Simulation(P, make_controller("pd"), TRAJ, duration=0.6, hooks=[lambda t, p, c: None]).run()
    assert log.meta["engine"] == "python"


def test_a_built_in_subclass_with_other_diagnostics_runs_python_and_logs_them():
    from scara_mj.control.controllers.pd import PDGravityController

    class Counting(PDGravityController):
        def diagnostics(self):
            return {"calls": 1.0}

    c = Counting()
    sim = Simulation(P, c, TRAJ, duration=0.3)
    sim.reset()
    reasons = compiled_engine_blockers(sim.plant, c, [])
    assert any("diagnostics() gives ('calls',)" in r for r in reasons)
    log = sim.run()
    assert log.meta["engine"] == "python" and np.all(log.diagnostics["calls"] == 1.0)


def test_the_python_api_warns_once_per_process_when_a_kernel_compiles(monkeypatch):
    """A compilation inside warn_compiling (what Stepper.set wraps its first kernel call in)
    issues one CompilingWarning per process, which the caller can silence; a load from the
    cache, or a second compilation, says nothing; inside the command line's own notice
    (announce_compiling) nothing is added."""
    import numba

    from scara_mj import CompilingWarning, _numba

    monkeypatch.setattr(_numba, "_WARNED", [False])

    def fresh():
        return numba.njit(lambda x: x + 1)  # a new function: compiled at its first call

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        with _numba.warn_compiling():
            fresh()(1)
        with _numba.warn_compiling():
            fresh()(2)
    assert [x.category for x in w] == [CompilingWarning]
    assert "compiling the numba kernels" in str(w[0].message)
    assert w[0].filename == __file__  # it points at the caller's line, not numba's
    monkeypatch.setattr(_numba, "_WARNED", [False])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        with _numba.announce_compiling(stream=sys.stderr), _numba.warn_compiling():
            fresh()(3)
    assert w == []


class _MovingTarget(Segment):
    """A live reference: a hold at a target the test moves during the run."""

    label, duration, live = "moving target", 0.0, True

    def __init__(self, q):
        self.q = np.asarray(q, float).copy()

    def sample(self, t):
        return self.q.copy(), np.zeros(3), np.zeros(3)


@pytest.mark.parametrize("name", ["pd", "sdre"])
def test_a_live_reference_moved_mid_run_is_followed_alike_by_both_engines(name):
    """Truth: the Python engine, which samples the reference every step; the compiled engine
    samples a live reference per stretch and must see the move at the next step."""
    logs = {}
    for engine in ("python", "compiled"):
        target = _MovingTarget([0.3, 0.2, 0.05])
        sim = Simulation(P, make_controller(name), target, duration=0.4, engine=engine, q0=[0.3, 0.2, 0.05])
        sim.reset()
        for k in range(400):
            if k == 150:
                target.q[:] = [0.5, -0.1, 0.08]
            sim.step(1, force=np.zeros(3))
        logs[engine] = sim.log
    a, b = logs["python"], logs["compiled"]
    assert b.meta["engine"] == "compiled"
    np.testing.assert_array_equal(a.q_ref, b.q_ref)
    assert a.q_ref[149, 0] == 0.3 and a.q_ref[150, 0] == 0.5  # the move, at the step it was made
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=1e-9 * np.abs(a.tau).max())


def test_the_generator_runs_as_a_module_without_warnings():
    """``python -m scara_mj.sim.engine.generate --check`` (what the docs say to run): exit 0,
    nothing on stderr even with warnings as errors; a bad argument is the usage line, exit 2."""
    import subprocess

    ok = subprocess.run([sys.executable, "-W", "error", "-m", "scara_mj.sim.engine.generate", "--check"],
                        capture_output=True, text=True, timeout=300)  # fmt: skip
    assert ok.returncode == 0 and ok.stderr == "", ok.stderr
    bad = subprocess.run([sys.executable, "-m", "scara_mj.sim.engine.generate", "--foo"],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert (
        bad.returncode == 2 and bad.stderr.strip() == "usage: python -m scara_mj.sim.engine.generate --write | --check"
    )
