"""scara-mj identify against MuJoCo's own trajectory-matching toolbox, on the same log.

A robot unlike any preset (the paper's arm with a heavier quill, link 2 heavier with its COM
moved, other link inertias, viscous damping, armature and MuJoCo Coulomb friction on every
joint) runs the shipped ``excitation`` scenario; its log goes through emulated sensors
(18-bit encoders, 1 um quill steps, force noise 0.2 % of each limit). Then:

- ``identify`` (this package): the linear regressor, rows near velocity reversal left out,
  a consistent model (``make_consistent``, ``to_params``);
- ``mujoco.sysid`` (in the mujoco 4 wheels; ``pip install "scara-mj[sysid]"`` for its
  extras): Levenberg-Marquardt on MuJoCo rollouts over windows of the same log (joint
  positions), from the paper preset, over the same physical parameters.

Both models then predict the forces of an unseen motion (``validation_path`` on the same
robot, other noise) through the same filter (:func:`scara_mj.studies.identification.check_prediction`).
Prints wall time and per-joint prediction error side by side, and writes JSON with ``--out``.

    python scripts/sysid_comparison.py [--windows 40] [--window-s 0.5] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

# (name, ScaraParams field, index or None, lower, upper)
FIELDS = [
    ("link1_inertia", "link1_inertia", None, 1e-5, 0.05),
    ("link2_inertia", "link2_inertia", None, 1e-5, 0.05),
    ("link2_com", "link2_com", None, 0.05, 0.95),
    ("quill_mass", "quill_mass", None, 0.02, 1.0),
    *[(f"damping{j + 1}", "damping", j, 0.0, [0.5, 0.5, 5.0][j]) for j in range(3)],
    *[(f"armature{j + 1}", "armature", j, 0.0, [0.05, 0.05, 1.0][j]) for j in range(3)],
    *[(f"frictionloss{j + 1}", "frictionloss", j, 0.0, [0.5, 0.5, 3.0][j]) for j in range(3)],
]


def _with(prior, values: dict):
    changes: dict = {}
    for name, fld, j, _, _ in FIELDS:
        if j is None:
            changes[fld] = float(values[name])
        else:
            v = list(changes.get(fld, getattr(prior, fld)))
            v[j] = float(values[name])
            changes[fld] = tuple(v)
    return prior.replace(**changes, name="sysid")


def run_sysid(prior, t, q, tau, qd, windows: int, window_s: float):
    import mujoco
    from mujoco import sysid

    from scara_mj.model.mjcf import mjcf_text
    from scara_mj.model.params import JOINT_NAMES

    def spec_of(p):
        spec = mujoco.MjSpec.from_string(mjcf_text(p))
        for jn in JOINT_NAMES:
            s = spec.add_sensor()
            s.name, s.objname = f"{jn}_pos", jn
            s.type, s.objtype = mujoco.mjtSensor.mjSENS_JOINTPOS, mujoco.mjtObj.mjOBJ_JOINT
        return spec

    dt_ctrl = float(t[1] - t[0])
    spec = spec_of(prior)
    model = spec.compile()
    model.opt.timestep = dt_ctrl / 2
    spec.option.timestep = dt_ctrl / 2
    n = int(round(window_s / dt_ctrl))
    starts = np.linspace(int(0.3 / dt_ctrl), len(t) - n - int(0.3 / dt_ctrl), windows).astype(int)
    names, init, ctrls, sens = [], [], [], []
    data = mujoco.MjData(model)
    for k, s0 in enumerate(starts):
        tt = t[s0 : s0 + n] - t[s0]
        init.append(sysid.create_initial_state(model, q[s0], qd[s0], data.act))
        ctrls.append(sysid.TimeSeries(tt, tau[s0 : s0 + n]))
        sens.append(sysid.TimeSeries.from_names(tt, q[s0 : s0 + n], model))
        names.append(f"w{k}")
    ms = sysid.ModelSequences("scara", spec, names, init, ctrls, sens)
    params = sysid.ParameterDict()

    # What each field changes in the MJCF (the model built from the parameters: mjcf_text
    # alone knows the conventions; only the attributes the field touches are copied).
    touches = {
        "link1_inertia": [("body", "link1", "inertia")],
        "link2_inertia": [("body", "link2", "inertia")],
        "link2_com": [("body", "link2", "ipos")],
        "quill_mass": [("body", "quill", "mass"), ("body", "quill", "inertia")],
    }

    def modifier(fld, j):
        def apply(spec, par):
            new = spec_of(_with(prior, {**{nm: _value(nm) for nm, *_ in FIELDS}, par.name: float(par.value[0])}))
            if j is not None:
                setattr(spec.joint(JOINT_NAMES[j]), fld, getattr(new.joint(JOINT_NAMES[j]), fld))
                return
            for _, body, attr in touches[fld]:
                setattr(spec.body(body), attr, getattr(new.body(body), attr))

        return apply

    def _value(nm):
        for name, fld, j, *_ in FIELDS:
            if name == nm:
                return getattr(prior, fld) if j is None else getattr(prior, fld)[j]
        raise KeyError(nm)

    for name, fld, j, lo, hi in FIELDS:
        v = getattr(prior, fld) if j is None else getattr(prior, fld)[j]
        params.add(sysid.Parameter(name, nominal=float(v), min_value=lo, max_value=hi, modifier=modifier(fld, j)))
    params.move_off_bounds() if hasattr(params, "move_off_bounds") else None
    residual_fn = sysid.build_residual_fn(models_sequences=[ms])
    t0 = time.perf_counter()
    opt, _ = sysid.optimize(initial_params=params, residual_fn=residual_fn, optimizer="mujoco", verbose=False)
    wall = time.perf_counter() - t0
    return _with(prior, {nm: float(opt[nm].value[0]) for nm, *_ in FIELDS}), wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--windows", type=int, default=40, help="rollout windows for mujoco.sysid (40)")
    ap.add_argument("--window-s", type=float, default=0.5, help="length of each window, s (0.5)")
    ap.add_argument("--out", help="also write the results as JSON")
    args = ap.parse_args(argv)

    from scara_mj.atomic import atomic_write_json
    from scara_mj.model.identify import derivatives, emulate_sensors, identify, make_consistent, to_params
    from scara_mj.scenarios import scenario_path
    from scara_mj.sim.scenario import load_scenario, run
    from scara_mj.studies.identification import check_prediction, robot_with_friction

    truth = robot_with_friction("paper")
    exc = load_scenario(scenario_path("excitation"))
    prior = exc.params
    log = run(exc.with_plant(truth))
    q, tau = emulate_sensors(prior, log.q, log.tau, force_noise=0.002, seed=0)
    val = run(load_scenario(scenario_path("validation_path")).with_plant(truth))
    qv, tv = emulate_sensors(prior, val.q, val.tau, force_noise=0.002, seed=1)

    t0 = time.perf_counter()
    ours = to_params(make_consistent(identify(log.t, q, tau, prior.gravity), prior), prior)
    ours_wall = time.perf_counter() - t0
    qd = derivatives(log.t, q)[1]
    theirs, theirs_wall = run_sysid(prior, log.t, q, tau, qd, args.windows, args.window_s)

    rows = {}
    for name, p, wall in (("scara-mj identify", ours, ours_wall), ("mujoco.sysid", theirs, theirs_wall)):
        c = check_prediction(p, val.t, qv, tv)
        rows[name] = {
            "wall_s": wall,
            "relative_rms_error_moving": c["relative_rms_error"],
            "relative_rms_error_every_sample": c["all_samples_relative_rms_error"],
            "damping": list(p.damping),
            "frictionloss": list(p.frictionloss),
            "quill_mass": p.quill_mass,
        }
    c = check_prediction(truth, val.t, qv, tv)
    rows["true model"] = {
        "wall_s": None,
        "relative_rms_error_moving": c["relative_rms_error"],
        "relative_rms_error_every_sample": c["all_samples_relative_rms_error"],
        "damping": list(truth.damping),
        "frictionloss": list(truth.frictionloss),
        "quill_mass": truth.quill_mass,
    }
    print(f"{'method':18s} {'time':>8s}  {'force error where moving':>26s}  {'every sample':>22s}")
    for name, r in rows.items():
        w = f"{r['wall_s']:.2f} s" if r["wall_s"] is not None else "-"
        mv = " ".join(f"{x:6.2%}" for x in r["relative_rms_error_moving"])
        ev = " ".join(f"{x:6.2%}" for x in r["relative_rms_error_every_sample"])
        print(f"{name:18s} {w:>8s}  {mv:>26s}  {ev:>22s}")
    for name, r in rows.items():
        print(
            f"{name:18s} damping {np.round(r['damping'], 4)}  friction {np.round(r['frictionloss'], 4)}  "
            f"quill {r['quill_mass']:.4f} kg"
        )
    if args.out:
        atomic_write_json(args.out, {"windows": args.windows, "window_s": args.window_s, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
