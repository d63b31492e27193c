"""The outputs layer: video (:mod:`.render`), figures (:mod:`.plots`) and text reports
(:mod:`.report`). They read logs and metrics; they never run physics of their own."""

import importlib as _importlib
from typing import Any as _Any

#: name -> its module (loaded on first access: importing the package stays light).
_API = {
    "render_log": ".render",
    "VideoOptions": ".render",
    "LiveRenderer": ".render",
    "gl_backend": ".render",
    "RenderError": ".render",
    "describe_written": ".render",
    "fig4_workspace": ".plots",
    "fig5_fixed_point": ".plots",
    "fig6_path_tracking": ".plots",
    "fig_controller_comparison": ".plots",
    "fig_limit_profiles": ".plots",
    "fig_identification": ".plots",
    "save_figure": ".plots",
    "format_metrics": ".report",
    "format_table": ".report",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> _Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError("module {__name__!r} has no attribute {name!r}")
    value = getattr(_importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value
