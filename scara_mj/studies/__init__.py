"""The studies: the package's longer computations as library functions, each returning its
results (the command line only parses, calls and prints): benchmarks (:mod:`.bench`),
robustness sweeps on a pool or Dask (:mod:`.sweep`), the industrial standard cycle
(:mod:`.cycle`), identification from logs (:mod:`.identification`), the DC-motor study
(:mod:`.motors`) and the paper's errata measured (:mod:`.errata`). Their figures are drawn by
:mod:`scara_mj.outputs.plots`, their tables by :mod:`scara_mj.outputs.report`."""
