"""The applications on top: the command line (:mod:`.cli`), the demo, benchmarks, sweeps,
studies and the errata page. Thin: they parse, call the layers below and print."""
