"""The model layer: parameters and presets, kinematics, the closed-form dynamics (one
source: :mod:`.closed_form`), the MJCF, the symbolic derivation, the cross-validation
against MuJoCo and the DC drives. Imports nothing of the layers above."""

import importlib as _importlib
from typing import Any as _Any

#: name -> its module (loaded on first access: importing the package stays light).
_API = {
    "ScaraParams": ".params",
    "preset": ".params",
    "PRESETS": ".params",
    "load_params": ".params",
    "AnalyticModel": ".dynamics",
    "forward_kinematics": ".kinematics",
    "inverse_kinematics": ".kinematics",
    "workspace": ".kinematics",
    "linearize": ".linearize",
    "statespace": ".linearize",
    "build_model": ".mjcf",
    "cross_validate": ".validate",
    "identify": ".identify",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> _Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError("module {__name__!r} has no attribute {name!r}")
    value = getattr(_importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value
