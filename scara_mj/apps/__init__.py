"""The applications on top: the command line (:mod:`.cli`), the demo, benchmarks, sweeps,
studies and the errata page. Thin: they parse, call the layers below and print."""

from scara_mj._lazy import lazy_getattr as _lazy_getattr

#: name -> its module (loaded on first access: importing the package stays light).
_API = {"main": ".cli", "run_demo": ".demo"}

__all__ = sorted(_API)


__getattr__ = _lazy_getattr(__name__, _API, globals())
