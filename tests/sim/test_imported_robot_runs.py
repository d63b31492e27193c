"""An imported robot is a robot like the presets (issue 35): simulation with a controller,
time-optimal planning and identification run on it unchanged, once each.

Truths: the imported parameters themselves (identification recovers their base parameters
from a noise-free MuJoCo run of the plant built from them, off-axis columns included); the
closed-form inverse dynamics (``dynamics.inverse_dynamics``, not the regressor the planner
uses) for the planned force limits; the reference trajectory for tracking.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import robot_files as rf

from scara_mj.control.time_optimal import DriveLimits, timed_legs
from scara_mj.model import dynamics as dyn
from scara_mj.model.identify import identify
from scara_mj.model.importer import import_robot
from scara_mj.model.params import load_params, params_toml
from scara_mj.scenarios import scenario_path
from scara_mj.sim.scenario import load_scenario, run
from scara_mj.studies.identification import identify_log


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """A CAD-like URDF (off-axis COMs, rotated inertia frames, a wrist after the slide) whose
    ranges hold the shipped excitation (theta1 in [-1.6, 0.9], theta2 in [-2.25, 0], d3 in
    [0.01, 0.24])."""
    rng = np.random.default_rng(11)
    r = rf.design(rng, wrist="after", bend=0.0)
    for j in r.joints:
        if j.name == "j1":
            j.lower, j.upper, j.effort = -2.9, 2.9, 400.0
        elif j.name == "j2":
            j.lower, j.upper, j.effort = -2.6, 2.6, 200.0
        elif j.name == "j3":
            j.upper, j.effort = j.lower + 0.26, 400.0
    path = tmp_path_factory.mktemp("robot") / "cad.urdf"
    path.write_text(rf.urdf(r, rng))
    return import_robot(path)


def test_simulation_control_and_identification_on_an_imported_robot(imported, tmp_path):
    p = imported.params
    assert abs(p.link2_com_lateral) > 1e-3 and imported.source["locked"] == ["jw"]
    sc = load_scenario(scenario_path("excitation")).with_params(p)
    sc = dataclasses.replace(sc, trajectory={**sc.trajectory, "cycles": 1})
    log = run(sc)  # MuJoCo plant of the imported parameters, SDRE on their closed form
    assert len(log.t) > 1000 and np.all(np.isfinite(log.q))
    assert not log.saturated.any()
    track = np.abs(log.q - log.q_ref).max(axis=0)
    assert track[0] < 1e-2 and track[1] < 1e-2 and track[2] < 1e-3, track
    fit = identify(log.t, log.q, log.tau, p.gravity, off_axis=True)
    assert "MY2L1" in fit.names
    truth = fit.truth(p)
    for name, est, true in zip(fit.names, fit.estimate, truth):
        if abs(true) > 1e-6:
            assert abs(est - true) <= 0.01 * abs(true), (name, est, true)
    # the on-axis fit of the same log misses link 2's lateral offset: its residual is larger
    plain = identify(log.t, log.q, log.tau, p.gravity)
    assert plain.residual_rms[0] > 2.0 * fit.residual_rms[0]
    # scara-mj identify with the imported parameter file as the prior fits the offsets too
    prior = tmp_path / "robot.toml"
    prior.write_text(params_toml(p, "imported", imported.source))
    out = tmp_path / "identified.toml"
    identify_log(log.save_npz(tmp_path / "log.npz"), out, prior=str(prior))
    got = load_params(out)
    assert got.link2_com_lateral == pytest.approx(p.link2_com_lateral, rel=0.02)
    assert got.link2_inertia == pytest.approx(p.link2_inertia, rel=0.02)
    assert got.quill_mass == pytest.approx(p.quill_mass, rel=0.01)


def test_time_optimal_planning_on_an_imported_robot(imported):
    p = imported.params
    lim = DriveLimits(velocity=tuple(v or 3.0 for v in imported.source["velocity_limits"]), margin=0.2)
    mid = 0.5 * (p.lower + p.upper)
    points = [mid, mid + [0.8, -0.9, 0.1], mid + [-0.5, 0.6, -0.05]]
    segs = timed_legs(p, points, lim)
    assert len(segs) == 2 and all(np.isfinite(s.duration) and s.duration > 0 for s in segs)
    planned = 0.8 * np.asarray(p.force_limits)
    peak = np.zeros(3)
    for s in segs:
        for tau in np.linspace(0.0, s.duration, 200):
            q, qd, qdd = s.sample(tau)
            peak = np.maximum(peak, np.abs(dyn.inverse_dynamics(p, q, qd, qdd)) / planned)
    assert peak.max() <= 1.0 + 1e-3, peak
    assert peak.max() > 0.5  # a force limit is what times some of it
