"""``scara-mj demo``: the main job. Multi-object pick-and-place under SDRE in MuJoCo, then a
video, a GIF preview, the paper-style figures, metrics and the log under ``renders/``."""

from __future__ import annotations

import resource
import time
from pathlib import Path

from ..atomic import atomic_write_json, check_output_folder
from ..control.trajectory_types import PAPER_FIXED_POINT_TOL
from ..outputs import plots
from ..outputs.render import VideoOptions, check_video_options, describe_written, render_log
from ..scenarios import resolve_scenario, scenario_path, shipped_scenarios
from ..sim.errors import SimulationError
from ..sim.scenario import (
    COMPARED_CONTROLLERS,
    check_scenario,
    compare_controllers,
    load_scenario,
    output_folder,
    paper_scenarios,
    run,
    save_partial,
    scenario_metrics,
    scenario_verdict,
)

__all__ = ["parse_size", "run_demo"]


def parse_size(text: str, name: str = "size") -> tuple[int, int]:
    """``WIDTHxHEIGHT`` as two integers (px); ValueError naming the text (and ``name``, what
    the message calls it, e.g. ``"--size"``) otherwise."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"{name} = {text!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    return w, h


def _summary(objs, m, wall_sim, rtf, render_info, meta=None):
    lines = [""]
    if objs:
        lines.append(f"{'object':<10}{'placement error [mm]':>22}{'grasped':>9}{'dropped':>9}{'within 5 mm':>13}")
        for o in objs:
            lines.append(
                f"{o['object']:<10}{1e3 * o['placement_error_m']:22.4f}{str(o['grasped']):>9}"
                f"{str(o['dropped']):>9}{str(o['placed']):>13}"
            )
        lines.append("")
    lines.append(f"{'joint':<10}{'RMS error':>12}{'max error':>12}{'peak force':>12}")
    for j, name in enumerate(("theta1", "theta2", "d3")):
        lines.append(
            f"{name:<10}{m['rms_error_rad_rad_m'][j]:12.3e}{m['max_error_rad_rad_m'][j]:12.3e}"
            f"{m['peak_force_Nm_Nm_N'][j]:12.4f}"
        )
    meta = meta or {}
    loop = f"{meta['engine']} loop" if "engine" in meta else "loop"
    if meta.get("compile_time", 0.0) > 0.5:
        loop += f", plus {meta['compile_time']:.1f} s compiling it once"
    lines.append(
        f"simulated {m['duration_s']:.2f} s in {wall_sim:.2f} s wall (real-time factor {rtf:.2f}, {loop}); "
        f"torque saturated in {100 * m['saturated_fraction']:.2f} % of steps"
    )
    if render_info:
        lines += describe_written(render_info)
        lines.append(
            f"rendered in {render_info['wall_time']:.1f} s ({render_info['profile']} profile, "
            f"GL renderer {render_info['gl_renderer']})"
        )
    return "\n".join(lines)


def run_demo(
    *,
    out="renders",
    scenario=None,
    controller=None,
    video=True,
    size="640x480",
    fps=30.0,
    seed=0,
    figures=True,
    progress=True,
    camera="overview",
    profile="auto",
) -> dict:
    """Run a scenario (default: the three-box pick-and-place) and write its video, GIF,
    figures, metrics and log under ``out``. Any scenario works; the paper's experiments
    and their figures come with ``figures``. ``metrics["passed"]``: every object placed
    (pick-and-place), else the paper's verdict where one applies."""
    t_start = time.perf_counter()
    w, h = parse_size(size)
    opts = VideoOptions(width=w, height=h, fps=float(fps), camera=camera, profile=profile)
    check_video_options(opts)
    # Every check (the scenario, reach, overlaps) before the output folder is made.
    sc = load_scenario(resolve_scenario(scenario or "pick_and_place"))
    if controller:
        sc = sc.with_controller(controller)
    sc = sc.with_sim(seed=int(seed))
    world = check_scenario(sc)
    check_output_folder(out, _written_names(sc.name), inputs=[sc.source, *map(scenario_path, shipped_scenarios())])
    with output_folder(out) as out:
        return _demo(sc, world, out, opts, video, figures, progress, seed, t_start)


def _written_names(name: str) -> list[str]:
    """The files the demo of scenario ``name`` writes in its folder (each checked before the run)."""
    figures = ["fig4_workspace", f"fig_{name}_tracking", "fig5_fixed_point", "fig6_path_tracking"]
    figures.append("fig_controller_comparison")
    return ["log.npz", "log.csv", "metrics.json", f"{name}.mp4", "preview.gif"] + [
        f"{f}.{ext}" for f in figures for ext in ("png", "svg")
    ]


def _paper_figures(out: Path) -> tuple[list, dict]:
    """The paper's experiments under the compared controllers: Figs. 5 and 6, the
    comparison figure, and their verdicts."""
    logs: dict = {}
    worlds: dict = {}
    paper_scs = paper_scenarios()
    print(f"paper experiments: fixed point and pi/6 path under {', '.join(COMPARED_CONTROLLERS)}")
    rows = compare_controllers(paper_scs, COMPARED_CONTROLLERS, logs=logs, worlds=worlds)
    figs = plots.fig5_fixed_point(logs[("paper_fixed_point", "sdre")], out / "fig5_fixed_point")
    figs += plots.fig6_path_tracking(logs[("paper_path", "sdre")], out / "fig6_path_tracking")
    figs += plots.fig_controller_comparison(rows, out / "fig_controller_comparison")
    fp = next(r for r in rows if r["scenario"] == "paper_fixed_point" and r["controller"] == "sdre")
    pp = next(r for r in rows if r["scenario"] == "paper_path" and r["controller"] == "sdre")
    fp_verdict = scenario_verdict(paper_scs[0], fp, world=worlds["paper_fixed_point"])
    pp_verdict = scenario_verdict(paper_scs[1], pp, world=worlds["paper_path"])
    assert fp_verdict is not None and pp_verdict is not None  # hold and quintic have verdicts
    paper = {
        "fixed_point_final_error": max(fp["final_error_rad_rad_m"]),
        "fixed_point_settled": max(fp["final_error_rad_rad_m"]) <= PAPER_FIXED_POINT_TOL,
        "fixed_point_torque_limit_hit": fp["saturated_fraction"] > 0,
        "fixed_point_verdict": fp_verdict,
        "path_max_error_rad": max(pp["max_error_rad_rad_m"][:2]),
        "path_within_tol": pp_verdict["passed"],
        "path_verdict": pp_verdict,
        "comparison": [
            {
                k: r[k]
                for k in (
                    "scenario",
                    "controller",
                    "max_error_rad_rad_m",
                    "final_error_rad_rad_m",
                    "settling_time_s",
                    "peak_force_Nm_Nm_N",
                    "saturated_fraction",
                )
            }
            for r in rows
        ],
    }
    return figs, paper


def _demo(sc, world, out, opts, video, figures, progress, seed, t_start) -> dict:
    print(
        f"scara-mj demo: {sc.name}: {world.describe()}, controller {sc.controller}, physics {sc.sim.physics}, "
        f"{sc.sim.integrator} at {sc.sim.physics_rate:g} Hz, control at {sc.sim.control_rate:g} Hz"
    )
    try:
        log = run(sc, progress=progress, world=world)
    except SimulationError as e:
        # Keep what the run had (Ctrl-C or a failing controller), as simulate does: log.npz,
        # log.csv and metrics.json with "failed"; the caller says where (e.saved_to).
        save_partial(e, sc, out)
        raise
    wall_sim = log.meta["wall_time"]
    m = scenario_metrics(sc, log, world=world)
    objs = log.meta.get("objects", [])
    log.save_npz(out / "log.npz")
    log.save_csv(out / "log.csv")
    render_info = None
    if video:
        t0 = time.perf_counter()
        render_info = render_log(log, out / f"{sc.name}.mp4", gif=out / "preview.gif", options=opts, progress=progress)
        render_info["wall_time"] = time.perf_counter() - t0
    figs: list = []
    paper: dict = {}
    if figures:
        kind = sc.name
        figs += plots.fig4_workspace(
            log,
            sc.params,
            out / "fig4_workspace",
            objects=objs or None,
            title=f"{kind} tool path ({sc.controller.upper()}, {sc.sim.physics})",
        )
        figs += plots.fig6_path_tracking(
            log,
            out / f"fig_{sc.name}_tracking",
            title=f"{kind} tracking under {sc.controller.upper()} ({sc.sim.physics})",
        )
        more, paper = _paper_figures(out)
        figs += more
    passed = m.get("verdict", {}).get("passed", True)  # the world's own acceptance check
    peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    metrics = {
        "scenario": sc.name,
        "controller": sc.controller,
        "objects": objs,
        "passed": bool(passed),
        "all_placed_within_5mm": all(o["placed"] for o in objs) if objs else None,
        "tracking": m,
        "wall_time_sim_s": wall_sim,
        "real_time_factor": log.meta["real_time_factor"],
        "render": render_info,
        "paper": paper,
        "figures": [str(p) for p in figs],
        "peak_memory_MB": peak_rss_mb,
        "total_wall_time_s": time.perf_counter() - t_start,
        "seed": int(seed),
    }
    atomic_write_json(out / "metrics.json", metrics)
    print(_summary(objs, m, wall_sim, log.meta["real_time_factor"], render_info, log.meta))
    if paper:
        print(
            f"paper fixed point (SDRE): final error {paper['fixed_point_final_error']:.2e}, torque limit hit: "
            f"{paper['fixed_point_torque_limit_hit']}; pi/6 path max error {paper['path_max_error_rad']:.2e} rad"
        )
    print(f"wrote {out}/: " + ", ".join(sorted({p.name for p in out.iterdir() if not p.name.startswith(".")})))
    print(f"total wall time {metrics['total_wall_time_s']:.1f} s")
    return metrics
