import math

import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.control.controllers import make_controller
from scara_mj.control.trajectory import Quintic, Trajectory
from scara_mj.control.trajectory_types import PAPER_FIXED_POINT_TOL, PAPER_PATH_TOL
from scara_mj.model.params import preset
from scara_mj.sim import AnalyticPlant, MujocoPlant, SimLog, compute_metrics, simulate
from scara_mj.sim.scenario import check_scenario, load_scenario, run, scenario_from_dict, scenario_trajectory

P = preset("paper")


def test_mujoco_and_analytic_plants_agree():
    # 2 s path with non-trivial dynamics (both hinges and the quill move), same SDRE.
    traj = Trajectory([Quintic([0, 0.3, 0.02], [1.2, -0.9, 0.2], 2.0)])
    a = simulate(P, make_controller("sdre"), traj, duration=2.0, plant=AnalyticPlant(P))
    m = simulate(P, make_controller("sdre"), traj, duration=2.0, plant=MujocoPlant(P, physics_rate=2000))
    diff = np.abs(a.q - m.q).max()
    assert diff < 1e-6, diff
    # A different plant (payload) is far off: the comparison can fail.
    x = simulate(P, make_controller("sdre"), traj, duration=2.0, plant=AnalyticPlant(P.with_payload(0.05)))
    assert np.abs(x.q - m.q).max() > 1e-5


def test_paper_fixed_point_under_sdre_in_mujoco():
    sc = load_scenario("scenarios/paper_fixed_point.toml")
    log = run(sc)
    m = compute_metrics(log, sc.params)
    assert max(m["final_error_rad_rad_m"]) <= PAPER_FIXED_POINT_TOL
    assert max(m["settling_time_s"]) < 2.0
    assert m["saturated_fraction"] == 0.0 and np.all(np.array(m["peak_force_Nm_Nm_N"]) < P.force_limits)
    assert log.meta["plant"] == "mujoco" and log.meta["integrator"] == "RK4"


def test_paper_path_tracked_under_sdre():
    sc = load_scenario("scenarios/paper_path.toml")
    log = run(sc)
    m = compute_metrics(log, sc.params)
    assert max(m["max_error_rad_rad_m"][:2]) < PAPER_PATH_TOL
    np.testing.assert_allclose(log.q[-1, :2], math.pi / 6, atol=1e-4)


def test_noise_delay_determinism_and_saturation():
    sc = load_scenario("scenarios/via_points.toml")
    a, b = run(sc), run(sc)
    np.testing.assert_array_equal(a.q, b.q)  # same seed, same run
    c = run(sc, seed=4)
    assert np.abs(c.q - a.q).max() > 0
    assert np.array_equal(a.tau[1:], np.clip(a.tau_cmd[:-1], -np.array(P.force_limits), P.force_limits))  # 1-step delay
    weak = preset("paper").replace(force_limits=(0.01, 0.01, 30.0))
    log = simulate(weak, make_controller("sdre"), Trajectory([Quintic([0, 0, 0.05], [1, 1, 0.05], 0.5)]))
    assert log.saturated.any() and np.abs(log.tau[:, 0]).max() <= 0.01


def test_log_round_trip_npz_csv(tmp_path):
    sc = load_scenario("scenarios/paper_path.toml")
    log = run(sc, duration=0.2)
    log.save_npz(tmp_path / "l.npz")
    log.save_csv(tmp_path / "l.csv")
    back = SimLog.load_npz(tmp_path / "l.npz")
    np.testing.assert_array_equal(back.q, log.q)
    assert back.meta["controller"] == "sdre" and "sdre_fallbacks" in back.diagnostics
    rows = (tmp_path / "l.csv").read_text().splitlines()
    assert len(rows) == len(log) + 1 and rows[0].startswith("t,q1,q2,q3")


@pytest.mark.parametrize(
    "patch,needle",
    [
        ({"sim": {"control_rate": -1.0}}, "control_rate"),
        ({"sim": {"physics_rate": 1500.0}}, "integer multiple"),
        ({"sim": {"speed": 1}}, "'speed'"),
        ({"trajectory": {"type": "quintic", "q0": [0, 0, 0], "qf": [1, 1], "duration": 1.0}}, "qf"),
        ({"trajectory": {"type": "quintic", "q0": [0, 0, 0], "qf": [0, 3.0, 0], "duration": 1.0}}, "theta2 range"),
        ({"trajectory": {"type": "hold", "target": [0, 0, 0], "duration": "long"}}, "duration"),
        ({"controller": {"name": "sdre", "settings": {"structure": "tripled"}}}, "structure"),
        ({"params": {"preset": "paper", "quill_mass": 0}}, "quill_mass"),
        ({"color": "red"}, "'color'"),
    ],
)
def test_bad_scenarios_name_the_key(patch, needle):
    base = {"trajectory": {"type": "hold", "target": [0.1, 0.1, 0.1], "duration": 1.0}}
    base.update(patch)
    with pytest.raises(ValueError, match=needle):
        sc = scenario_from_dict(base, source="s.toml")
        scenario_trajectory(sc)
        check_scenario(sc)  # the controller's settings: refused when it is built


def test_simulate_cli_writes_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["simulate", "scenarios/paper_path.toml", "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "path: max hinge tracking error" in text and "PASS" in text
    for f in ("log.npz", "log.csv", "metrics.json"):
        assert (out / f).stat().st_size > 0
    assert not list(out.glob("*.tmp"))
    bad = tmp_path / "bad.toml"
    bad.write_text('[trajectory]\ntype = "hold"\ntarget = [0, 0, 0]\nduration = 1.0\n[sim]\nrate = 3\n')
    assert cli.main(["simulate", str(bad), "--out", str(tmp_path / "b")]) == 2
    assert "'rate'" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
