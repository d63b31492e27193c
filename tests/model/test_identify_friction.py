"""Identification that stays honest under dry friction and model mismatch.

Two robots unlike any preset, both with MuJoCo Coulomb friction (``frictionloss``) on every
joint and changed masses, centre of mass, inertias, damping and armature: one of the paper's
class (identified from the shipped ``excitation`` scenario), one of the industrial class
(``excitation_industrial``); and the first without friction. Sensors emulated: 18-bit
encoders, 1 um quill steps, force noise 0.2 % of each force limit.

Truths: the robots' own parameters (mapped to the base set), the normal distribution (the
share of estimates within 2 and 3 standard deviations), MuJoCo's friction force
(``qfrc_constraint``) on an open-loop replay, the true robot's tracking in closed loop.
"""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from scara_mj.apps.cli import main
from scara_mj.model.identify import emulate_sensors, identify, make_consistent, to_params
from scara_mj.model.mjcf import build_model
from scara_mj.model.params import params_toml, preset
from scara_mj.scenarios import scenario_path
from scara_mj.sim.scenario import load_scenario, run, scenario_from_dict
from scara_mj.studies.identification import check_prediction, closed_loop_tracking, identify_log, robot_with_friction

NOISE = 0.002
PHYSICAL = ("D1", "D2", "D3", "FC1", "FC2", "FC3", "M3", "M3A")


def _paper_class():
    return robot_with_friction("paper")


def _industrial_class():
    return robot_with_friction("industrial")


ROBOTS = {
    "paper_friction": ("excitation", _paper_class),
    "paper_no_friction": ("excitation", lambda: _paper_class().replace(frictionloss=(0.0, 0.0, 0.0))),
    "industrial_friction": ("excitation_industrial", _industrial_class),
}


@pytest.fixture(scope="module")
def runs():
    """name -> (scenario, true parameters, the excitation log on the true robot)."""
    out = {}
    for name, (scen, make) in ROBOTS.items():
        sc = load_scenario(scenario_path(scen))
        truth = make()
        out[name] = (sc, truth, run(sc.with_plant(truth)))
    return out


def _fit(sc, log, seed, **kw):
    q, tau = emulate_sensors(sc.params, log.q, log.tau, force_noise=NOISE, seed=seed)
    return identify(log.t, q, tau, sc.params.gravity, **kw)


def test_mujoco_frictionloss_is_sign_qd_away_from_reversal_and_a_soft_ramp_near_it(runs):
    """What the plant does: an open-loop replay of the logged forces on the true robot's MJCF."""
    sc, truth, log = runs["paper_friction"]
    m = build_model(truth)
    m.opt.timestep = 1.0 / sc.sim.physics_rate
    d = mujoco.MjData(m)
    d.qpos[:3] = log.q[0]
    sub = int(round(sc.sim.physics_rate / sc.sim.control_rate))
    force, vel = [], []
    for k in range(len(log.t) - 1):
        d.ctrl[:3] = log.tau[k]
        for _ in range(sub):
            mujoco.mj_step(m, d)
            force.append(d.qfrc_constraint[:3].copy())
            vel.append(d.qvel[:3].copy())
    force, vel = np.array(force), np.array(vel)
    level = np.asarray(truth.frictionloss)
    moving = np.abs(vel) > 0.1  # rad/s, rad/s, m/s
    assert moving.mean(axis=0).min() > 0.5
    # Away from zero speed: exactly the level, against the motion.
    np.testing.assert_allclose(force[moving], (-level * np.sign(vel))[moving], rtol=1e-9, atol=0)
    # Near it: never above the level, and below it over a speed range (a soft constraint, not sign(qd)).
    assert np.all(np.abs(force) <= level * (1 + 1e-9))
    ramp = np.abs(force) < 0.99 * level
    assert ramp.any(axis=0).all()
    widest = np.array([np.abs(vel[ramp[:, j], j]).max() for j in range(3)])
    assert np.all(widest > 1e-3) and np.all(widest < 0.1), widest


@pytest.mark.parametrize("name", list(ROBOTS))
def test_standard_deviations_are_calibrated_over_20_noise_seeds(runs, name):
    """Share of the 17 base parameters within 2 and 3 sigma of the truth, over 20 seeds: 95.4 %
    and 99.7 % for a normal estimate; asked: 90-99 % and at least 99 %."""
    sc, truth, log = runs[name]
    z = []
    for seed in range(20):
        r = _fit(sc, log, seed)
        z.append(np.abs(r.estimate - r.truth(truth)) / r.std)
        assert r.diagnostics.calibrated, r.diagnostics.findings
    z = np.array(z)
    within2, within3 = float(np.mean(z < 2)), float(np.mean(z < 3))
    assert 0.90 <= within2 <= 0.99 and within3 >= 0.99, (within2, within3)


@pytest.mark.parametrize("name", ["paper_friction", "industrial_friction"])
def test_damping_friction_and_quill_mass_within_3_sigma_where_the_plain_fit_missed_by_up_to_14(runs, name):
    sc, truth, log = runs[name]
    for seed in range(3):
        r = _fit(sc, log, seed)
        j = [r.names.index(n) for n in PHYSICAL]
        z = np.abs(r.estimate - r.truth(truth))[j] / r.std[j]
        assert z.max() < 3.0, dict(zip(PHYSICAL, z.round(1)))
        # the rows near reversal were left out on every joint, and only there
        assert np.all(r.diagnostics.reversal_ratio > 2) and np.all(r.diagnostics.excluded_share > 0.1)
    # The sign(qd) law on every row: damping and friction many of their own sigmas off.
    keep = _fit(sc, log, 0, reversals="keep")
    j = [keep.names.index(n) for n in PHYSICAL[:6]]
    z = np.abs(keep.estimate - keep.truth(truth))[j] / keep.std_classical[j]
    assert z.max() > 5


def test_a_misfit_is_reported_naming_the_joint_and_the_region(runs, tmp_path):
    sc, truth, log = runs["paper_friction"]
    keep = _fit(sc, log, 0, reversals="keep")
    d = keep.diagnostics
    assert not d.calibrated
    slow = [f for f in d.findings if "depends on speed" in f]
    assert {f.split(" (")[0] for f in slow} == {"joint 1", "joint 2", "joint 3"}
    assert all("|qd| in [0, " in f for f in slow)  # the slowest quartile is where it misfits
    assert np.all(d.speed_bins[:, 0] > 1.5 * d.speed_bins[:, 3])
    # the same log, rows near reversal left out (auto): calibrated, the reason measured
    auto = _fit(sc, log, 0)
    assert auto.diagnostics.calibrated and np.all(auto.diagnostics.excluded_rms > 3)
    # without friction nothing is left out
    sc0, truth0, log0 = runs["paper_no_friction"]
    plain = _fit(sc0, log0, 0)
    assert np.all(plain.diagnostics.excluded_share == 0) and plain.diagnostics.calibrated
    assert np.all(plain.diagnostics.reversal_ratio < 1.3)
    # The command's report says so.
    log.save_npz(tmp_path / "exc.npz")
    r = identify_log(tmp_path / "exc.npz", tmp_path / "id.toml", emulate={"seed": 0}, reversals="keep")
    assert "NOT CALIBRATED" in r["uncertainty"] and not r["diagnostics"]["calibrated"]
    r = identify_log(tmp_path / "exc.npz", tmp_path / "id.toml", emulate={"seed": 0})
    assert "calibrated" in r["uncertainty"] and "NOT" not in r["uncertainty"]
    assert all(b["std"] > 0 and b["std_classical"] > 0 for b in r["base_parameters"])


def test_forces_on_an_unseen_trajectory_within_1_percent_where_the_joints_move(runs):
    sc, truth, log = runs["paper_friction"]
    p = to_params(make_consistent(_fit(sc, log, 0), sc.params), sc.params)
    val = run(load_scenario(scenario_path("validation_path")).with_plant(truth))
    q, tau = emulate_sensors(sc.params, val.q, val.tau, force_noise=NOISE, seed=1)
    c = check_prediction(p, val.t, q, tau)
    assert max(c["relative_rms_error"]) < 0.01, c["relative_rms_error"]
    prior = check_prediction(sc.params, val.t, q, tau)
    assert min(prior["relative_rms_error"]) > 0.1  # the prior knows no friction, damping, armature
    # Near the stops and reversals dry friction is what it is (a resting joint's can be anything
    # up to its level): over every sample, the identified model does as well as the truth.
    true = check_prediction(truth, val.t, q, tau)
    assert min(c["near_reversal_share"]) > 0.1
    every, best = np.array(c["all_samples_relative_rms_error"]), np.array(true["all_samples_relative_rms_error"])
    assert np.all(every < 1.1 * best) and best.max() > 0.02, (every, best)


def _closed_loop(runs, robot, scenario, payload=None):
    sc, truth, log = runs[robot]
    ident = to_params(make_consistent(_fit(sc, log, 0), sc.params), sc.params)
    task = load_scenario(scenario_path(scenario))
    if payload is not None:  # the rated payload: known, so carried by every model
        truth, ident = truth.with_payload(payload), ident.with_payload(payload)
    r = closed_loop_tracking(task, truth, {"truth": truth, "identified": ident, "prior": task.params})
    return {k: np.array(v["rms_error_rad_rad_m"]) for k, v in r.items()}, task, truth


def test_sdre_with_the_identified_model_tracks_pick_and_place_within_10_percent_of_the_true_model(runs):
    r, _, _ = _closed_loop(runs, "paper_friction", "pick_and_place")
    assert np.all(np.abs(r["identified"] - r["truth"]) <= 0.10 * r["truth"]), r
    assert np.all(r["prior"] > 5 * r["truth"]), r  # the prior knows no friction, damping, armature


def test_on_the_standard_cycle_the_identified_model_is_far_closer_to_the_truth_than_the_prior(runs):
    """Not 10 %: at 0.5 mrad the cycle's tracking error moves by 36 % when the true model's
    friction levels change by 1 % (measured here), a sensitivity of the measure itself."""
    r, task, truth = _closed_loop(runs, "industrial_friction", "standard_cycle", payload=1.0)
    assert np.all(r["identified"] < 1.5 * r["truth"]), r
    assert np.all(r["prior"] > 1.5 * r["truth"]) and np.all(r["identified"] < r["prior"]), r
    nudged = truth.replace(frictionloss=tuple(1.01 * x for x in truth.frictionloss))
    moved = np.array(closed_loop_tracking(task, truth, {"m": nudged})["m"]["rms_error_rad_rad_m"])
    assert np.abs(moved / r["truth"] - 1).max() > 0.10


def test_a_scenario_with_a_plant_table_simulates_that_robot_under_the_model_it_names(runs, tmp_path, capsys):
    sc, truth, _ = runs["paper_friction"]
    (tmp_path / "truth.toml").write_text(params_toml(truth))
    data = {
        "params": {"preset": "paper"},
        "plant": {**truth.to_dict()},
        "controller": {"name": "pd"},
        "trajectory": {"type": "quintic", "q0": [0.0, 0.0, 0.1], "qf": [0.5, -0.4, 0.15], "duration": 1.0},
    }
    data["plant"].pop("name")
    s = scenario_from_dict(data, source="plant.toml")
    assert s.plant_params == truth.replace(name=s.plant_params.name) and s.params == preset("paper")
    a = run(s)
    b = run(s.with_params(truth).with_plant(None))
    c = run(s.with_plant(None))
    assert not np.allclose(a.q, b.q) and not np.allclose(a.q, c.q)  # plant != model, and plant matters
    # the log says which robot was simulated and which model the controller had
    assert a.meta["params_values"] == s.plant_params.to_dict()
    assert a.meta["model_params_values"] == preset("paper").to_dict() and "model_params" not in c.meta
    with pytest.raises(ValueError, match=r"plant.toml: \[plant\].*link1_mas"):
        scenario_from_dict({**data, "plant": {"link1_mas": 1.0}}, source="plant.toml")
    code = main(
        [
            "simulate",
            "paper_path",
            "--plant-params",
            str(tmp_path / "truth.toml"),
            "--out",
            str(tmp_path / "run"),
            "--no-progress",
        ]
    )
    capsys.readouterr()
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert code in (0, 1) and max(m["rms_error_rad_rad_m"]) > 0
