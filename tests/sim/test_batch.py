"""Many simulations in one batch: every log bit-identical to the same simulation run alone.

Truth: the serial engine (``Simulation.run``) on the same simulations; the batch runs their
compiled chunks in one parallel call and hands what needs Python to each one alone.
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_mj.control import Controller
from scara_mj.control.plugin_law import PluginLaw, plugin_kernel
from scara_mj.control.trajectory import Hold, Trajectory
from scara_mj.model import closed_form as cf
from scara_mj.model.params import preset
from scara_mj.scenarios import scenario_path, sweep_path
from scara_mj.sim.batch import run_batch, thread_count
from scara_mj.sim.core import Simulation
from scara_mj.sim.errors import SimulationError
from scara_mj.sim.scenario import build_simulation, load_scenario

FIELDS = ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tool", "saturated")


def _same(a, b):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape and np.array_equal(x, y), (f, np.max(np.abs(x.astype(float) - y.astype(float))))
    assert a.diagnostics.keys() == b.diagnostics.keys()
    for k in a.diagnostics:
        assert np.array_equal(a.diagnostics[k], b.diagnostics[k]), k
    assert a.events == b.events


@plugin_kernel
def _pd_kernel(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):
    T = np.empty(cf.N_TERMS)
    cf.terms_into(constants, q, qd, T)
    for i in range(3):
        u[i] = params[i] * (rq[i] - q[i]) + params[3 + i] * (rqd[i] - qd[i]) + T[18 + i]
    state[0] += 1.0
    return 0


class PluginPD(Controller):
    """A plug-in law (a kernel of its own): the batch runs it in its slot, one call alone."""

    def __init__(self):
        self.kp, self.kd, self.state = np.array([4.0, 4.0, 150.0]), np.array([0.5, 0.25, 7.0]), np.zeros(1)

    def reset(self, model, dt):
        super().reset(model, dt)
        self.state[:] = 0.0

    def __call__(self, t, q, qd, ref):
        self.state[0] += 1.0
        return self.kp * (ref.q - q) + self.kd * (ref.qd - qd) + self.model.G(q)

    def diagnostics(self):
        return {"steps": float(self.state[0])}

    def compiled_law(self):
        params = np.concatenate([self.kp, self.kd])
        return PluginLaw(_pd_kernel, self.model.constants, params, self.state, ("steps",), np.array([0]))


class PythonPD(Controller):
    """A controller with no compiled law: the batch runs it alone."""

    def __call__(self, t, q, qd, ref):
        return 20.0 * (ref.q - q) + 1.0 * (ref.qd - qd) + np.array([0.0, 0.0, -1.47])


def _sims(seed0: int = 0):
    sc = load_scenario(scenario_path("paper_path"))
    out = []
    for i, c in enumerate(["sdre", "lqr", "pd", "computed_torque", "sdre", "pd"]):
        settings = {"integral": True} if i >= 4 else {}
        s, _ = build_simulation(
            sc.with_controller(c, settings),
            plant_params=sc.params.with_payload(0.02 * i),
            seed=seed0 + i,
            noise_std=(1e-4, 1e-4, 1e-5) if i % 2 else (0.0, 0.0, 0.0),
            delay_steps=i % 3,
        )
        out.append(s)
    pp = load_scenario(scenario_path("pick_and_place"))  # hooks: grasp and release events
    out.append(build_simulation(pp, seed=seed0)[0])
    out.append(Simulation(preset("paper"), PluginPD(), Trajectory([Hold([0.2, 0.3, 0.1], 0.3)]), seed=seed0))
    out.append(Simulation(preset("paper"), PythonPD(), Trajectory([Hold([0.2, 0.3, 0.1], 0.3)]), seed=seed0))
    return out


@pytest.mark.parametrize("threads", [1, 2])
def test_a_batch_gives_every_simulation_the_log_it_has_alone(threads):
    alone = [s.run() for s in _sims()]
    done = []
    together = run_batch(_sims(), threads=threads, progress=done.append)
    assert len(together) == len(alone)
    for a, b in zip(alone, together):
        _same(a, b)
        assert b.meta["engine"] == a.meta["engine"]
    assert done == sorted(done) and done[-1] == len(alone)  # the count of runs done, rising to all
    assert together[-1].meta["engine"] == "python" and together[0].meta["engine"] == "compiled"
    assert together[-2].meta["engine"] == "compiled" and together[-2].diagnostics["steps"][-1] == len(together[-2])


def test_a_failing_simulation_stops_alone_with_its_partial_log():
    sims = _sims()[:3]
    # the second one's arm is far too heavy for its force limits: it cannot follow, but a
    # non-finite state is what stops a run: a NaN in the reference does that
    bad = sims[1]
    bad.trajectory = Trajectory([Hold([0.0, 0.0, 0.1], 0.5)])
    bad.q_init = np.array([np.nan, 0.0, 0.1])
    res = run_batch(sims, threads=2)
    assert isinstance(res[1], SimulationError) and res[1].log is not None
    alone = [s.run() for s in _sims()[:3:2]]
    _same(alone[0], res[0])
    _same(alone[1], res[2])


def test_bad_batches_are_refused():
    sims = _sims()[:2]
    with pytest.raises(ValueError, match="share a plant"):
        run_batch([sims[0], sims[0]])
    with pytest.raises(ValueError, match="at least one"):
        run_batch([])
    with pytest.raises(ValueError, match=r"threads = 0: an integer in \[1, 1024\]"):
        run_batch(sims, threads=0)
    assert thread_count(None) >= 1


def test_sweep_rows_in_batches_equal_the_rows_of_samples_run_one_by_one():
    from scara_mj.studies.sweep import METRIC_COLUMNS, load_sweep, run_sample, run_samples, sample_specs

    spec = load_sweep(sweep_path("robustness_random"))
    samples = sample_specs(spec)[:6] + [{**sample_specs(spec)[6], "raise": "a worker that fails"}]
    one = [run_sample(spec.scenario, s, 0.6, spec.success_error) for s in samples]
    many = run_samples(spec.scenario, samples, 0.6, spec.success_error, threads=2)
    for a, b in zip(one, many):
        assert a["status"] == b["status"] and a.get("error") == b.get("error")
        for c in METRIC_COLUMNS:
            if c != "wall_s":
                assert a.get(c) == b.get(c), (c, a.get(c), b.get(c))
    assert [r["status"] for r in many] == ["ok"] * 6 + ["failed"]


def test_a_sweep_on_the_pool_after_a_threaded_batch_in_the_same_process(tmp_path):
    """numba's OpenMP pool does not survive a fork: workers forked after a threaded batch
    must not start one (threads=1 runs the serial kernel), and do not crash."""
    import dataclasses

    from scara_mj.studies.sweep import load_sweep, run_sweep

    run_batch(_sims()[:2], threads=2)  # this process now has a thread pool
    spec = dataclasses.replace(load_sweep(sweep_path("robustness_random")), samples=4)
    summary = run_sweep(spec, tmp_path / "s", workers=2, progress=False, batch=2)
    assert summary["ok"] == 4 and summary["failed"] == 0


def test_run_batch_refuses_what_is_not_a_sequence_of_simulations():
    from scara_mj import run_batch

    with pytest.raises(TypeError, match=r"^sims: a sequence of Simulation, got NoneType$"):
        run_batch(None)
    with pytest.raises(TypeError, match=r"^sims\[0\]: a Simulation, got int$"):
        run_batch([1])


def test_run_batch_refuses_a_progress_that_is_not_callable():
    from scara_mj import run_batch

    with pytest.raises(TypeError, match=r"^progress: a callable .* or None, got int$"):
        run_batch([Simulation(preset("paper"), None, q0=[0.0, 0.5, 0.05], duration=0.01)], progress=5)
