"""Running scenarios: the runner chooses the world (pick-and-place or the bare arm), builds
plant, controller and reference, runs the simulation core and writes the outputs
atomically. The one place that wires a scenario to :class:`~scara_mj.sim.core.Simulation`.

It also holds the paper's verdicts on its two experiments (:func:`paper_verdict`), so the
command line and the Python API judge a run the same way.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Sequence

import numpy as np

from ..atomic import atomic_write_json, remove_temporaries_of
from ..control.time_optimal import ACTIVE_TOL, LIMIT_NAMES
from ..model.drives import Drives, with_drives
from ..model.params import ScaraParams
from .core import Simulation
from .errors import SimulationError
from .log import SimLog, compute_metrics
from .pickplace import GraspManager, PickPlaceWorld, object_results, world_from_scenario, world_meta
from .plants import make_plant
from ..control.controllers.registry import BUILTIN_NAMES
from ..scenarios import PAPER_SCENARIOS, scenario_path
from .scenario import Scenario, ScenarioError, load_scenario, scenario_controller, scenario_trajectory

__all__ = ["NO_CONTROLLER", "check_duration", "output_folder", "save_partial", "scenario_metrics", "PAPER_SCENARIOS", "COMPARED_CONTROLLERS", "paper_scenarios", "build_simulation", "run", "write_run", "run_scenario", "compare_controllers", "check_out_dir",
           "check_scenario", "paper_verdict", "record_limit_activity", "plan_limit_metrics", "PAPER_FIXED_POINT_TOL", "PAPER_PATH_TOL", "PLACEMENT_TOL"]

PAPER_FIXED_POINT_TOL = 1e-3   # rad and m: the fixed point must settle within this
PAPER_PATH_TOL = 1e-3          # rad: max tracking error of the pi/6 path
PLACEMENT_TOL = 0.005          # m: an object counts as placed within this of its target
#: The built-in controllers the paper's experiments are compared under (``scara-mj
#: compare``, the demo).
COMPARED_CONTROLLERS = BUILTIN_NAMES


def paper_scenarios() -> list[Scenario]:
    """The paper's experiments as loaded scenarios (:data:`PAPER_SCENARIOS`)."""
    return [load_scenario(scenario_path(name)) for name in PAPER_SCENARIOS]


LOCK_NAME = ".scara_mj.lock"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def output_folder(out: str | Path):
    """``out`` created if needed, checked writable and locked for this run: a second run
    writing to the same folder at the same time is refused (a lock left by a run that
    died is taken over). On leaving, the lock is released, and a folder this run created
    and left empty (it failed before writing anything) is removed."""
    out = Path(out)
    created = not out.exists()
    check_out_dir(out)
    lock = out / LOCK_NAME
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            break
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid() and _pid_alive(pid):
                raise ValueError(f"output folder {str(out)!r} is in use by another scara-mj run (pid {pid}); "
                                 "wait for it to finish or choose another --out") from None
            # stale: its run is gone; so are the files it was writing (a video killed half way)
            if pid and pid != os.getpid():
                remove_temporaries_of(out, pid)
            lock.unlink(missing_ok=True)
    else:  # pragma: no cover - a race lost twice
        raise ValueError(f"output folder {str(out)!r}: could not take its lock {LOCK_NAME}")
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    try:
        yield out
    finally:
        lock.unlink(missing_ok=True)
        if created and out.exists() and not any(out.iterdir()):
            out.rmdir()


def save_partial(e: SimulationError, sc: Scenario, out: Path, stem: str = "log") -> Path | None:
    """Write what a failed run had (``<stem>.npz``, ``.csv``, ``metrics.json`` with
    ``failed``) and record where on the error (``e.saved_to``); None if it had no step."""
    e.saved_to = None
    if e.log is None or not len(e.log):
        return None
    m = compute_metrics(e.log, sc.params)
    m["failed"] = str(e)
    write_run(e.log, m, out, stem=stem)
    e.saved_to = out / f"{stem}.npz"
    return e.saved_to


def check_out_dir(out: str | Path) -> Path:
    """Create ``out`` if needed and check it is writable, before any simulation runs."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output folder {str(out)!r} is not writable: it is a file, not a folder (give a folder; "
                         f"it is made if missing)")
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"output folder {str(out)!r} is not writable: {str(parent)!r} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".scara_mj_write_test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"output folder {str(out)!r} is not writable: {e.strerror or e}") from None
    return out


def check_scenario(sc: Scenario, plant: str | None = None) -> None:
    """Everything that can be refused before a run (the plan, the plant choice), as a
    :class:`~scara_mj.sim.scenario.ScenarioError` naming the scenario."""
    try:
        if sc.is_pick_and_place:
            if (plant or sc.sim.plant) == "analytic":
                raise ValueError("plant 'analytic': pick-and-place needs the MuJoCo plant (contacts, grasp)")
            check_duration(sc, world_from_scenario(sc).plan())
        else:
            check_duration(sc, scenario_trajectory(sc)[0])
    except ScenarioError:
        raise
    except ValueError as e:
        msg = " ".join(str(e).split())
        raise ScenarioError(msg if msg.startswith(sc.source) else f"{sc.source}: {msg}") from None


#: ``build_simulation(controller=NO_CONTROLLER)``: no controller at all (None means the scenario's).
NO_CONTROLLER = object()


def check_duration(sc: Scenario, plan) -> None:
    """Refuse a ``[sim] duration`` shorter than the scenario's plan: the run would stop
    mid-move and its final error be measured against a reference that is still moving."""
    d, end = sc.sim.duration, float(plan.duration)
    if d is not None and d < end - 1e-9:
        raise ValueError(f"[sim] duration = {d:g} s is shorter than the {sc.trajectory['type']} plan ({end:.4g} s): "
                         f"the run would stop mid-move; give at least {end:.4g} s, or leave duration out "
                         f"(the plan's end + 0.5 s)")


def build_simulation(sc: Scenario, *, controller=None, plant: str | None = None,
                     plant_params: ScaraParams | None = None, drives: Drives | None = None,
                     world: PickPlaceWorld | None = None, **overrides) -> tuple[Simulation, object]:
    """The :class:`Simulation` of scenario ``sc`` and its world (a
    :class:`~scara_mj.sim.pickplace.PickPlaceWorld`, or None for the bare arm).

    ``controller``: an object instead of the scenario's, or :data:`NO_CONTROLLER` for none
    (every step's force then comes from ``Simulation.step(force=...)``); ``plant``: "mujoco" or "analytic"
    instead of ``[sim] plant``; ``plant_params``: the plant's parameters when they differ
    from the scenario's (an unknown payload, extra friction); ``drives``: DC motors on the
    MuJoCo arm (the controller then outputs voltages); ``world``: a pick-and-place world
    instead of the scenario's (other physics rate, integrator, sleeping). ``overrides``: any keyword of
    :class:`Simulation` (duration, noise_std, delay_steps, seed, controller_model, ...).
    """
    s = sc.sim
    params = plant_params or sc.params
    if drives is not None:
        params = with_drives(params, drives)
    if controller is NO_CONTROLLER:
        ctrl = None
    else:
        ctrl = controller if controller is not None else scenario_controller(sc)
    kw = dict(duration=s.duration, control_rate=s.control_rate, physics_rate=s.physics_rate,
              integrator=s.integrator, noise_std=s.noise_std, velocity_noise_std=s.velocity_noise_std,
              delay_steps=s.delay_steps, seed=s.seed, engine=s.engine, meta={"scenario": sc.name})
    if sc.is_pick_and_place:
        if plant == "analytic":
            raise ValueError("plant 'analytic': pick-and-place needs the MuJoCo plant (contacts, grasp)")
        world = replace(world or world_from_scenario(sc), params=params)
        plan = world.plan()
        check_duration(sc, plan)
        pl = make_plant("mujoco", params, physics_rate=world.physics_rate, integrator=world.integrator,
                        model=world.build_model(), drives=drives)
        kw.update(physics_rate=world.physics_rate, integrator=world.integrator, duration=s.duration or plan.duration, q0=world.q0, hooks=[GraspManager(world, plan, pl)],
                  keep_qpos=True, meta={"scenario": sc.name, **world_meta(world, plan)})
        traj = plan
    else:
        if world is not None:
            raise ValueError(f"{sc.source}: world: only a pick_and_place scenario has one")
        traj, q0 = scenario_trajectory(sc)
        check_duration(sc, traj)
        pl = make_plant(plant or s.plant, params, physics_rate=s.physics_rate, integrator=s.integrator,
                        drives=drives)
        kw["q0"] = q0
    kw.update(overrides)
    return Simulation(params, ctrl, traj, plant=pl, **kw), world


def run(sc: Scenario, *, progress: bool = False, **options) -> SimLog:
    """Simulate scenario ``sc`` (options as :func:`build_simulation`) and return the log. A
    pick-and-place log's ``meta["objects"]`` holds the per-object results; with drives, the
    log's ``motor_plant`` (in memory only) holds the motor history."""
    sim, world = build_simulation(sc, **options)
    try:
        log = sim.run(progress=progress)
    except SimulationError as e:
        if world is not None and e.log is not None:
            e.log.meta["objects"] = object_results(world, sim.plant, e.log.events, tol=PLACEMENT_TOL)
        raise
    if world is not None:
        log.meta["objects"] = object_results(world, sim.plant, log.events, tol=PLACEMENT_TOL)
    record_limit_activity(log, sim.trajectory)
    if options.get("drives") is not None:
        log.motor_plant = sim.plant
    return log


def record_limit_activity(log: SimLog, trajectory) -> None:
    """For a plan with limit-timed segments (time-optimal or limit-scaled quintic): which
    planned limit is nearest to active at each logged step, as diagnostics ``active_limit``
    (0: none, k: ``LIMIT_NAMES[k - 1]``) and ``limit_ratio`` (the plan's own ratio to it), and
    ``meta["limit_names"]``."""
    act = trajectory.limit_activity(log.t) if hasattr(trajectory, "limit_activity") else None
    if act is None:
        return
    log.diagnostics["active_limit"], log.diagnostics["limit_ratio"] = act
    log.meta["limit_names"] = list(LIMIT_NAMES)


def write_run(log: SimLog, metrics: dict, out: Path, stem: str = "log") -> dict[str, Path]:
    """Write ``<stem>.npz``, ``<stem>.csv`` and ``metrics.json`` atomically."""
    paths = {"npz": log.save_npz(out / f"{stem}.npz"), "csv": log.save_csv(out / f"{stem}.csv")}
    paths["metrics"] = atomic_write_json(out / "metrics.json", metrics)
    return paths


def paper_verdict(sc: Scenario, metrics: dict) -> dict | None:
    """The paper's rule for this kind of experiment, applied to a run's metrics, or None.

    A fixed point (``hold``) passes when it settles within ``PAPER_FIXED_POINT_TOL`` with no
    force limit hit; a path (``quintic``) when the max hinge tracking error stays below
    ``PAPER_PATH_TOL``. Returns {"passed", "text"}."""
    kind = sc.trajectory["type"]
    m = metrics
    if kind == "hold":
        fe = max(m["final_error_rad_rad_m"])
        settled, clean = fe <= PAPER_FIXED_POINT_TOL, m["saturated_fraction"] == 0.0
        ok = settled and clean
        return {"passed": ok, "text": f"fixed point: final error {fe:.3e} (<= {PAPER_FIXED_POINT_TOL:g}: "
                f"{'yes' if settled else 'no'}), torque limit hit: {'no' if clean else 'yes'} -> "
                f"{'PASS' if ok else 'FAIL'}"}
    if kind == "quintic":
        mx = max(m["max_error_rad_rad_m"][:2])
        ok = mx < PAPER_PATH_TOL
        return {"passed": ok, "text": f"path: max hinge tracking error {mx:.3e} rad (< {PAPER_PATH_TOL:g}: "
                f"{'PASS' if ok else 'FAIL'})"}
    return None


def run_scenario(sc: Scenario, out: Path | None = None, *, plant: str | None = None,
                 progress: bool = False) -> tuple[SimLog, dict]:
    """Run and (if ``out``) write; a failed run still writes the partial log, then raises.
    The metrics carry the scenario's name, its objects (pick-and-place) and the paper's
    verdict where one applies (``metrics["verdict"]``)."""
    if out is None:
        log = run(sc, plant=plant, progress=progress)
        return log, scenario_metrics(sc, log)
    with output_folder(out) as out:
        try:
            log = run(sc, plant=plant, progress=progress)
        except SimulationError as e:
            save_partial(e, sc, out)
            raise
        metrics = scenario_metrics(sc, log)
        write_run(log, metrics, out)
    return log, metrics


def scenario_metrics(sc: Scenario, log: SimLog) -> dict:
    """:func:`compute_metrics` plus the scenario's name, its objects (pick-and-place) and
    the paper's verdict where one applies."""
    metrics = compute_metrics(log, sc.params)
    metrics["scenario"] = sc.name
    if "objects" in log.meta:
        metrics["objects"] = log.meta["objects"]
    if "active_limit" in log.diagnostics:
        metrics["plan_limits"] = plan_limit_metrics(log)
    verdict = paper_verdict(sc, metrics)
    if verdict is not None:
        metrics["verdict"] = verdict
    return metrics


def plan_limit_metrics(log: SimLog) -> dict:
    """How the limit-timed plan used its limits: the share of the moving time (the steps
    inside a limit-timed segment) with a planned limit active (within ``ACTIVE_TOL``), the
    share per limit, and the plan's peak ratio to its planned limits."""
    code, ratio = log.diagnostics["active_limit"], log.diagnostics["limit_ratio"]
    moving = code > 0
    n = max(int(moving.sum()), 1)
    active = moving & (ratio >= 1.0 - ACTIVE_TOL)
    share = {name: float(np.sum(active & (code == k + 1)) / n) for k, name in enumerate(LIMIT_NAMES)}
    return {"active_fraction": float(active.sum() / n), "active_share": {k: v for k, v in share.items() if v > 0},
            "peak_plan_ratio": float(ratio.max()) if len(ratio) else 0.0, "active_tol": ACTIVE_TOL}


def compare_controllers(scenarios: Sequence[Scenario], controllers: Sequence[str],
                        progress: bool = False, logs: dict | None = None) -> list[dict]:
    """Run every scenario under every controller (default settings) and collect metrics.
    If ``logs`` is a dict, the logs are stored in it under ``(scenario, controller)``."""
    rows = []
    for sc in scenarios:
        for name in controllers:
            s2 = sc if name == sc.controller else sc.with_controller(name)
            log = run(s2, progress=progress)
            m = compute_metrics(log, s2.params)
            rows.append({"scenario": sc.name, "controller": name, **m})
            if logs is not None:
                logs[(sc.name, name)] = log
    return rows
