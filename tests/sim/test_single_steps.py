"""Single steps with a force from outside (an environment's step) and steps taken two at a
time go through the same stepper (scara_mj.sim.engine) in stretches of one and of two steps.
The two must write the same log and end in the same state, bit for bit, for every built-in
law and for none, and a controller changed between steps must act at the next step in both."""

import numpy as np
import pytest

from scara_mj.control.controllers import make_controller
from scara_mj.control.trajectory import Hold, Quintic, Trajectory
from scara_mj.model.params import preset
from scara_mj.sim.core import Simulation

P = preset("paper")
TRAJ = Trajectory([Quintic([0.1, 0.4, 0.02], [0.6, -0.3, 0.07], 0.4), Hold([0.6, -0.3, 0.07], 0.2)])
CONTROLLERS = [
    None,
    ("pd", {}),
    ("computed_torque", {}),
    ("lqr", {}),
    ("lqr", {"integral": True}),
    ("sdre", {}),
    ("sdre", {"integral": True}),
]
FIELDS = ("q", "qd", "q_ref", "tau_cmd", "tau", "tool", "saturated")


def _sim(ctrl, delay=0):
    c = None if ctrl is None else make_controller(ctrl[0], **ctrl[1])
    return Simulation(P, c, TRAJ, duration=0.6, engine="compiled", delay_steps=delay, seed=3)


def _forces(n):
    rng = np.random.default_rng(0)
    return rng.uniform(-0.3, 0.3, (n, 3)) * np.asarray(P.force_limits)


def _same(a, b):
    la, lb = a.log, b.log
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(la, f), getattr(lb, f), err_msg=f)
    qa, qda = a.state
    qb, qdb = b.state
    np.testing.assert_array_equal(qa, qb)
    np.testing.assert_array_equal(qda, qdb)


@pytest.mark.parametrize("ctrl", CONTROLLERS, ids=lambda c: "none" if c is None else f"{c[0]}{'_i' if c[1] else ''}")
def test_packed_single_steps_equal_the_chunked_loop_bit_for_bit(ctrl):
    one, two = _sim(ctrl, delay=1), _sim(ctrl, delay=1)
    one.reset(), two.reset()
    f = _forces(one.n_steps)
    for k in range(0, one.n_steps, 2):  # the same force at steps k and k + 1 in both
        one.step(1, force=f[k])
        one.step(1, force=f[k])
        two.step(2, force=f[k])
    _same(one, two)


@pytest.mark.parametrize("change", ["reassign", "augmented", "in_place"])
def test_a_gain_changed_between_single_steps_acts_at_the_next_step(change):
    one, two = _sim(("lqr", {})), _sim(("lqr", {}))
    one.reset(), two.reset()
    f = _forces(one.n_steps)
    for k in range(0, one.n_steps, 2):
        if k == 300:
            for s in (one, two):
                if change == "reassign":
                    s.controller.K = 0.5 * s.controller.K
                elif change == "augmented":
                    s.controller.K *= 0.5  # (the same array, edited in place)
                else:
                    s.controller.K[:] *= 0.5  # the array alone: the law shares it
        one.step(1, force=f[k])
        one.step(1, force=f[k])
        two.step(2, force=f[k])
    _same(one, two)
    # and the change did act: the run differs from one without it
    ref = _sim(("lqr", {}))
    ref.reset()
    for k in range(0, ref.n_steps, 2):
        ref.step(2, force=f[k])
    assert not np.array_equal(ref.log.tau, one.log.tau)


def test_a_state_changed_between_single_steps_is_what_the_next_step_logs():
    """A caller may move the arm between steps (a push): the next packed step measures and
    logs the moved state, its tool point included, as the chunked loop does."""
    import mujoco

    one, two = _sim(("sdre", {})), _sim(("sdre", {}))
    one.reset(), two.reset()
    f = _forces(one.n_steps)
    for k in range(0, 200, 2):
        if k == 100:
            for s in (one, two):
                s.plant.d.qpos[0] += 0.05
        one.step(1, force=f[k])
        one.step(1, force=f[k])
        two.step(2, force=f[k])
    _same(one, two)
    m = one.plant.m
    d = mujoco.MjData(m)
    d.qpos[:3] = one.log.q[100]
    mujoco.mj_kinematics(m, d)
    np.testing.assert_array_equal(one.log.tool[100], d.site_xpos[one.plant.site])
    assert one.log.q[100, 0] - one.log.q[99, 0] > 0.04  # the push is in the log


def _truth(sim) -> np.ndarray:
    """q, qd and the tool point now, asked of the plant (the independent path)."""
    q, qd = sim.plant.state()
    return np.concatenate([q, qd, sim.plant.tool()])


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_observe_is_the_plants_state_and_tool_after_each_step_bit_for_bit(engine):
    """Simulation.step(observe=out): the compiled step writes q, qd and the tool point in its
    kernel call; they must be what plant.state() and plant.tool() give after the step,
    to the bit (the Python engine fills them from the plant), also after a push."""
    sim = Simulation(P, make_controller("sdre"), TRAJ, duration=0.6, engine=engine, seed=3)
    sim.reset()
    f = _forces(sim.n_steps)
    out = np.full(9, np.nan)
    for k in range(300):
        if k == 150:
            sim.plant.d.qpos[1] -= 0.03  # a push between steps
        sim.step(1, force=f[k], observe=out)
        np.testing.assert_array_equal(out, _truth(sim), err_msg=f"step {k}")
    sim.step(3, force=f[0], observe=out)  # several steps: a chunk, then the plant's values
    np.testing.assert_array_equal(out, _truth(sim))


def test_observe_after_zero_steps_reads_the_plant_not_the_last_compiled_step():
    sim = _sim(("pd", {}))
    sim.reset()
    out = np.zeros(9)
    sim.step(1, force=np.zeros(3), observe=out)
    sim.step(1, force=np.zeros(3), observe=out)
    sim.plant.d.qpos[0] += 0.1  # moved by hand; no step taken since
    sim.step(0, force=np.zeros(3), observe=out)
    np.testing.assert_array_equal(out, _truth(sim))


@pytest.mark.parametrize("bad", [np.zeros(8), np.zeros(9, dtype=np.float32), [0.0] * 9, np.zeros((1, 9))])
def test_observe_must_be_a_float64_array_of_nine(bad):
    sim = _sim(None)
    sim.reset()
    with pytest.raises(ValueError, match=r"observe: expected a float64 array of shape \(9,\)"):
        sim.step(1, force=np.zeros(3), observe=bad)
    assert sim.k == 0  # refused before stepping
