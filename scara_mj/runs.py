"""Running scenarios and writing their outputs (log, metrics) atomically."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .scenario import Scenario
from .atomic import atomic_write_bytes
from .sim import SimLog, SimulationError, compute_metrics

__all__ = ["write_run", "run_scenario", "compare_controllers", "format_metrics", "check_out_dir",
           "PAPER_FIXED_POINT_TOL", "PAPER_PATH_TOL"]

PAPER_FIXED_POINT_TOL = 1e-3   # rad and m: the fixed point must settle within this
PAPER_PATH_TOL = 1e-3          # rad: max tracking error of the pi/6 path


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def to_json(obj: Any) -> str:
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v
    return json.dumps(clean(obj), indent=2, default=_json_default)


def check_out_dir(out: str | Path) -> Path:
    """Create ``out`` if needed and check it is writable, before any simulation runs."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".scara_mj_write_test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"output folder {str(out)!r} is not writable: {e.strerror or e}") from None
    return out


def write_run(log: SimLog, metrics: dict, out: Path, stem: str = "log") -> dict[str, Path]:
    """Write ``<stem>.npz``, ``<stem>.csv`` and ``metrics.json`` atomically."""
    paths = {"npz": log.save_npz(out / f"{stem}.npz"), "csv": log.save_csv(out / f"{stem}.csv")}
    paths["metrics"] = atomic_write_bytes(out / "metrics.json", to_json(metrics).encode())
    return paths


def run_scenario(sc: Scenario, out: Path | None = None, *, plant: str | None = None,
                 progress: bool = False) -> tuple[SimLog, dict]:
    """Run and (if ``out``) write; a failed run still writes the partial log, then raises."""
    if out is not None:
        check_out_dir(out)
    try:
        log = sc.run(plant=plant, progress=progress)
    except SimulationError as e:
        if out is not None and e.log is not None and len(e.log):
            m = compute_metrics(e.log, sc.params)
            m["failed"] = str(e)
            write_run(e.log, m, out)
        raise
    metrics = compute_metrics(log, sc.params)
    metrics["scenario"] = sc.name
    if "objects" in log.meta:
        metrics["objects"] = log.meta["objects"]
    if out is not None:
        write_run(log, metrics, out)
    return log, metrics


def format_metrics(m: dict) -> str:
    f3 = lambda xs: "  ".join(f"{x:10.3e}" if isinstance(x, (int, float)) else f"{x!s:>10}" for x in xs)
    rows = [f"{'':22}{'theta1':>10}  {'theta2':>10}  {'d3':>10}",
            f"{'RMS error':22}{f3(m['rms_error'])}",
            f"{'max error':22}{f3(m['max_error'])}",
            f"{'final error':22}{f3(m['final_error'])}",
            f"{'settling time [s]':22}{f3(m['settling_time'])}",
            f"{'overshoot [%]':22}{f3(m['overshoot_percent'])}",
            f"{'peak force':22}{f3(m['peak_force'])}",
            f"{'RMS force':22}{f3(m['rms_force'])}",
            f"energy used {m['energy_used_J']:.4g} J; saturated steps {100 * m['saturated_fraction']:.2f} %; "
            f"wall time {m.get('wall_time', float('nan')):.2f} s; real-time factor {m.get('real_time_factor', float('nan')):.2f}"]
    return "\n".join(rows)


def compare_controllers(scenarios: Sequence[Scenario], controllers: Sequence[str],
                        progress: bool = False, logs: dict | None = None) -> list[dict]:
    """Run every scenario under every controller (default settings) and collect metrics.
    If ``logs`` is a dict, the logs are stored in it under ``(scenario, controller)``."""
    rows = []
    for sc in scenarios:
        for name in controllers:
            s2 = sc if name == sc.controller else sc.with_controller(name)
            s2.make_controller()
            log = s2.run(progress=progress)
            m = compute_metrics(log, s2.params)
            rows.append({"scenario": sc.name, "controller": name, **m})
            if logs is not None:
                logs[(sc.name, name)] = log
    return rows


def format_comparison(rows: list[dict]) -> str:
    head = (f"{'scenario':<20}{'controller':<17}{'max err th1':>12}{'max err th2':>12}{'max err d3':>12}"
            f"{'final err':>11}{'settle [s]':>11}{'peak |tau1|':>12}{'sat %':>7}{'RTF':>7}")
    lines = [head, "-" * len(head)]
    for r in rows:
        fe = max(r["final_error"])
        st = max(r["settling_time"])
        lines.append(f"{r['scenario']:<20}{r['controller']:<17}{r['max_error'][0]:12.3e}{r['max_error'][1]:12.3e}"
                     f"{r['max_error'][2]:12.3e}{fe:11.2e}{st:11.3f}{r['peak_force'][0]:12.3f}"
                     f"{100 * r['saturated_fraction']:7.2f}{r.get('real_time_factor', float('nan')):7.2f}")
    return "\n".join(lines)
