import math

import numpy as np
import pytest

from scara_mj.control.controllers.motor import CascadeController, VoltageSDREController
from scara_mj.model.drives import Motor, pololu_37d_drives, with_drives
from scara_mj.model.params import preset
from scara_mj.model.validate import cross_validate
from scara_mj.sim import compute_metrics, simulate
from scara_mj.sim.log import motor_metrics
from scara_mj.sim.plants import MotorPlant
from scara_mj.sim.scenario import load_scenario, run, scenario_trajectory

DR = pololu_37d_drives()


def test_datasheet_derivation():
    m = DR.motors[0]
    assert m.R == pytest.approx(12 / 5.5)
    # no-load speed at 12 V is the datasheet's 330 rpm: (V - R I0) / (Ke N)
    w = (12 - m.R * 0.2) / m.k_emf
    assert w * 60 / (2 * math.pi) == pytest.approx(330, rel=1e-12)
    # stall torque at the output is the datasheet's 140 kg mm
    assert m.k_tau * (5.5 - 0.2) == pytest.approx(140 * 9.80665e-3, rel=1e-12)
    with pytest.raises(ValueError, match="eta"):
        Motor(R=1, L=1e-3, Kt=0.01, Ke=0.01, J=1e-6, N=10, eta=1.5, b=0, tau_c=0, V_max=12, I_max=1, name="x")


def test_cross_validation_holds_with_armature():
    p = with_drives(preset("paper"), DR).replace(frictionloss=(0.0, 0.0, 0.0))
    assert p.armature[2] == pytest.approx(DR.motors[2].N ** 2 * 1e-6)
    rep = cross_validate(p, samples=200, seed=4)
    assert rep.ok, rep.table()
    m = __import__("scara_mj.model.mjcf", fromlist=["x"]).build_model(p)
    np.testing.assert_array_equal(m.dof_armature, p.armature)


def test_no_load_speed_of_the_quill_motor():
    # Gravity, friction and springs off: a constant voltage drives the quill to the
    # no-load speed V / (Ke N), and the current decays to 0 (closed form).
    p = with_drives(preset("paper"), DR).replace(gravity=(0, 0, 0), frictionloss=(0, 0, 0), stiffness=(0, 0, 0))
    plant = MotorPlant(p, DR)
    plant.reset([0.0, 0.5, 0.02])
    V = np.array([0.0, 0.0, 0.5])
    for _ in range(600):  # 0.6 s, ~9 mechanical time constants
        plant.step(V, 1e-3)
    v_ss = 0.5 / DR.motors[2].k_emf
    assert plant.state()[1][2] == pytest.approx(v_ss, rel=1e-3)
    assert abs(plant.i[2]) < 1e-3 * (0.5 / DR.motors[2].R)


@pytest.mark.parametrize("make", [lambda: CascadeController(DR, "sdre"), lambda: VoltageSDREController(DR)])
def test_pi6_path_with_motors_within_limits(make):
    sc = load_scenario("scenarios/paper_path.toml")
    p = with_drives(sc.params, DR)
    traj, q0 = scenario_trajectory(sc)
    plant = MotorPlant(p, DR)
    log = simulate(p, make(), traj, duration=2.5, plant=plant, q0=q0)
    mm = motor_metrics(plant, 1e-3)
    assert np.all(np.array(mm["peak_voltage_V"]) <= 12.0 + 1e-9)
    assert np.all(np.array(mm["peak_current_A"]) <= 5.5 + 1e-9)
    m = compute_metrics(log, p)
    assert max(m["max_error_rad_rad_m"][:2]) < 3e-3  # Coulomb friction of the gears costs accuracy
    np.testing.assert_allclose(log.q[-1, :2], math.pi / 6, atol=3e-3)


def test_pick_and_place_with_motors_places_every_object():
    sc = load_scenario("scenarios/pick_and_place.toml")
    log = run(sc, controller=CascadeController(DR, "sdre"), drives=DR)
    for o in log.meta["objects"]:
        assert o["placed"] and o["placement_error_m"] < 0.005, o
    mm = motor_metrics(log.motor_plant, 1e-3)
    assert np.all(np.array(mm["peak_current_A"]) <= 5.5 + 1e-9)
    assert np.all(np.array(mm["peak_voltage_V"]) <= 12.0 + 1e-9)


def test_the_motor_table_formats_the_study_rows():
    from scara_mj.outputs.report import format_motor_table

    rows = [
        {"task": "paper_path", "variant": "torque (no motors)", "max_error": [1e-5, 2e-5, 0.0]},
        {
            "task": "paper_path",
            "variant": "motors, cascade SDRE",
            "max_error": [6e-4, 1e-4, 1e-6],
            "peak_voltage_V": [0.9, 0.8, 1.3],
            "peak_current_A": [0.4, 0.3, 0.5],
            "electrical_energy_J": [0.4, 0.3, 1.4],
            "max_placement_error_mm": 0.5,
        },
    ]
    text = format_motor_table(rows)
    assert "1.00e-05" in text and "0.90/0.80/1.30" in text and "0.500" in text
