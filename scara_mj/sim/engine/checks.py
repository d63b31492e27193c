"""Whether the compiled engine can run a set-up, asked of each part as it declares itself."""

from __future__ import annotations

from ...control.controllers.base import Controller, controller_label
from ...control.plugin_law import PluginLaw, check_diagnostic_names

__all__ = ["compiled_engine_blockers", "check_law_diagnostics"]


def _diagnostic_names(controller: Controller):
    """The names of ``controller.diagnostics()`` before the first step, or None if it raised."""
    try:
        return tuple(controller.diagnostics() or {})
    except Exception:  # noqa: BLE001 - reported by the Python step (with the time), not here
        return None


def compiled_engine_blockers(plant, controller: Controller | None, hooks) -> list[str]:
    """Why ``engine="compiled"`` cannot run this set-up (empty: it can). It asks each part:
    the plant for its MuJoCo handles, the controller for its law and the diagnostics the law
    declares it logs (``diag_names``), each hook whether it declares it acts every step."""
    why = []
    if plant.compiled_handles() is None:
        why.append(
            f"physics {plant.kind} ({type(plant).__name__}) offers the compiled engine no MuJoCo arm "
            "(compiled_handles() is None: only MujocoPlant has one; a motor or analytic plant runs in Python)"
        )
    if controller is not None:
        if plant.sensors() is not None:
            why.append("the controller observes extra sensors")
        law = controller.compiled_law()
        label = controller_label(controller)
        if law is None:
            why.append(
                f"controller {label!r} offers no compiled law "
                "(built-ins: pd, computed_torque, lqr, sdre with the coupled structure and solver fast; "
                "a plug-in: compiled_law() returning a PluginLaw)"
            )
        elif not isinstance(law, PluginLaw):
            names = _diagnostic_names(controller)
            if names is None:
                why.append(
                    f"controller {label!r}: diagnostics() raised before the first step (the Python step reports it)"
                )
            elif names != tuple(law.diag_names):
                why.append(
                    f"controller {label!r}: diagnostics() gives {names} but its compiled law logs "
                    f"{tuple(law.diag_names)} (the Python step logs what diagnostics() gives)"
                )
    for h in hooks:
        if h.acts_every_step:
            why.append(f"hook {h!r} acts every step (acts_every_step; a hook that says when it acts has next_time(t))")
    return why


def check_law_diagnostics(controller: Controller | None, law, label: str) -> None:
    """Refuse a plug-in law whose ``diag_names`` are not the names of the controller's own
    ``diagnostics()`` (see :func:`scara_mj.control.plugin_law.check_diagnostic_names`); a
    ``diagnostics()`` that raises before the first step is left to the Python step, which
    reports it at that step."""
    if controller is None or not isinstance(law, PluginLaw):
        return
    names = _diagnostic_names(controller)
    if names is not None:
        check_diagnostic_names(law, list(names), label)
