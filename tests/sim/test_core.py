"""The step-wise simulation core: stepping equals running, forces from outside, reset."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_mj.control import make_controller
from scara_mj.control.trajectory import Quintic, Trajectory
from scara_mj.model.params import preset
from scara_mj.sim import AnalyticPlant, Simulation, SimulationError, simulate

P = preset("paper")
TRAJ = Trajectory([Quintic([0.0, 0.3, 0.05], [0.4, 0.6, 0.1], 0.3)])


def _logs_equal(a, b):
    for k in ("t", "q", "qd", "q_ref", "tau_cmd", "tau", "tool"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("name", ["pd", "sdre"])
def test_stepping_in_pieces_equals_one_run(name, engine):
    # Same noise and delay: steps of 1, 7 and the rest give the log of run(), bit for bit.
    kw = dict(duration=0.4, noise_std=(1e-4, 1e-4, 1e-5), delay_steps=2, seed=5, engine=engine)
    ref = simulate(P, make_controller(name), TRAJ, **kw)
    sim = Simulation(P, make_controller(name), TRAJ, **kw)
    sim.reset()
    sim.step(1)
    sim.step(7)
    assert sim.k == 8 and math.isclose(sim.time, 8e-3)
    sim.step(sim.n_steps - sim.k)
    assert sim.done
    _logs_equal(sim.log, ref)
    assert sim.log.meta["engine"] == ref.meta["engine"] == engine


def test_forces_from_outside_follow_the_closed_form():
    # No controller: the agent's force at every step. Hinges at rest with no hinge force stay
    # at rest (no gravity on them, no Coriolis at zero velocity); the quill is a mass on the
    # paper's z spring k3 under gravity, a harmonic oscillator with a closed-form solution.
    k3, m3, g = P.stiffness[2], P.quill_mass, 9.81
    assert P.spring_ref[2] == 0.0 and P.damping == (0.0, 0.0, 0.0) and P.gravity == (0.0, 0.0, -g)
    # d3 is positive down, so gravity pushes it: m3 z'' = f + m3 g - k3 z.
    f = -m3 * g + k3 * 0.1  # a constant quill force: equilibrium at z = 0.1 m
    z0, w = 0.05, math.sqrt(k3 / m3)
    sim = Simulation(P, None, q0=[0.2, 0.5, z0], duration=1.0)
    sim.reset()
    for _ in range(1000):
        sim.step(1, force=[0.0, 0.0, f])
    log = sim.log
    z_exact = 0.1 + (z0 - 0.1) * np.cos(w * log.t)
    np.testing.assert_allclose(log.q[:, 2], z_exact, atol=1e-9)
    np.testing.assert_allclose(log.q[:, :2], [[0.2, 0.5]] * len(log.t), atol=1e-12)
    # forces from outside run compiled too, and give the Python step's log bit for bit
    assert log.meta["controller"] == "external" and log.meta["engine"] == "compiled"
    py = Simulation(P, None, q0=[0.2, 0.5, z0], duration=1.0, engine="python")
    py.reset()
    for _ in range(1000):
        py.step(1, force=[0.0, 0.0, f])
    assert py.log.meta["engine"] == "python"
    for name in ("q", "qd", "tau", "tau_cmd", "tool"):
        np.testing.assert_array_equal(getattr(py.log, name), getattr(log, name), err_msg=name)


def test_a_zero_residual_reproduces_the_controller():
    kw = dict(duration=0.3, seed=1, engine="python")
    ref = simulate(P, make_controller("sdre"), TRAJ, **kw)
    sim = Simulation(P, make_controller("sdre"), TRAJ, **kw)
    sim.reset()
    while not sim.done:
        sim.step(1, force=np.zeros(3))
    _logs_equal(sim.log, ref)


def test_a_residual_is_added_to_the_controllers_force():
    sim = Simulation(P, make_controller("pd"), TRAJ, duration=0.05, plant=AnalyticPlant(P))
    other = Simulation(P, make_controller("pd"), TRAJ, duration=0.05, plant=AnalyticPlant(P))
    sim.reset()
    other.reset()
    sim.step(1, force=[0.01, -0.02, 0.5])
    other.step(1)
    np.testing.assert_allclose(sim.log.tau_cmd[0] - other.log.tau_cmd[0], [0.01, -0.02, 0.5], rtol=0, atol=1e-15)


def test_stepping_past_the_duration_extends_the_log():
    sim = Simulation(P, make_controller("pd"), TRAJ, duration=0.01)
    sim.reset()
    sim.step(25)
    log = sim.log
    assert len(log) == 25
    np.testing.assert_allclose(log.t, np.arange(25) * 1e-3)
    np.testing.assert_allclose(log.q_ref[-1], TRAJ.sample(0.024)[0])


def test_reset_with_a_seed_is_reproducible():
    sim = Simulation(P, make_controller("pd"), TRAJ, duration=0.1, noise_std=(1e-3, 1e-3, 1e-4))
    a = (sim.reset(seed=3), sim.step(100), sim.log)[-1]
    b = (sim.reset(seed=3), sim.step(100), sim.log)[-1]
    c = (sim.reset(seed=4), sim.step(100), sim.log)[-1]
    _logs_equal(a, b)
    assert not np.array_equal(a.tau_cmd, c.tau_cmd)


@pytest.mark.parametrize(
    "force, match", [([1.0, 2.0], "force"), ([np.nan, 0, 0], "force"), ([np.inf, 0, 0], "force"), ("abc", "force")]
)
def test_bad_forces_are_refused_by_name(force, match):
    sim = Simulation(P, None, q0=[0.0, 0.5, 0.05], duration=0.1)
    sim.reset()
    with pytest.raises(ValueError, match=match):
        sim.step(1, force=force)
    assert sim.k == 0


def test_without_a_controller_every_step_needs_a_force():
    sim = Simulation(P, None, q0=[0.0, 0.5, 0.05], duration=0.1)
    with pytest.raises(ValueError, match="force: required"):
        sim.step(1)
    with pytest.raises(ValueError, match="q0: required"):
        Simulation(P, None)
    with pytest.raises(ValueError, match="n = -1"):
        sim.step(-1, force=[0, 0, 0])
    # the compiled engine takes forces from outside (the same steps as the Python engine's, bit
    # for bit: no law, one mj_step each); a plant without MuJoCo handles it cannot
    runs = {}
    for engine in ("compiled", "python"):
        sim = Simulation(P, None, q0=[0.0, 0.5, 0.05], duration=0.1, engine=engine)
        sim.reset()
        for k in range(40):
            sim.step(1, force=[0.2 * np.sin(0.1 * k), -0.1, 0.5])
        runs[engine] = sim.log
    assert len(runs["compiled"]) == len(runs["python"]) == 40
    for name in ("q", "qd", "tau"):
        assert np.array_equal(getattr(runs["compiled"], name), getattr(runs["python"], name)), name
    assert np.abs(runs["python"].q[-1] - runs["python"].q[0]).max() > 1e-4  # the forces moved it
    with pytest.raises(ValueError, match="engine = 'compiled' cannot run"):
        Simulation(P, None, q0=[0.0, 0.5, 0.05], engine="compiled", plant=AnalyticPlant(P)).reset()


def test_a_failing_step_keeps_the_log_so_far():
    class BrokenAfter3ms:
        def reset(self, model, dt): ...

        def __call__(self, t, q, qd, ref):
            return np.array([np.nan if t > 2.5e-3 else 0.0, 0.0, 0.0])

    sim = Simulation(P, BrokenAfter3ms(), q0=[0.0, 0.5, 0.05], duration=0.1, plant=AnalyticPlant(P))
    sim.reset()
    sim.step(3)
    with pytest.raises(SimulationError, match="non-finite") as e:
        sim.step(1)
    assert len(e.value.log) == 3 and "failed" in e.value.log.meta


def test_keep_qpos_full_is_a_boolean():
    with pytest.raises(TypeError, match=r"^keep_qpos_full: True or False, got str$"):
        Simulation(P, None, q0=[0.0, 0.5, 0.05], duration=0.01, keep_qpos_full="yes")
