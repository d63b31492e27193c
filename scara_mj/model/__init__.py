"""The model layer: parameters and presets, kinematics, the closed-form dynamics (one
source: :mod:`.closed_form`), the MJCF, the symbolic derivation, the cross-validation
against MuJoCo, the DC drives and the import of a robot's URDF or MJCF. Imports nothing of
the layers above."""

from scara_mj._lazy import lazy_getattr as _lazy_getattr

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
    "import_robot": ".importer",
    "ImportedRobot": ".importer",
}

__all__ = sorted(_API)


__getattr__ = _lazy_getattr(__name__, _API, globals())
