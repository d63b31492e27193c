"""The applications on top: the command line (:mod:`.cli`), the demo, benchmarks, sweeps,
studies and the errata page. Thin: they parse, call the layers below and print."""

import importlib as _importlib
from typing import Any as _Any

#: name -> its module (loaded on first access: importing the package stays light).
_API = {"main": ".cli", "run_demo": ".demo"}

__all__ = sorted(_API)


def __getattr__(name: str) -> _Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError("module {__name__!r} has no attribute {name!r}")
    value = getattr(_importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value
