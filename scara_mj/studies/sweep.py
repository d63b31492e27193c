"""Robustness sweeps: one scenario over a grid or random samples of parameters, run in
parallel on a local process pool or on a Dask cluster with the same code.

A sweep file (TOML)::

    name = "payload_mismatch"
    scenario = "paper_path"          # a built-in scenario name or a path (relative to this file)
    mode = "grid"                    # or "random" (then `samples` draws, seeded by `seed`)
    samples = 100
    seed = 0
    duration = 4.0                   # optional: override the scenario's simulated time, s
    success_error = 1e-3             # a sample succeeds when its max hinge/quill error stays below

    [parameters]                     # grid: values = [...]; random: low/high (uniform) or values (choice)
    payload_mass = { values = [0.0, 0.15, 0.3] }
    controller = { values = ["sdre", "lqr", "computed_torque"] }
    integral = { values = [false, true] }

Sample parameters (everything the controller is NOT told unless said):

==================  ====================================================================
payload_mass        kg at the tool, in the plant only (the controller's model has none)
mass_error          relative error of the link and quill masses in the controller's model
inertia_error       relative error of the link inertias in the controller's model
friction            extra viscous damping on every joint of the plant (N m s/rad, N s/m)
noise_std           std of the measured-position noise (rad, rad, m) on every joint
delay_steps         control delay, steps
q_weight_scale      scales SDRE/LQR position weights
r_weight_scale      scales SDRE/LQR force weights
controller          controller name
integral            integral action on (SDRE, LQR, PD, computed torque)
==================  ====================================================================

Results stream to ``results.csv`` as samples finish (one row each, index first), so an
interrupted sweep keeps what it had; a rerun skips the indices already there. Each sample
is seeded from (seed, index): a rerun gives identical numbers, whichever executor runs it.
A sample that raises is recorded with status "failed" and its error text; the sweep goes on.

A sweep's folder belongs to one sweep: ``sweep.json`` (:data:`MANIFEST`) holds the digest of
what decides its rows (:func:`sweep_definition`), and a run of another sweep into that folder
is refused, naming both, instead of resuming it.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import inspect
import io
import itertools
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._blas import single_threaded_blas
from .._progress import progress_bar
from .._version import __version__
from ..atomic import atomic_write_bytes, atomic_write_json, output_target, to_json
from ..control.controllers import make_controller
from ..model.dynamics import AnalyticModel
from ..model.params import read_toml
from ..outputs import plots
from ..scenarios import scenario_path, shipped_scenarios
from ..schema import Bounds, Field, check_table
from ..sim.core import check_seed
from ..sim.errors import SimulationError
from ..sim.log import compute_metrics
from ..sim.mujoco_timer import timers_off, timers_state
from ..sim.scenario import (
    Scenario,
    build_simulation,
    check_controller,
    check_duration,
    check_out_dir,
    finish_run,
    load_scenario,
    scenario_world,
)

__all__ = [
    "SWEEP_FIELDS",
    "SweepSpec",
    "load_sweep",
    "sweep_from_dict",
    "sample_specs",
    "sample_simulation",
    "run_sample",
    "run_samples",
    "run_sweep",
    "DEFAULT_BATCH",
    "SAMPLE_PARAMETERS",
    "write_sweep_figures",
    "read_table",
    "MANIFEST",
    "sweep_definition",
    "sweep_digest",
]

SAMPLE_PARAMETERS = {
    "payload_mass": "float",
    "mass_error": "float",
    "inertia_error": "float",
    "friction": "float",
    "noise_std": "float",
    "delay_steps": "int",
    "q_weight_scale": "float",
    "r_weight_scale": "float",
    "controller": "str",
    "integral": "bool",
}
#: The range of each number parameter (its values, low and high): a mass, a damping, a
#: noise and a delay are not negative, a model error keeps the masses positive (> -1), a
#: weight scale is > 0.
SAMPLE_BOUNDS = {
    "payload_mass": Bounds(0.0),
    "mass_error": Bounds(-1.0, low_open=True),
    "inertia_error": Bounds(-1.0, low_open=True),
    "friction": Bounds(0.0),
    "noise_std": Bounds(0.0),
    "delay_steps": Bounds(0.0),
    "q_weight_scale": Bounds(0.0, low_open=True),
    "r_weight_scale": Bounds(0.0, low_open=True),
}
METRIC_COLUMNS = [
    "max_err_theta1",
    "max_err_theta2",
    "max_err_d3",
    "rms_err_theta1",
    "rms_err_theta2",
    "rms_err_d3",
    "final_err_max",
    "peak_tau1",
    "peak_tau2",
    "peak_f3",
    "energy_J",
    "saturated_fraction",
    "success",
    "wall_s",
]


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep file: the scenario, the mode (grid or random), the samples, the seed and the swept
    parameters."""

    name: str
    scenario: str
    mode: str
    samples: int
    seed: int
    parameters: dict[str, dict]
    duration: float | None = None
    success_error: float = 1e-3
    source: str = "<dict>"
    raw: dict = field(default_factory=dict, compare=False)


def _resolve_scenario(name: str, base: Path | None) -> str:
    if name in shipped_scenarios():
        return str(scenario_path(name))
    p = Path(name)
    if not p.is_absolute() and base is not None:
        p = base / p
    if not p.exists():
        raise ValueError(f"scenario = {name!r}: neither a built-in scenario nor an existing file")
    return str(p)


_KIND_TEXT = {"float": "a finite number", "int": "an integer", "str": "a string", "bool": "true or false"}


def _value_matches(kind: str, x) -> bool:
    if kind == "bool":
        return isinstance(x, bool)
    if kind == "str":
        return isinstance(x, str)
    if isinstance(x, bool):
        return False
    return isinstance(x, int) if kind == "int" else isinstance(x, (int, float)) and math.isfinite(x)


#: The top level of a sweep file (the ``[parameters]`` table: :data:`SAMPLE_PARAMETERS`).
SWEEP_FIELDS = {
    "name": Field("str", doc="the sweep's name (default: the file's stem)"),
    "scenario": Field("str", default="paper_path", doc="a shipped scenario or a file (relative to the sweep file)"),
    "mode": Field("str", default="grid", choices=("grid", "random"), doc="every combination, or random draws"),
    "samples": Field("count", default=100, high=1_000_000, doc="draws of a random sweep"),
    "seed": Field("int", default=0, doc="seed of the draws and of each sample's noise"),
    "parameters": Field("table", required=True, doc="the swept parameters: {values = [...]} or {low = a, high = b}"),
    "duration": Field("pos", high=600.0, unit="s", doc="simulated time of each sample (default: the scenario's)"),
    "success_error": Field("pos", default=1e-3, unit="rad or m", doc="a sample succeeds below this max error"),
}


def sweep_from_dict(data: dict, source: str = "<dict>", base: Path | None = None) -> SweepSpec:
    """A checked :class:`SweepSpec` from a parsed sweep file; one-line errors naming the key
    (the file's keys: :data:`SWEEP_FIELDS`)."""
    top = check_table(f"{source}:", data, SWEEP_FIELDS, defaults=True)
    mode, samples, seed, se = top["mode"], top["samples"], check_seed(top["seed"]), top["success_error"]
    duration = top.get("duration")
    params = dict(top["parameters"])
    if not params:
        raise ValueError(f"{source}: [parameters] must be a table with at least one parameter")
    for k, v in params.items():
        if k not in SAMPLE_PARAMETERS:
            raise ValueError(f"{source}: [parameters] unknown parameter {k!r}; allowed: {', '.join(SAMPLE_PARAMETERS)}")
        if not isinstance(v, dict) or not (set(v) <= {"values", "low", "high"}) or not v:
            raise ValueError(f"{source}: [parameters] {k} = {v!r}: give {{values = [...]}} or {{low = a, high = b}}")
        kind, b = SAMPLE_PARAMETERS[k], SAMPLE_BOUNDS.get(k, Bounds())
        what = _KIND_TEXT[kind] + (f" {b.text}" if b.text else "")
        if "values" in v:
            if not isinstance(v["values"], list) or not v["values"]:
                raise ValueError(f"{source}: [parameters] {k}.values must be a non-empty list")
            for x in v["values"]:
                if not _value_matches(kind, x) or (kind in ("float", "int") and not b.contains(x)):
                    raise ValueError(f"{source}: [parameters] {k}.values: {x!r} is not {what}")
        else:
            if mode == "grid":
                raise ValueError(f"{source}: [parameters] {k}: a grid needs values = [...], not low/high")
            if kind not in ("float", "int"):
                raise ValueError(f"{source}: [parameters] {k}: {what}: give values = [...], not low/high")
            lo, hi = v.get("low"), v.get("high")
            if not all(_value_matches("float", x) and b.contains(x) for x in (lo, hi)) or not lo <= hi:  # type: ignore[arg-type, operator]  # numbers: checked just before
                raise ValueError(f"{source}: [parameters] {k}: need low <= high, each {what}, got {lo!r}, {hi!r}")
        if k == "controller":
            for c in v.get("values", []):
                make_controller(c)
    if mode == "grid" and "samples" in data:
        n = math.prod(len(v["values"]) for v in params.values())
        raise ValueError(f"{source}: samples: only for mode = 'random'; a grid runs every combination ({n})")
    name = top.get("name", Path(source).stem)
    scen = _resolve_scenario(top["scenario"], base)
    if duration is not None:
        _check_sweep_duration(scen, float(duration), source)
    return SweepSpec(
        str(name),
        scen,
        mode,
        samples,
        seed,
        params,
        None if duration is None else float(duration),
        float(se),
        source,
        data,
    )


def _check_sweep_duration(scenario: str, duration: float, source: str) -> None:
    """Refuse a sweep's ``duration`` that stops its samples before the scenario's plan ends
    (the check ``[sim] duration`` gets: :func:`~scara_mj.sim.scenario.build.check_duration`)."""
    try:
        sc = load_scenario(scenario)
        plan = scenario_world(sc).plan()
    except Exception:  # noqa: BLE001 - a scenario that cannot load fails each sample, named there
        return
    try:
        check_duration(sc, plan, duration, key="duration", default=f"the duration of {sc.source}")
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from None


def load_sweep(path) -> SweepSpec:
    """Load and check a sweep file."""
    path = Path(path)
    return sweep_from_dict(read_toml(path, "sweep file"), source=str(path), base=path.parent)


def sample_specs(spec: SweepSpec) -> list[dict]:
    """Every sample's parameters, with its index and seed (deterministic)."""
    names = sorted(spec.parameters)
    out = []
    if spec.mode == "grid":
        for i, combo in enumerate(itertools.product(*(spec.parameters[n]["values"] for n in names))):
            out.append({"index": i, "seed": spec.seed * 1_000_003 + i, **dict(zip(names, combo))})
        return out
    rng = np.random.default_rng(spec.seed)
    for i in range(spec.samples):
        s: dict[str, Any] = {"index": i, "seed": spec.seed * 1_000_003 + i}
        for n in names:
            v = spec.parameters[n]
            if "values" in v:
                s[n] = v["values"][int(rng.integers(len(v["values"])))]
            else:
                x = float(rng.uniform(v["low"], v["high"]))
                s[n] = round(x) if SAMPLE_PARAMETERS[n] == "int" else x
        out.append(s)
    return out


def _load_checked(path) -> Scenario:
    """The sweep's scenario file loaded and its controller's settings checked: a bad setting
    fails every sample with one line naming the file."""
    sc = load_scenario(path)
    check_controller(sc)
    return sc


def sample_simulation(scenario, sample: dict, duration: float | None):
    """One sample's run, built, not run.

    Parameters
    ----------
    scenario : str, Path or Scenario
        The sweep's scenario: a path, or loaded (a batch loads its file once).
    sample : dict
        One of :func:`sample_specs`' samples (a ``seed`` and the parameters it sets).
    duration : float or None
        Seconds to simulate (None: the scenario's).

    Returns
    -------
    tuple
        (:class:`~scara_mj.sim.core.Simulation`, its world, the plant's
        :class:`~scara_mj.model.params.ScaraParams`): the sample's plant, controller and
        inputs as :func:`run_sample` runs them.
    """
    sc = _load_checked(scenario) if isinstance(scenario, (str, Path)) else scenario
    if sample.get("raise"):  # test hook: a worker that fails
        raise RuntimeError(str(sample["raise"]))
    plant_p = sc.params
    if "payload_mass" in sample:
        plant_p = plant_p.with_payload(plant_p.payload_mass + float(sample["payload_mass"]))
    if "friction" in sample:
        plant_p = plant_p.replace(damping=tuple(np.asarray(plant_p.damping) + float(sample["friction"])))
    ctrl_p = sc.params
    if "mass_error" in sample:
        f = 1.0 + float(sample["mass_error"])
        ctrl_p = ctrl_p.replace(
            link1_mass=ctrl_p.link1_mass * f, link2_mass=ctrl_p.link2_mass * f, quill_mass=ctrl_p.quill_mass * f
        )
    if "inertia_error" in sample:
        f = 1.0 + float(sample["inertia_error"])
        ctrl_p = ctrl_p.replace(link1_inertia=ctrl_p.link1_inertia * f, link2_inertia=ctrl_p.link2_inertia * f)
    name = sample.get("controller", sc.controller)
    settings = dict(sc.controller_settings) if name == sc.controller else {}
    if "integral" in sample:
        settings["integral"] = bool(sample["integral"])
    for key, scale in (("q_weight_scale", "q_weights"), ("r_weight_scale", "r_weights")):
        if key in sample and name in ("sdre", "lqr"):
            default = _weight_default(name, scale)
            settings[scale] = list(np.asarray(settings.get(scale, default), float) * float(sample[key]))
    ctrl = make_controller(name, search_paths=[sc.folder] if sc.folder else (), **settings)
    s = sc.sim
    noise = float(sample.get("noise_std", 0.0))
    sim, world = build_simulation(
        sc,
        controller=ctrl,
        plant_params=plant_p,
        duration=duration or s.duration,
        noise_std=(noise, noise, noise) if noise else s.noise_std,
        delay_steps=int(sample.get("delay_steps", s.delay_steps)),
        seed=int(sample["seed"]),
        controller_model=AnalyticModel(ctrl_p),
        engine=s.engine,
    )
    return sim, world, plant_p


def _sample_row(row: dict, log, plant_p, success_error: float) -> dict:
    """The sample's row with the metrics of its log."""
    m = compute_metrics(log, plant_p)
    mx = m["max_error_rad_rad_m"]
    row.update(
        status="ok",
        error="",
        max_err_theta1=mx[0],
        max_err_theta2=mx[1],
        max_err_d3=mx[2],
        rms_err_theta1=m["rms_error_rad_rad_m"][0],
        rms_err_theta2=m["rms_error_rad_rad_m"][1],
        rms_err_d3=m["rms_error_rad_rad_m"][2],
        final_err_max=max(m["final_error_rad_rad_m"]),
        peak_tau1=m["peak_force_Nm_Nm_N"][0],
        peak_tau2=m["peak_force_Nm_Nm_N"][1],
        peak_f3=m["peak_force_Nm_Nm_N"][2],
        energy_J=m["energy_used_J"],
        saturated_fraction=m["saturated_fraction"],
        success=bool(max(mx) < success_error),
    )
    return row


def _failed_row(row: dict, e: BaseException) -> dict:
    row.update(status="failed", error=f"{type(e).__name__}: {e}".replace("\n", " ")[:500])
    for c in METRIC_COLUMNS:
        row.setdefault(c, "")
    return row


@functools.cache
def _weight_default(controller: str, keyword: str):
    """The default of a weight keyword of a built-in controller (its class's signature)."""
    return inspect.signature(type(make_controller(controller))).parameters[keyword].default


def run_sample(scenario_path: str, sample: dict, duration: float | None = None, success_error: float = 1e-3) -> dict:
    """Run one sample; never raises: a failure is a row with status "failed". BLAS runs on
    one thread meanwhile (:func:`scara_mj._blas.single_threaded_blas`: its workers would
    spin on the cores the other samples of a sweep use)."""
    with single_threaded_blas():
        return _run_sample(scenario_path, sample, duration, success_error)


def _run_sample(scenario_path: str, sample: dict, duration: float | None, success_error: float) -> dict:
    t0 = time.perf_counter()
    row: dict[str, Any] = {k: sample[k] for k in sample}
    try:
        sim, world, plant_p = sample_simulation(scenario_path, sample, duration)
        try:
            log = sim.run()
        except SimulationError as e:
            finish_run(sim, world, e)
            raise
        finish_run(sim, world, log)
        _sample_row(row, log, plant_p, success_error)
    except Exception as e:  # noqa: BLE001 - a failing sample is data, not a crash
        _failed_row(row, e)
    row["wall_s"] = time.perf_counter() - t0
    return row


def run_samples(
    scenario_path: str,
    samples: list[dict],
    duration: float | None = None,
    success_error: float = 1e-3,
    threads: int | None = 1,
) -> list[dict]:
    """Run ``samples`` as one batch (:func:`~scara_mj.sim.batch.run_batch`) on ``threads``
    threads (None: every core); the rows are those :func:`run_sample` gives, to the last bit
    (each log is the one it has alone), ``wall_s`` the batch's time shared out. Never raises.
    BLAS on one thread meanwhile, as :func:`run_sample`."""
    with single_threaded_blas():
        return _run_samples(scenario_path, samples, duration, success_error, threads)


def _run_samples(scenario_path, samples, duration, success_error, threads) -> list[dict]:
    from ..sim.batch import run_batch

    t0 = time.perf_counter()
    rows = [{k: s[k] for k in s} for s in samples]
    built, where = [], []
    try:
        scenario: Any = _load_checked(scenario_path)
    except Exception as e:  # noqa: BLE001 - every sample fails, as each would alone
        scenario = e
    for j, s in enumerate(samples):
        try:
            if isinstance(scenario, BaseException):
                raise scenario
            built.append(sample_simulation(scenario, s, duration))
            where.append(j)
        except Exception as e:  # noqa: BLE001 - a failing sample is data, not a crash
            _failed_row(rows[j], e)
    if built:
        try:
            outcomes = run_batch([b[0] for b in built], threads=threads)
        except Exception as e:  # noqa: BLE001 - the batch itself: every sample fails, named
            outcomes = [e] * len(built)
        for (sim, world, plant_p), j, out in zip(built, where, outcomes):
            try:
                if isinstance(out, BaseException):
                    if isinstance(out, SimulationError):
                        finish_run(sim, world, out)
                    raise out
                finish_run(sim, world, out)
                _sample_row(rows[j], out, plant_p, success_error)
            except Exception as e:  # noqa: BLE001
                _failed_row(rows[j], e)
    wall = (time.perf_counter() - t0) / max(1, len(samples))
    for r in rows:
        r["wall_s"] = wall
    return rows


def _columns(spec: SweepSpec) -> list[str]:
    return ["index", "seed", *sorted(spec.parameters), "status", "error", *METRIC_COLUMNS]


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _read_done(path: Path) -> dict[int, dict]:
    if not path.exists():
        return {}
    done = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            # A torn last line of an interrupted run lacks its trailing columns: skip it.
            if row.get("status") not in ("ok", "failed") or row.get("wall_s") in (None, ""):
                continue
            try:
                done[int(row["index"])] = row
            except (KeyError, ValueError):
                continue
    return done


def _write_rows(path: Path, cols: list[str], rows: dict[int, dict]) -> None:
    """The rows (by sample index) as CSV with header ``cols``, written atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for i in sorted(rows):
        w.writerow(rows[i])
    atomic_write_bytes(path, buf.getvalue().encode())


#: The file in a sweep's folder that names the sweep its rows belong to (:func:`run_sweep`).
MANIFEST = "sweep.json"


def _sample_count(spec: SweepSpec) -> int:
    if spec.mode == "grid":
        return math.prod(len(v["values"]) for v in spec.parameters.values())
    return spec.samples


def _plugin_beside(folder: Path, name) -> Path | None:
    """The file of a ``module:Class`` plug-in ``name`` found beside a scenario in ``folder``
    (the place :mod:`scara_mj.plugins` looks after ``sys.path``), or None."""
    if not isinstance(name, str) or ":" not in name:
        return None
    parts = name.partition(":")[0].split(".")
    for path in (folder.joinpath(*parts).with_suffix(".py"), folder.joinpath(*parts, "__init__.py")):
        if path.is_file():
            return path
    return None


def _scenario_digest(spec: SweepSpec) -> str:
    """sha256 of the scenario's content: its parsed tables (a comment or a layout change is
    not a change) and the bytes of the plug-in modules it, or the sweep, names that lie
    beside it."""
    path = Path(spec.scenario)
    data = read_toml(path, "scenario")
    h = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode())
    names = [
        (data.get("controller") or {}).get("name"),
        (data.get("world") or {}).get("type"),
        (data.get("trajectory") or {}).get("type"),
        *spec.parameters.get("controller", {}).get("values", []),
    ]
    for plugin in sorted({str(p) for p in (_plugin_beside(path.parent, n) for n in names) if p is not None}):
        h.update(plugin.encode() + b"\0" + Path(plugin).read_bytes())
    return h.hexdigest()


def sweep_definition(spec: SweepSpec) -> dict:
    """What decides the rows of the sweep ``spec``: everything a sample's numbers depend on,
    and nothing that only decides how they are scheduled (workers, executor, batch, threads:
    the rows are the same to the last bit).

    Parameters
    ----------
    spec : SweepSpec
        A checked sweep (:func:`load_sweep`).

    Returns
    -------
    dict
        ``mode``, ``samples`` (the number of samples), ``seed``, ``parameters`` (the swept
        values or ranges), ``duration`` (s, None: the scenario's), ``success_error`` (rad or
        m) and ``scenario_content`` (sha256 of the scenario's parsed tables and of the
        plug-in modules beside it that it or the sweep names). Not the sweep's name, nor the
        files' paths, nor the version of scara_mj (``sweep.json`` records it, unchecked).

    Raises
    ------
    ValueError
        When the scenario's file can no longer be read.
    """
    return {
        "mode": spec.mode,
        "samples": _sample_count(spec),
        "seed": spec.seed,
        "parameters": spec.parameters,
        "duration": spec.duration,
        "success_error": spec.success_error,
        "scenario_content": _scenario_digest(spec),
    }


def _digest_of(definition: dict) -> str:
    return hashlib.sha256(json.dumps(definition, sort_keys=True, default=str).encode()).hexdigest()


def sweep_digest(spec: SweepSpec) -> str:
    """sha256 (hex) of :func:`sweep_definition`: two sweeps with the same digest give the
    same rows; a sweep's folder (:data:`MANIFEST`) records it.

    Parameters
    ----------
    spec : SweepSpec
        A checked sweep.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    return _digest_of(sweep_definition(spec))


def _label(name, source) -> str:
    return f"sweep {name!r} ({source})"


def _differences(old: dict, new: dict) -> str:
    """The keys of two sweep definitions that differ, with both values where they are short."""
    out = []
    for k in new:
        a, b = old.get(k), new[k]
        if a == b:
            continue
        if k == "parameters" and isinstance(a, dict):
            names = sorted(n for n in set(a) | set(b) if a.get(n) != b.get(n))
            out.append(f"parameters ({', '.join(names)})")
        elif k == "scenario_content":
            out.append("the scenario's content")
        else:
            out.append(f"{k} ({a!r} vs {b!r})")
    return ", ".join(out) or "their digests only"


def _check_folder(
    spec: SweepSpec, out: Path, definition: dict, digest: str, done: dict, adopt: bool, results: Path
) -> None:
    """Refuse a folder that holds another sweep's rows (see :func:`run_sweep`)."""
    manifest = out / MANIFEST
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text(encoding="utf-8"))
            old_digest, old_def = str(old["digest"]), dict(old["definition"])
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ValueError(
                f"output folder {str(out)!r}: {MANIFEST} is not a sweep manifest ({type(e).__name__}: {e}); "
                "give another folder, or remove the folder's results.csv and sweep.json to start this sweep there"
            ) from None
        if old_digest != digest:
            raise ValueError(
                f"output folder {str(out)!r} belongs to another sweep: it holds "
                f"{_label(old.get('sweep'), old.get('source'))}, digest {old_digest[:12]}; this is "
                f"{_label(spec.name, spec.source)}, digest {digest[:12]}; they differ in "
                f"{_differences(old_def, definition)}; give another folder, or remove the folder's results.csv "
                "and sweep.json to start this sweep there"
            )
        if results.exists() and results.stat().st_size > 0:
            # the manifest says whose folder it is, not that results.csv is still its rows
            _check_rows(
                spec,
                out,
                done,
                results,
                f"its results.csv is not the rows of {_label(spec.name, spec.source)} its {MANIFEST} names",
                "; give another folder, or remove the folder's results.csv and sweep.json to start this sweep there",
            )
        return
    # A results.csv that no manifest names is not ours to overwrite, whatever it holds.
    if not (results.exists() and results.stat().st_size > 0):
        return
    if not adopt:
        what = f"{len(done)} rows of a sweep" if done else "a results.csv that is no sweep's rows"
        raise ValueError(
            f"output folder {str(out)!r} holds {what} but no {MANIFEST} (written by an "
            "earlier scara-mj, or a copied results.csv): which sweep they belong to is unknown; give another "
            "folder, or adopt them as this sweep's rows (scara-mj sweep --adopt, run_sweep(adopt=True): each "
            "row's sample is checked against this sweep's)"
        )
    _check_rows(spec, out, done, results, f"cannot adopt its rows as {_label(spec.name, spec.source)}")


def _check_rows(spec: SweepSpec, out: Path, done: dict, results: Path, why: str, advice: str = "") -> None:
    """Refuse rows in ``results`` that are not samples of ``spec`` (its columns, and each
    row's index, seed and swept values), naming the first that differs between ``why`` and
    ``advice``."""
    with open(results, newline="") as f:
        header = next(csv.reader(f), [])
    cols = _columns(spec)
    if set(header) != set(cols):
        raise ValueError(
            f"output folder {str(out)!r}: {why}: its columns differ "
            f"(extra {sorted(set(header) - set(cols))}, missing {sorted(set(cols) - set(header))}){advice}"
        )
    specs = {s["index"]: s for s in sample_specs(spec)}
    for i, row in sorted(done.items()):
        if i not in specs:
            raise ValueError(
                f"output folder {str(out)!r}: {why}: "
                f"it has a row of sample {i}, this sweep has {len(specs)} samples (0 to {len(specs) - 1}){advice}"
            )
        for k in ("seed", *sorted(spec.parameters)):
            if row.get(k) != _fmt(specs[i][k]):
                raise ValueError(
                    f"output folder {str(out)!r}: {why}: "
                    f"sample {i} has {k} = {row.get(k)!r} there, {_fmt(specs[i][k])!r} in this sweep{advice}"
                )


def _claim_folder(spec: SweepSpec, out: Path, done: dict, adopt: bool, results: Path) -> str:
    """Check that ``out`` may hold the sweep's rows (:func:`_check_folder`), then write its
    manifest; returns the sweep's digest."""
    definition = sweep_definition(spec)
    digest = _digest_of(definition)
    _check_folder(spec, out, definition, digest, done, adopt, results)
    manifest = {"sweep": spec.name, "source": spec.source, "scenario": spec.scenario, "digest": digest}
    atomic_write_json(out / MANIFEST, {**manifest, "definition": definition, "scara_mj": __version__})
    return digest


#: Samples a worker runs as one batch (:func:`run_samples`) unless told otherwise.
DEFAULT_BATCH = 8


def _batches(todo: list[dict], size: int) -> list[list[dict]]:
    return [todo[i : i + size] for i in range(0, len(todo), size)]


_WORKER_TIMERS: list = []


def _worker_start(timers_off_: bool) -> None:
    """A pool worker's start: MuJoCo's step timers off for its life when the parent had them
    off (the worker process is the sweep's own)."""
    if timers_off_ and not _WORKER_TIMERS:
        block = timers_off()
        block.__enter__()
        _WORKER_TIMERS.append(block)


def _run_on_pool(spec: SweepSpec, todo: list[dict], record, workers: int | None, batch: int, threads: int) -> str:
    """Run the samples ``todo`` on a local process pool, in batches of ``batch`` samples on
    ``threads`` threads each, ``record`` each row as its batch ends."""
    import multiprocessing

    n = workers or os.cpu_count() or 1
    # Workers that start numba's thread pool must not be forked from a process that has one
    # (OpenMP does not survive a fork): they are started clean then (forkserver).
    ctx = multiprocessing.get_context("fork" if threads == 1 else "forkserver")
    # a worker runs with MuJoCo's step timers as this process has them (a forked one inherits
    # them; one from the forkserver imports mujoco anew, timers on): see sim.mujoco_timer
    off = timers_state() == "off"
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_worker_start, initargs=(off,)) as ex:
        futs = [
            ex.submit(run_samples, spec.scenario, b, spec.duration, spec.success_error, threads)
            for b in _batches(todo, batch)
        ]
        for fut in as_completed(futs):
            for row in fut.result():
                record(row)
    return f"process pool ({n} workers, batches of {batch} samples on {threads} thread(s))"


def _run_on_dask(
    spec: SweepSpec, todo: list[dict], record, scheduler: str | None, workers: int | None, batch: int, threads: int
) -> str:
    """Run the samples ``todo`` on a Dask scheduler (or a LocalCluster started for the run)."""
    try:
        from dask.distributed import Client, LocalCluster
        from dask.distributed import as_completed as dask_completed
    except ImportError:
        raise ValueError("Dask is not installed: pip install 'scara-mj[sweep]'") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
        name = f"dask scheduler {scheduler}"
    else:
        n = workers or os.cpu_count() or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
        name = f"dask LocalCluster ({n} workers)"
    try:
        groups = _batches(todo, batch)
        n_todo = len(groups)
        futs = client.map(
            run_samples,
            [spec.scenario] * n_todo,
            groups,
            [spec.duration] * n_todo,
            [spec.success_error] * n_todo,
            [threads] * n_todo,
            pure=False,
        )
        for fut in dask_completed(futs):
            for row in fut.result():
                record(row)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return name


def run_sweep(
    spec: SweepSpec,
    out,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    local_cluster: bool = False,
    progress: bool = True,
    batch: int = DEFAULT_BATCH,
    threads: int = 1,
    adopt: bool = False,
) -> dict:
    """Run (or resume) the sweep; returns a summary and writes ``out/results.csv``,
    ``out/table.csv`` (all samples, by index), ``out/summary.json`` and ``out/sweep.json``
    (:data:`MANIFEST`: the sweep's name, file, :func:`sweep_definition` and digest).

    A folder belongs to one sweep: a folder whose ``sweep.json`` has another digest is
    refused (ValueError naming both sweeps and what differs), never resumed; one whose
    ``sweep.json`` matches resumes only if every row of its ``results.csv`` is one of this
    sweep's samples (columns, index, seed and swept values; else ValueError naming the first
    row that differs). A folder with a non-empty ``results.csv`` but no ``sweep.json``
    (written by a version before it, or any other file: never overwritten) is refused unless ``adopt``:
    then each of its rows must be a sample of this sweep (index, seed and swept values), and
    the sweep resumes from them (the scenario, duration and success threshold they ran with
    cannot be checked: adopting says they are this sweep's).

    ``workers``: local process pool size (default: all cores). ``scheduler``: the address of
    a Dask scheduler; ``local_cluster=True`` starts a ``dask.distributed.LocalCluster`` with
    ``workers`` processes for the run. Each worker runs ``batch`` samples at a time as one
    :func:`~scara_mj.sim.batch.run_batch` on ``threads`` threads (rows identical to
    samples run one by one: each log is the one it has alone). With ``threads`` > 1 the
    pool's workers start clean (``forkserver``: numba's OpenMP thread pool does not survive
    a fork), so a script that calls this needs the ``if __name__ == "__main__":`` guard.
    """
    for name, v, hi in (("batch", batch, 4096), ("threads", threads, 1024)):
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
            raise ValueError(f"{name} = {v!r}: an integer in [1, {hi}]")
    out = check_out_dir(out)
    specs = sample_specs(spec)
    results_path = output_target(out / "results.csv")  # appended to: a fifo would block, a link is written through
    done = _read_done(results_path)
    digest = _claim_folder(spec, out, done, adopt, results_path)
    todo = [s for s in specs if s["index"] not in done]
    cols = _columns(spec)
    new_file = not results_path.exists() or not done
    mode = "w" if new_file else "a"
    if not new_file:
        # Drop a torn last line: rewrite the good rows first.
        _write_rows(results_path, cols, done)
    f = open(results_path, mode, newline="")
    writer = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
    if new_file:
        writer.writeheader()
        f.flush()
    bar = None
    if progress:
        bar = progress_bar(
            len(specs), initial=len(specs) - len(todo), unit="sample", desc=f"sweep {spec.name}", leave=True
        )
    t0 = time.perf_counter()
    executor_name = ""
    try:

        def record(row):
            writer.writerow({k: _fmt(v) for k, v in row.items()})
            f.flush()
            os.fsync(f.fileno())
            if bar is not None:
                bar.update(1)

        if scheduler or local_cluster:
            executor_name = _run_on_dask(spec, todo, record, scheduler, workers, batch, threads)
        else:
            executor_name = _run_on_pool(spec, todo, record, workers, batch, threads)
    finally:
        f.close()
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    indices = {s["index"] for s in specs}
    rows = {i: r for i, r in _read_done(results_path).items() if i in indices}
    _write_rows(out / "table.csv", cols, rows)
    ok = [r for r in rows.values() if r["status"] == "ok"]
    summary = {
        "name": spec.name,
        "digest": digest,
        "samples": len(specs),
        "ran_now": len(todo),
        "resumed": len(specs) - len(todo),
        "ok": len(ok),
        "failed": len(rows) - len(ok),
        "success_rate": (sum(r["success"] == "True" for r in ok) / len(ok)) if ok else 0.0,
        "executor": executor_name,
        "wall_s": wall,
    }
    atomic_write_bytes(out / "summary.json", to_json(summary).encode())
    return summary


def read_table(path) -> list[dict]:
    """The rows of a sweep's CSV table, as dicts of strings."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_sweep_figures(spec: SweepSpec, out) -> list[Path]:
    """The sweep's figures from ``out/table.csv``: one per swept numeric parameter (grouped by
    the swept categories: controller, integral) and the success rate."""
    out = Path(out)
    rows = read_table(out / "table.csv")
    cats = tuple(k for k in ("controller", "integral") if k in spec.parameters)
    paths = []
    for p in spec.parameters:
        if SAMPLE_PARAMETERS[p] in ("float", "int") and (
            spec.mode == "random" or len(spec.parameters[p].get("values", [])) > 1
        ):
            paths += plots.fig_sweep_metrics(rows, out / f"sweep_{p}", x=p, group_by=cats or ("status",))
    paths += plots.fig_sweep_success(
        rows,
        out / "sweep_success",
        group_by=cats or ("status",),
        title=f"{spec.name}: success = max error < {spec.success_error:g}",
    )
    return paths
