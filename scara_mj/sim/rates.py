"""The rates of a run: the defaults every run uses (a scenario's ``[sim]`` and the Python API
alike) and the one check of a control and a physics rate."""

from __future__ import annotations

import math

__all__ = ["DEFAULT_CONTROL_RATE", "DEFAULT_PHYSICS_RATE", "check_rates"]

#: Hz: the controller's rate and MuJoCo's integrator rate, unless a run says otherwise.
DEFAULT_CONTROL_RATE, DEFAULT_PHYSICS_RATE = 1000.0, 2000.0


def check_rates(control_rate: float, physics_rate: float, where: str = "") -> int:
    """Substeps per control step; ``ValueError`` unless ``physics_rate`` is a positive
    integer multiple of ``control_rate`` (both in Hz). The one place this is checked."""
    if not (isinstance(control_rate, (int, float)) and control_rate > 0 and math.isfinite(control_rate)):
        raise ValueError(f"{where}control_rate = {control_rate!r}: must be > 0 Hz")
    ratio = physics_rate / control_rate
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(
            f"{where}physics_rate = {physics_rate} Hz must be an integer multiple of control_rate = {control_rate} Hz"
        )
    return int(round(ratio))
