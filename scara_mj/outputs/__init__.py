"""The outputs layer: video (:mod:`.render`), figures (:mod:`.plots`) and text reports
(:mod:`.report`). They read logs and metrics; they never run physics of their own."""

from scara_mj._lazy import lazy_getattr as _lazy_getattr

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


__getattr__ = _lazy_getattr(__name__, _API, globals())
