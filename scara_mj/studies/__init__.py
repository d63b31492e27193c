"""The studies: the package's longer computations as library functions, each returning its
results (the command line only parses, calls and prints): benchmarks (:mod:`.bench`),
robustness sweeps on a pool or Dask (:mod:`.sweep`), the industrial standard cycle
(:mod:`.cycle`), identification from logs (:mod:`.identification`), the DC-motor study
(:mod:`.motors`) and the paper's errata measured (:mod:`.errata`). Their figures are drawn by
:mod:`scara_mj.outputs.plots`, their tables by :mod:`scara_mj.outputs.report`."""

from scara_mj._lazy import lazy_getattr as _lazy_getattr

#: name -> its module (loaded on first access: importing the package stays light).
_API = {
    "run_bench": ".bench",
    "load_sweep": ".sweep",
    "run_sweep": ".sweep",
    "standard_cycle": ".cycle",
    "identify_log": ".identification",
    "read_log": ".identification",
    "motor_study": ".motors",
    "errata_markdown": ".errata",
}

__all__ = sorted(_API)


__getattr__ = _lazy_getattr(__name__, _API, globals())
