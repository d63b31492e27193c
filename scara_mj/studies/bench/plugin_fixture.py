"""The plug-in the bench's ``plugin_law`` part times: the built-in PD + gravity + spring law
written as an out-of-tree plug-in would write it, with the public plug-in API only
(:class:`~scara_mj.control.Controller`, :class:`~scara_mj.control.plugin_law.PluginLaw`,
:func:`~scara_mj.control.plugin_law.plugin_kernel` and the closed form's packed constants).

It is a fixture of the bench, not a controller of the package: it is not registered, and
nothing but :func:`scara_mj.studies.bench.bench_plugin_law` uses it. It lives in the package,
not in ``examples/scara_mj_plugin_example``, because ``scara-mj bench`` runs from an installed
package, which ships no examples; and the example's ``FeedforwardPD`` is another law than the
built-in PD, which the part's check (the same joint trajectory to rounding) needs.
"""

from __future__ import annotations

import numpy as np

from ...control.controllers import Controller, make_controller
from ...control.plugin_law import PluginLaw, plugin_kernel
from ...model import closed_form as cf
from ...model.closed_form import N_TERMS, terms_into

__all__ = ["PluginPD", "pd_gravity_kernel"]


@plugin_kernel
def pd_gravity_kernel(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):
    """The built-in PD + gravity + spring (integral off) as a plug-in kernel.

    Parameters
    ----------
    t, dt : float
        The time and the control period (unused: the law is static).
    q, qd : ndarray, shape (3,)
        The measured joint positions and rates.
    rq, rqd, rqdd : ndarray, shape (3,)
        The reference's positions, rates and accelerations (the last unused).
    constants : ndarray
        The controller model's packed constants (``model.constants``).
    params : ndarray, shape (6,)
        ``kp`` (3) then ``kd`` (3).
    state : ndarray
        Unused.
    u : ndarray, shape (3,)
        Written: the joint forces.

    Returns
    -------
    int
        0 (the step succeeded).
    """
    T = np.empty(N_TERMS)
    terms_into(constants, q, qd, T)
    for i in range(3):
        u[i] = (
            params[i] * (rq[i] - q[i])
            + params[3 + i] * (rqd[i] - qd[i])
            + T[18 + i]
            + constants[cf.K + i] * (q[i] - constants[cf.QREF + i])
        )
    return 0


class PluginPD(Controller):
    """PD + gravity + spring as a plug-in, with the built-in PD's default gains; its
    compiled law is :func:`pd_gravity_kernel`, its ``__call__`` the same law in numpy."""

    name = "pd_plugin"

    def __init__(self):
        d = make_controller("pd")
        self.gains = np.concatenate([d.kp, d.kd])
        self.state = np.zeros(1)

    def __call__(self, t, q, qd, ref):
        m = self.model
        return (
            self.gains[:3] * (ref.q - q)
            + self.gains[3:] * (ref.qd - qd)
            + m.G(q)
            + m.stiffness_matrix() @ (q - m.spring_ref())
        )

    def compiled_law(self):
        """The law for the compiled engine: :func:`pd_gravity_kernel` on the model's
        constants and the gains.

        Returns
        -------
        PluginLaw
            The kernel, ``model.constants``, the gains (kp then kd) and a one-entry state.
        """
        return PluginLaw(pd_gravity_kernel, self.model.constants, self.gains, self.state)
