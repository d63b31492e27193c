"""A PD controller with inverse-dynamics feedforward, written as a plug-in would be:

    tau = Kp (q_ref - q) + Kd (qd_ref - qd) + [M(q) qdd_ref + C(q, qd) qd_ref + G(q) - passive(q, qd)]

It uses every hook of :class:`scara_mj.control.Controller` (reset, set_goal, observe,
diagnostics, update_model, compiled_law, after_compiled_run) and hands the compiled engine its
own law: :func:`feedforward_pd_kernel`, a numba kernel of the plug-in signature. The Python
``__call__`` below is the reference the kernel is checked against.
"""

from __future__ import annotations

import numpy as np

from scara_mj.control import Controller
from scara_mj.control.plugin_law import PluginLaw, plugin_kernel
from scara_mj.model import closed_form as cf

# params layout: kp (3), kd (3), feedforward flag (1); state: steps taken, grasps seen, |e| max
KP, KD, FF = slice(0, 3), slice(3, 6), 6
STEPS, CHANGES, EMAX = 0, 1, 2


@plugin_kernel
def feedforward_pd_kernel(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):
    T = np.empty(cf.N_TERMS)
    cf.terms_into(constants, q, qd, T)
    for i in range(3):
        e = rq[i] - q[i]
        s = params[i] * e + params[3 + i] * (rqd[i] - qd[i])
        if params[FF] != 0.0:
            s += T[18 + i] - T[21 + i]
            for j in range(3):
                s += T[3 * i + j] * rqdd[j] + T[9 + 3 * i + j] * rqd[j]
        u[i] = s
        if abs(e) > state[EMAX]:
            state[EMAX] = abs(e)
    state[STEPS] += 1.0
    return 0


class FeedforwardPD(Controller):
    """PD plus inverse-dynamics feedforward.

    Settings (a scenario's ``[controller.settings]``): ``kp``, ``kd`` (a number or 3:
    N m/rad, N m/rad, N/m and N m s/rad, N m s/rad, N s/m), ``feedforward`` (true/false).
    Diagnostics: ``steps`` (control steps taken), ``model_changes`` (grasps and releases
    seen), ``max_error`` (the largest |q_ref - q| so far, rad or m).
    """

    name = "pd_feedforward"
    settings_schema = {"kp": "numbers3", "kd": "numbers3", "feedforward": "bool"}

    def __init__(self, kp=(60.0, 40.0, 2000.0), kd=(4.0, 2.0, 80.0), feedforward: bool = True):
        self.params = np.zeros(7)
        self.params[KP] = np.broadcast_to(np.asarray(kp, float), 3)
        self.params[KD] = np.broadcast_to(np.asarray(kd, float), 3)
        self.params[FF] = 1.0 if feedforward else 0.0
        self.state = np.zeros(3)
        self.goal = None
        self.sensors_seen = 0
        self.compiled_runs = 0

    # ---- the hooks -------------------------------------------------------------------------
    def reset(self, model, dt):
        super().reset(model, dt)
        self.state[:] = 0.0

    def set_goal(self, q_goal):
        super().set_goal(q_goal)
        self.goal = np.asarray(q_goal, float)

    def observe(self, sensors):
        self.sensors_seen += 1  # a motor plant's currents; this law does not use them

    def diagnostics(self):
        return {
            "steps": float(self.state[STEPS]),
            "model_changes": float(self.state[CHANGES]),
            "max_error": float(self.state[EMAX]),
        }

    def update_model(self, model, change=None):
        # self.model is already the new one (the payload on the tool after a grasp)
        self.state[CHANGES] += 1.0

    def compiled_law(self):
        return PluginLaw(
            feedforward_pd_kernel,
            self.model.constants,
            self.params,
            self.state,
            diag_names=("steps", "model_changes", "max_error"),
            diag_index=np.array([STEPS, CHANGES, EMAX], dtype=np.int64),
        )

    def after_compiled_run(self):
        self.compiled_runs += 1

    # ---- the reference law, in numpy ------------------------------------------------------------
    def __call__(self, t, q, qd, ref):
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        m, p = self.model, self.params
        e = ref.q - q
        u = p[KP] * e + p[KD] * (ref.qd - qd)
        if p[FF] != 0.0:
            u = u + m.M(q) @ ref.qdd + m.C(q, qd) @ ref.qd + m.G(q) - m.passive(q, qd)
        self.state[EMAX] = max(self.state[EMAX], float(np.abs(e).max()))
        self.state[STEPS] += 1.0
        return u
