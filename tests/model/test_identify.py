"""Identification from a log: a MuJoCo run of the shipped excitation scenario with encoder
quantisation (18 bits a turn on the hinges, 1 um on the quill) and Gaussian force noise at two
levels: drive-current grade, 0.2 % of each force limit (0.01 N m, 0.006 N m, 0.06 N), and
torque-sensor grade, 0.02 % (1 mN m, 0.6 mN m, 6 mN).

Truths: the simulated arm's own parameters (mapped to the base set), the Cramer-Rao bound of
the fit, the closed-form inverse dynamics of the true model on the pick-and-place plan, and
MuJoCo (validate on the identified model's MJCF).
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_mj.apps.cli import main
from scara_mj.control.excitation import relative_std_bound
from scara_mj.model.identify import consistency, emulate_sensors, identify, make_consistent, to_params
from scara_mj.model.params import load_params
from scara_mj.model.regressor import PARAMETERS, inverse_dynamics_many, regressor
from scara_mj.scenarios import scenario_path
from scara_mj.sim.scenario import load_scenario, run, scenario_trajectory
from scara_mj.sim.worlds.pickplace import world_from_scenario
from scara_mj.studies.identification import check_prediction, identify_log, read_log

DRIVE, SENSOR = 0.002, 0.0002


@pytest.fixture(scope="module")
def excitation_run():
    sc = load_scenario(scenario_path("excitation"))
    return sc, run(sc)


def _fit(sc, log, level, seed):
    q, tau = emulate_sensors(sc.params, log.q, log.tau, force_noise=level, seed=seed)
    return identify(log.t, q, tau, sc.params.gravity)


def _errors(r, sc, log):
    """Relative error of the parameters with a non-zero truth; for those whose truth is 0
    (no damping, friction, armature, hinge springs in the paper's arm), the error as the force
    it would add (its regressor column's RMS over the run) relative to the joint's RMS force."""
    truth = r.truth(sc.params)
    Y = regressor(log.q, log.qd, np.gradient(log.qd, log.t, axis=0), sc.params.gravity)
    Y = Y[..., [PARAMETERS.index(n) for n in r.names]]
    force_rms = np.sqrt(np.mean(log.tau**2, axis=0))
    out = {}
    for j, n in enumerate(r.names):
        err = r.estimate[j] - truth[j]
        if abs(truth[j]) > 1e-12:
            out[n] = abs(err / truth[j])
        else:
            joint = int(np.argmax(np.sqrt(np.mean(Y[:, :, j] ** 2, axis=0))))
            out[n] = abs(err) * np.sqrt(np.mean(Y[:, joint, j] ** 2)) / force_rms[joint]
    return out, truth


@pytest.mark.parametrize("seed", [0, 1])
def test_torque_sensor_grade_every_base_parameter_within_1_percent_and_3_sigma(excitation_run, seed):
    sc, log = excitation_run
    r = _fit(sc, log, SENSOR, seed)
    errors, truth = _errors(r, sc, log)
    z = np.abs(r.estimate - truth) / r.std
    assert z.max() < 3.0, dict(zip(r.names, z.round(2)))
    assert max(errors.values()) < 0.01, {k: round(v, 4) for k, v in errors.items()}
    assert r.condition < 6 and np.all(r.residual_rms < 0.01)


@pytest.mark.parametrize("seed", [0, 1])
def test_drive_current_grade_all_within_3_sigma_and_1_percent_but_the_noise_bound_spring(excitation_run, seed):
    sc, log = excitation_run
    r = _fit(sc, log, DRIVE, seed)
    errors, truth = _errors(r, sc, log)
    z = np.abs(r.estimate - truth) / r.std
    assert z.max() < 3.0, dict(zip(r.names, z.round(2)))
    assert max(v for k, v in errors.items() if k != "K3") < 0.01, {k: round(v, 4) for k, v in errors.items()}
    # K3 (0.15 N/m: at most 0.04 N over the stroke, under the 0.06 N noise) cannot reach 1 %:
    # the Cramer-Rao bound of this run is 4.8 %, and the fit's own std is that bound.
    seg = scenario_trajectory(sc)[0].segments[0]
    bound = relative_std_bound(sc.params, seg, DRIVE * np.array(sc.params.force_limits))["K3"]
    k3 = r.names.index("K3")
    assert bound > 0.03
    assert r.std[k3] / truth[k3] == pytest.approx(bound, rel=0.2)


def test_zero_order_hold_alignment_removes_the_damping_the_half_step_lag_fakes(excitation_run):
    sc, log = excitation_run
    zoh = identify(log.t, log.q, log.tau, sc.params.gravity)
    raw = identify(log.t, log.q, log.tau, sc.params.gravity, hold="sample")
    d3 = zoh.names.index("D3")
    # the lag dt/2 reads as damping M3 <w^2> dt / 2 with the quill's mean square frequency
    assert abs(raw.estimate[d3]) > 10 * abs(zoh.estimate[d3])
    assert abs(zoh.estimate[d3]) < 5e-4


def test_an_inconsistent_fit_is_refitted_under_the_conditions(excitation_run):
    sc, log = excitation_run
    r = _fit(sc, log, DRIVE, 0)
    before = consistency(r, sc.params)
    assert min(before.values()) < 0  # damping / friction below 0 (truth 0)
    c = make_consistent(r, sc.params)
    after = consistency(c, sc.params)
    assert min(after.values()) >= -1e-12 and c.constrained
    assert set(c.constrained) >= {k for k, v in before.items() if v < 0}
    # the well-determined parameters move by less than one standard deviation
    for n in ("ZZ1", "MX2L1", "ZZ2", "M3A", "M3"):
        j = r.names.index(n)
        assert abs(c.estimate[j] - r.estimate[j]) < r.std[j], n
    assert make_consistent(c, sc.params) is c


@pytest.mark.parametrize("level", [DRIVE, SENSOR])
def test_identified_model_predicts_the_pick_and_place_plan_within_2_percent(excitation_run, level):
    sc, log = excitation_run
    p = to_params(make_consistent(_fit(sc, log, level, 0), sc.params), sc.params)
    plan = world_from_scenario(load_scenario(scenario_path("pick_and_place"))).plan()
    t = np.arange(0.0, plan.duration, 1e-3)
    q, qd, qdd = plan.sample_many(t)
    for m in (0.0, 0.08):  # the bare arm, and carrying the heaviest box
        true = inverse_dynamics_many(sc.params.with_payload(m), q, qd, qdd)
        pred = inverse_dynamics_many(p.with_payload(m), q, qd, qdd)
        rel = np.sqrt(np.mean((pred - true) ** 2, axis=0)) / np.sqrt(np.mean(true**2, axis=0))
        assert rel.max() < 0.02, rel


def test_identify_command_writes_a_file_that_model_and_validate_accept(excitation_run, tmp_path, capsys):
    sc, log = excitation_run
    log.save_npz(tmp_path / "exc.npz")
    check = run(load_scenario(scenario_path("paper_path")))
    check.save_npz(tmp_path / "check.npz")
    out, rep = tmp_path / "id.toml", tmp_path / "report.json"
    code = main(
        [
            "identify",
            str(tmp_path / "exc.npz"),
            "--out",
            str(out),
            "--report",
            str(rep),
            "--check",
            str(tmp_path / "check.npz"),
            "--figure",
            str(tmp_path / "check"),
            "--emulate-sensors",
        ]
    )
    text = capsys.readouterr().out
    assert code == 0 and "ZZ1" in text and "condition number" in text
    p = load_params(out)
    assert p.name == "identified"
    assert p.quill_mass == pytest.approx(sc.params.quill_mass, rel=0.01)
    assert (tmp_path / "check.png").exists() and rep.exists()
    assert main(["model", "--params", str(out), "--out", str(tmp_path / "id.xml")]) == 0
    assert main(["validate", "--params", str(out), "--samples", "40"]) == 0
    assert "PASS" in capsys.readouterr().out


def test_check_prediction_of_the_true_model_on_its_own_exact_log_is_near_zero(excitation_run):
    sc, log = excitation_run
    c = check_prediction(sc.params, log.t, log.q, log.tau)
    assert max(c["relative_rms_error"]) < 1e-3


def test_bad_logs_are_refused_with_what_is_missing(excitation_run, tmp_path):
    sc, log = excitation_run
    with pytest.raises(ValueError, match="too few"):
        identify(log.t[:50], log.q[:50], log.tau[:50])
    q = log.q.copy()
    q[100, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite samples .*row 100"):
        identify(log.t, q, log.tau)
    still = np.tile(log.q[:1], (len(log.t), 1))
    with pytest.raises(ValueError, match="not exciting enough|does not excite"):
        identify(log.t, still, np.zeros_like(log.tau))
    with pytest.raises(ValueError, match="q and tau"):
        identify(log.t, log.q[:, :2], log.tau)
    t2 = log.t.copy()
    t2[500:] += 0.01
    with pytest.raises(ValueError, match="constant rate"):
        identify(t2, log.q, log.tau)
    with pytest.raises(ValueError, match="hold = 'later'"):
        identify(log.t, log.q, log.tau, hold="later")
    six = tmp_path / "six.csv"
    six.write_text("t,q1,q2,q3,q4,q5,q6,tau1,tau2,tau3,tau4,tau5,tau6\n0,0,0,0,0,0,0,0,0,0,0,0,0\n")
    with pytest.raises(ValueError, match=r"columns q4, q5, q6, tau4, tau5, tau6: more than 3 joints.*another robot"):
        read_log(six)
    (tmp_path / "few.csv").write_text("t,q1,q2,q3\n0,0,0,0\n")
    with pytest.raises(ValueError, match=r"no column\(s\) tau1, tau2, tau3"):
        read_log(tmp_path / "few.csv")
    np.savez(tmp_path / "other.npz", t=log.t, q=log.q)
    with pytest.raises(ValueError, match=r"no array\(s\) tau.*another robot"):
        read_log(tmp_path / "other.npz")
    with pytest.raises(ValueError, match="does not exist"):
        read_log(tmp_path / "missing.npz")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ValueError, match="not a text"):
        read_log(tmp_path / "bin.csv")
    with pytest.raises(ValueError, match="force_noise"):
        emulate_sensors(sc.params, log.q, log.tau, force_noise=2.0)


def test_a_csv_log_gives_the_same_identification_as_its_npz(excitation_run, tmp_path):
    sc, log = excitation_run
    log.save_csv(tmp_path / "exc.csv")
    log.save_npz(tmp_path / "exc.npz")
    a = identify_log(tmp_path / "exc.csv", tmp_path / "a.toml")
    b = identify_log(tmp_path / "exc.npz", tmp_path / "b.toml")
    ea = np.array([x["estimate"] for x in a["base_parameters"]])
    eb = np.array([x["estimate"] for x in b["base_parameters"]])
    np.testing.assert_allclose(ea, eb, rtol=1e-6, atol=1e-9)  # the CSV keeps 12 digits


def test_simulate_runs_a_scenario_on_an_identified_parameter_file(excitation_run, tmp_path, capsys):
    sc, log = excitation_run
    log.save_npz(tmp_path / "exc.npz")
    identify_log(tmp_path / "exc.npz", tmp_path / "id.toml", emulate={"seed": 0})
    code = main(
        [
            "simulate",
            "paper_fixed_point",
            "--params",
            str(tmp_path / "id.toml"),
            "--out",
            str(tmp_path / "run"),
            "--no-progress",
        ]
    )
    assert code == 0
    import json

    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert max(m["final_error_rad_rad_m"]) < 1e-3


def test_a_weakly_exciting_log_and_a_prior_of_another_robot_are_refused(excitation_run):
    sc, log = excitation_run
    settle = run(load_scenario(scenario_path("paper_fixed_point")))
    with pytest.raises(
        ValueError, match=r"not exciting enough: the regressor is ill-conditioned \(condition .*at most 1e\+04"
    ):
        identify(settle.t, settle.q, settle.tau, sc.params.gravity)
    from scara_mj.model.params import preset

    r = _fit(sc, log, DRIVE, 0)
    with pytest.raises(ValueError, match="do not match this robot"):
        make_consistent(r, preset("industrial"))  # its link lengths and masses: not this arm
