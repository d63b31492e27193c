"""
Your own controller, from a class to an entry point
===================================================

A controller is a subclass of :class:`scara_mj.control.Controller`: ``__call__`` computes the
force, every other hook has a default. We write a PD with an inverse-dynamics feedforward,
give it settings and a diagnostic, run it from Python and from a scenario file, hand the
compiled engine its law, and say how a package registers it for everyone.
"""

# %%
# The class. ``self.model`` is the analytic model (M, C, G, passive forces for the current
# payload); ``update_model`` is told when a box is grasped or released.
import numpy as np

from scara_mj import Controller


class FeedforwardPD(Controller):
    name = "feedforward_pd"
    settings_schema = {"kp": "numbers3", "kd": "numbers3", "feedforward": "bool"}

    def __init__(self, kp=(60.0, 40.0, 2000.0), kd=(4.0, 2.0, 80.0), feedforward=True):
        self.kp, self.kd, self.ff = np.asarray(kp, float), np.asarray(kd, float), feedforward
        self.grasps = 0

    def __call__(self, t, q, qd, ref):
        u = self.kp * (ref.q - q) + self.kd * (ref.qd - qd)
        if self.ff:
            u = u + self.model.inverse(q, ref.qd, ref.qdd)  # M qdd_r + C qd_r + G - passive
        return u

    def update_model(self, model, change=None):
        if change is not None and change.kind == "grasp":
            self.grasps += 1

    def diagnostics(self):
        return {"grasps": float(self.grasps)}


# %%
# From Python, on the shipped pick-and-place (fast physics), 6 s of it to keep this short.
from scara_mj import load_scenario, run, scenario_path

sc = load_scenario(scenario_path("pick_and_place_fast"))
log = run(sc, controller=FeedforwardPD(), duration=6.0)
print(log.meta["controller"], log.meta["engine"], "grasps seen:", log.diagnostics["grasps"][-1])

# %%
# From a scenario file: ``module:Class`` is found beside the scenario. (A package registers
# it for everyone with an entry point in its ``pyproject.toml``::
#
#     [project.entry-points."scara_mj.controllers"]
#     feedforward_pd = "mypkg.ctrl:FeedforwardPD"
#
# and then ``scara-mj demo --controller feedforward_pd`` finds it;
# ``examples/scara_mj_plugin_example`` in the repository is such a package.)
import tempfile
from pathlib import Path

folder = Path(tempfile.mkdtemp())
(folder / "my_ctrl.py").write_text("""
import numpy as np
from scara_mj import Controller


class GravityPD(Controller):
    name = "gravity_pd"
    settings_schema = {"kp": "numbers3", "kd": "numbers3"}

    def __init__(self, kp=(60.0, 40.0, 2000.0), kd=(4.0, 2.0, 80.0)):
        self.kp, self.kd = np.asarray(kp, float), np.asarray(kd, float)

    def __call__(self, t, q, qd, ref):
        return self.kp * (ref.q - q) + self.kd * (ref.qd - qd) + self.model.G(q)
""")
(folder / "fixed.toml").write_text("""
[controller]
name = "my_ctrl:GravityPD"
[controller.settings]
kp = [80.0, 50.0, 3000.0]

[trajectory]
type = "hold"
q0 = [0.0, 0.5, 0.05]
target = [0.6, 0.9, 0.1]
duration = 1.0
""")
sc2 = load_scenario(folder / "fixed.toml")
log2 = run(sc2)
print("final error", abs(log2.q[-1] - [0.6, 0.9, 0.1]).max())

# %%
# A wrong setting is refused before the run, naming it.
try:
    load_scenario(folder / "fixed.toml").with_controller("my_ctrl:GravityPD", {"kp": [1.0, 2.0]})
except ValueError as e:
    print(e)

# %%
# In the compiled engine: return a ``PluginLaw`` (a numba kernel of the plug-in signature)
# from ``compiled_law``; the Python ``__call__`` stays the reference, and both engines agree.
from scara_mj import PluginLaw, plugin_kernel
from scara_mj.model import closed_form as cf


@plugin_kernel
def ff_pd_kernel(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):
    T = np.empty(cf.N_TERMS)
    cf.terms_into(constants, q, rqd, T)  # M, C(q, qd_r), G, passive at the state
    for i in range(3):
        s = params[i] * (rq[i] - q[i]) + params[3 + i] * (rqd[i] - qd[i]) + T[18 + i] - T[21 + i]
        for j in range(3):
            s += T[3 * i + j] * rqdd[j] + T[9 + 3 * i + j] * rqd[j]
        u[i] = s
    return 0


class CompiledFeedforwardPD(FeedforwardPD):
    # The grasp count is kept in the kernel's state too: the compiled engine logs it from there
    # (diag_names), the Python one from diagnostics(), and a run refuses a plug-in whose two
    # lists of names differ.
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.state = np.zeros(1)

    def update_model(self, model, change=None):
        super().update_model(model, change)
        self.state[0] = self.grasps

    def compiled_law(self):
        gains = np.concatenate([self.kp, self.kd])
        return PluginLaw(ff_pd_kernel, self.model.constants, gains, self.state, ("grasps",), np.array([0]))


sc3 = load_scenario(scenario_path("paper_path"))
a = run(sc3, controller=CompiledFeedforwardPD(), engine="compiled")
b = run(sc3, controller=CompiledFeedforwardPD(), engine="python")
print(
    f"compiled {a.meta['real_time_factor']:.0f}x, Python {b.meta['real_time_factor']:.0f}x real time; "
    f"max joint difference {abs(a.q - b.q).max():.1e} rad"
)

# %%
# ``check_plugin`` makes that comparison step by step (and runs a bounds-checked copy of the
# kernel): after each change to the kernel or to ``__call__``, it names the first step and
# joint where the two differ. ``scara-mj check-plugin SCENARIO`` is the same from the shell.
from scara_mj import check_plugin

print(check_plugin(CompiledFeedforwardPD, "paper_path", steps=500))
