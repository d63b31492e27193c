"""A physics blow-up is a failed run: both engines stop at the first step MuJoCo reports
unstable (its ``mjData.warning`` counters), keep the log of the steps before it and say what
blew up and when; batches, sweeps and the Gymnasium environments fail that run the same way.
The truth each test compares against is plain MuJoCo, run on the same MJCF with the same
forces."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.model.drives import pololu_37d_drives, with_drives
from scara_mj.model.mjcf import mjcf_text
from scara_mj.scenarios import scenario_path
from scara_mj.sim.core import Simulation
from scara_mj.sim.errors import SimulationUnstable
from scara_mj.sim.log import SimLog
from scara_mj.sim.plants import MotorPlant, MujocoPlant
from scara_mj.sim.scenario import build_simulation, load_scenario, run
from scara_mj.studies.sweep import run_sample, run_samples

W = mujoco.mjtWarning
WATCHED = (W.mjWARN_BADQPOS, W.mjWARN_BADQVEL, W.mjWARN_BADQACC, W.mjWARN_BADCTRL)
RATE = 100.0  # Hz: control and physics (one Euler step a control step)

STIFF = f"""
name = "stiff_euler"
[params]
preset = "paper"
stiffness = [0.0, 0.0, 1e9]
[controller]
name = "pd"
[trajectory]
type = "hold"
q0 = [0.0, 0.0, 0.0]
target = [1.0471975511965976, 0.5235987755982988, 0.15]
duration = 1.0
[sim]
duration = 1.0
control_rate = {RATE}
physics_rate = {RATE}
integrator = "Euler"
"""


def _hint() -> str:
    return (
        f'try a smaller timestep (physics_rate above {RATE:g} Hz) or the implicit integrator (integrator = "implicit")'
    )


@pytest.fixture()
def stiff(tmp_path, monkeypatch):
    """The stiff-Euler scenario's file; the working directory is tmp_path (MuJoCo would
    write its MUJOCO_LOG.TXT there)."""
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "stiff_euler.toml"
    path.write_text(STIFF)
    return path


def _plain_mujoco(params, rate, integrator, q0, taus, steps=None):
    """Plain MuJoCo on the run's MJCF from (q0, 0), ``taus[k]`` into ctrl at step k (the last
    one held after the rows run out): per step before it, (qpos[:3], qvel[:3]); and the first
    step at which a watched warning counter becomes non-zero, MuJoCo's time then, the warning
    and its lastinfo (None if none within ``steps``)."""
    m = mujoco.MjModel.from_xml_string(mjcf_text(params, timestep=1.0 / rate, integrator=integrator))
    d = mujoco.MjData(m)
    d.qpos[:3] = q0
    mujoco.mj_forward(m, d)
    states = []
    for k in range(steps if steps is not None else 10_000):
        states.append((d.qpos[:3].copy(), d.qvel[:3].copy()))
        d.ctrl[:3] = taus[min(k, len(taus) - 1)]
        t = float(d.time)
        mujoco.mj_step(m, d)
        hit = [w for w in WATCHED if d.warning[w].number > 0]
        if hit:
            return states, (k, t, int(hit[0]), int(d.warning[hit[0]].lastinfo))
    return states, None


def _check_against_mujoco(e: SimulationUnstable, sc) -> None:
    """The partial log of ``e``: every row finite, and MuJoCo's own first warning falls on
    the step right after it, at the time and for the DOF the message names."""
    log = e.log
    n = len(log)
    assert n == e.step >= 1
    for name in ("q", "qd", "tau_cmd", "tau", "tool"):
        assert np.isfinite(getattr(log, name)).all(), name
    states, first = _plain_mujoco(sc.params, RATE, "Euler", log.q[0], log.tau)
    assert first is not None
    k, t, w, info = first
    assert k == e.step  # the first step whose mj_step raised MuJoCo's counter
    assert abs(e.time - t) < 1e-12
    assert (e.warning_id, e.info) == (w, info) == (int(W.mjWARN_BADQACC), 2)
    for j in range(n):  # the log is MuJoCo's own trajectory up to there, bit for bit
        assert np.array_equal(log.q[j], states[j][0]) and np.array_equal(log.qd[j], states[j][1])
    assert str(e) == (
        f"simulation unstable at t = {t:.4f} s (step {k}): MuJoCo reported Nan, Inf or huge value in "
        f"QACC at DOF 2 (joint d3); the log keeps the {k} step{'s' if k != 1 else ''} before it; {_hint()}"
    )
    assert log.meta["failed"] == str(e)


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_blow_up_stops_the_run_at_mujocos_first_warning(stiff, engine, capfd):
    sc = load_scenario(stiff)
    with pytest.raises(SimulationUnstable) as ei:
        run(sc, engine=engine)
    e = ei.value
    assert e.log.meta["engine"] == engine
    # MuJoCo's own print (and its MUJOCO_LOG.TXT) would say it a second time: none
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err and "unstable" not in out + err
    assert not (stiff.parent / "MUJOCO_LOG.TXT").exists()
    _check_against_mujoco(e, sc)


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_run_that_blew_up_stays_stopped_until_reset(stiff, engine):
    sim, _ = build_simulation(load_scenario(stiff), engine=engine)
    with pytest.raises(SimulationUnstable) as first:
        sim.step(50)
    k = sim.k
    assert k == first.value.step == len(first.value.log)
    # the engines would otherwise go on from the state MuJoCo reset the data to
    with pytest.raises(SimulationUnstable) as again:
        sim.step(1)
    assert again.value is first.value and sim.k == k
    sim.reset()
    with pytest.raises(SimulationUnstable) as after_reset:
        sim.step(50)
    assert str(after_reset.value) == str(first.value)
    assert np.array_equal(after_reset.value.log.q, first.value.log.q)


def test_the_command_line_says_it_in_one_line_and_keeps_the_partial_log(stiff, capfd):
    out = stiff.parent / "run"
    rc = cli.main(["simulate", str(stiff), "--out", str(out), "--no-progress"])
    err = capfd.readouterr().err.strip().splitlines()
    assert rc == 1
    assert len(err) == 1, err
    assert err[0].startswith("scara-mj simulate: run stopped: simulation unstable at t = ")
    assert err[0].endswith(f"{_hint()}; partial log in {out / 'log.npz'}")
    log = SimLog.load_npz(out / "log.npz")
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["failed"] == log.meta["failed"] and metrics["failed"] in err[0]
    sc = load_scenario(stiff)
    k = len(log)
    states, first = _plain_mujoco(sc.params, RATE, "Euler", log.q[0], log.tau)
    assert first is not None and first[0] == k and f"(step {k})" in err[0]
    assert np.isfinite(log.q).all() and np.isfinite(log.qd).all()


def test_a_blown_up_sample_is_a_failed_row_with_the_reason(stiff):
    # friction: viscous damping added to the plant; MuJoCo's Euler integrates it implicitly,
    # and 1e7 N s/m keeps the 1e9 N/m spring stable at 100 Hz (|1 - h k / b| < 1)
    samples = [{"index": 0, "seed": 0, "friction": 0.0}, {"index": 1, "seed": 1, "friction": 1e7}]
    batched = run_samples(str(stiff), samples, threads=1)
    alone = [run_sample(str(stiff), s) for s in samples]
    for rows in (batched, alone):
        bad, good = rows
        assert bad["status"] == "failed"
        assert bad["error"].startswith("SimulationUnstable: simulation unstable at t = 0.0200 s (step 2): ")
        assert bad["max_err_d3"] == "" and bad["rms_err_d3"] == ""
        assert good["status"] == "ok" and good["error"] == "" and np.isfinite(good["max_err_d3"])
    assert {k: v for k, v in batched[1].items() if k != "wall_s"} == {
        k: v for k, v in alone[1].items() if k != "wall_s"
    }
    # the same first warning as plain MuJoCo for that sample (no damping added)
    sc = load_scenario(stiff)
    with pytest.raises(SimulationUnstable) as ei:
        run(sc)
    assert batched[0]["error"] == f"SimulationUnstable: {ei.value}"
    _check_against_mujoco(ei.value, sc)


@pytest.mark.parametrize("engine", ["python", "auto"])
def test_an_environment_that_blows_up_terminates_saying_so(stiff, engine):
    gymnasium = pytest.importorskip("gymnasium")
    from scara_mj import envs  # noqa: F401

    env = gymnasium.make("scara_mj/ScaraReach-v0", scenario=str(stiff), action_mode="torque", engine=engine)
    obs, _ = env.reset(seed=0)
    for _ in range(int(2.0 * RATE)):  # the episode's 2 s
        last = obs
        obs, reward, terminated, truncated, info = env.step(np.zeros(3))
        if terminated or truncated:
            break
    assert terminated and not truncated and reward == -100.0
    assert info["failed"].startswith("simulation unstable at t = ")
    # MuJoCo reset its data: the observation is the last one before the step, not that state
    assert np.array_equal(obs, last) and np.isfinite(obs).all()
    sim = env.unwrapped.sim
    log = sim.log
    assert info["t"] == pytest.approx(len(log) / RATE)
    _, first = _plain_mujoco(sim.params, RATE, "Euler", log.q[0], log.tau)
    assert first is not None and first[0] == len(log) and f"(step {len(log)})" in info["failed"]
    env.close()


def test_a_vector_environment_terminates_the_sub_environment_that_blew_up(stiff):
    gymnasium = pytest.importorskip("gymnasium")
    from scara_mj import envs  # noqa: F401

    env = gymnasium.make_vec(
        "scara_mj/ScaraReach-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        scenario=str(stiff),
        action_mode="torque",
        threads=1,
    )
    obs, _ = env.reset(seed=0)
    for _ in range(int(2.0 * RATE)):
        last = obs
        obs, reward, terminated, truncated, info = env.step(np.zeros((2, 3)))
        if terminated.any() or truncated.any():
            break
    assert env.unwrapped.batch.state_storage == "state rows"  # one MjData a thread, rows loaded into it
    assert terminated.all() and not truncated.any() and (reward == -100.0).all()
    assert info["_failed"].all()
    for i in range(2):
        assert info["failed"][i].startswith("simulation unstable at t = ")
        assert np.array_equal(obs[i], last[i])
        sim = env.unwrapped.envs[i].sim
        log = sim.log
        _, first = _plain_mujoco(sim.params, RATE, "Euler", log.q[0], log.tau)
        assert first is not None and first[0] == len(log) and f"(step {len(log)})" in info["failed"][i]
    env.close()


def test_a_plant_stepped_alone_raises_at_mujocos_time(stiff):
    sc = load_scenario(stiff)
    plant = MujocoPlant(sc.params, physics_rate=RATE, integrator="Euler")
    plant.reset((0.0, 0.0, 0.0))
    with pytest.raises(SimulationUnstable) as ei:
        for _ in range(100):
            plant.step(np.array([0.0, 0.0, 30.0]), 1.0 / RATE)
    e = ei.value
    _, (k, t, w, info) = _plain_mujoco(sc.params, RATE, "Euler", (0.0, 0.0, 0.0), [np.array([0.0, 0.0, 30.0])])
    assert e.step is None and e.time == pytest.approx(t, abs=1e-12)
    assert str(e) == (
        f"simulation unstable at t = {t:.4f} s: MuJoCo reported Nan, Inf or huge value in QACC at DOF 2 "
        f"(joint d3); {_hint()}"
    )


def test_a_motor_plant_stops_too(stiff):
    sc = load_scenario(stiff)
    drives = pololu_37d_drives()
    pm = with_drives(sc.params, drives)
    plant = MotorPlant(pm, drives, physics_rate=RATE, integrator="Euler")
    sim = Simulation(pm, None, None, q0=(0.0, 0.0, 0.0), plant=plant, control_rate=RATE, duration=1.0)
    with pytest.raises(SimulationUnstable) as ei:
        sim.step(100, force=np.zeros(3))
    e = ei.value
    assert len(e.log) == e.step and np.isfinite(e.log.q).all()
    assert "MuJoCo reported Nan, Inf or huge value in QACC at DOF 2 (joint d3)" in str(e)


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_stable_run_is_mujocos_physics_bit_for_bit(engine, tmp_path):
    """Watching the warnings changes nothing of a run that does not blow up: the log is plain
    MuJoCo's trajectory under the logged forces, to the last bit, at the shipped rates (two
    RK4 substeps a control step: the Python plant takes them one at a time)."""
    sc = load_scenario(scenario_path("paper_fixed_point"))
    sim, _ = build_simulation(sc, duration=0.05, engine=engine)
    log = sim.run()
    assert log.meta["engine"] == engine and len(log) == 50
    s = sc.sim
    m = mujoco.MjModel.from_xml_string(mjcf_text(sc.params, timestep=1.0 / s.physics_rate, integrator=s.integrator))
    d = mujoco.MjData(m)
    d.qpos[:3] = log.q[0]
    mujoco.mj_forward(m, d)
    nsub = round(s.physics_rate / s.control_rate)
    for k in range(len(log)):
        assert np.array_equal(d.qpos[:3], log.q[k]) and np.array_equal(d.qvel[:3], log.qd[k]), k
        d.ctrl[:3] = log.tau[k]
        mujoco.mj_step(m, d, nsub)
    assert not any(d.warning[w].number for w in WATCHED)
    assert "failed" not in log.meta
