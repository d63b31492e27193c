"""The lazy exports of a package: its ``__getattr__`` loads a name from the module that
defines it on first access, so importing the package stays light (PEP 562)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, MutableMapping
from typing import Any


def lazy_getattr(package: str, api: Mapping[str, str], namespace: MutableMapping[str, Any]) -> Callable[[str], Any]:
    """The module-level ``__getattr__`` of ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__`` (relative module names in ``api`` resolve against it).
    api : Mapping[str, str]
        Exported name -> the module defining it (absolute, or relative such as ``".cli"``).
    namespace : MutableMapping[str, Any]
        The package's ``globals()``: a loaded name is stored there, so it is looked up once.
    """

    def __getattr__(name: str) -> Any:
        module = api.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        namespace[name] = value
        return value

    return __getattr__
