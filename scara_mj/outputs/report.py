"""Text reports of runs: the tables the command line prints (from metrics, never from
physics)."""

from __future__ import annotations

import re
import statistics

__all__ = [
    "format_metrics",
    "format_comparison",
    "format_motor_table",
    "format_objects",
    "format_table",
    "describe_params",
    "format_bench",
    "format_identification",
]


def format_metrics(m: dict) -> str:
    """A run's metrics as the per-joint table the commands print."""
    # None (JSON null): not defined for that joint, e.g. the overshoot of a joint that does not make one move
    f3 = lambda xs: "  ".join(
        f"{x:10.3e}" if isinstance(x, (int, float)) else f"{'-' if x is None else x!s:>10}" for x in xs
    )
    rows = [
        f"{'':22}{'theta1':>10}  {'theta2':>10}  {'d3':>10}",
        f"{'RMS error':22}{f3(m['rms_error_rad_rad_m'])}",
        f"{'max error':22}{f3(m['max_error_rad_rad_m'])}",
        f"{'final error':22}{f3(m['final_error_rad_rad_m'])}",
        f"{'settling time [s]':22}{f3(m['settling_time_s'])}",
        f"{'overshoot [%]':22}{f3(m['overshoot_percent'])}",
        f"{'peak force':22}{f3(m['peak_force_Nm_Nm_N'])}",
        f"{'RMS force':22}{f3(m['rms_force_Nm_Nm_N'])}",
        f"energy used {m['energy_used_J']:.4g} J; saturated steps {100 * m['saturated_fraction']:.2f} %; "
        f"wall time {m.get('wall_time_s', float('nan')):.2f} s; real-time factor {m.get('real_time_factor', float('nan')):.2f}",
    ]
    return "\n".join(rows)


def format_comparison(rows: list[dict]) -> str:
    """The controller comparison (``scara-mj compare``) as a table."""
    head = (
        f"{'scenario':<20}{'controller':<17}{'max err th1':>12}{'max err th2':>12}{'max err d3':>12}"
        f"{'final err':>11}{'settle [s]':>11}{'peak |tau1|':>12}{'sat %':>7}{'RTF':>7}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        fe = max(r["final_error_rad_rad_m"])
        st = max(r["settling_time_s"])
        lines.append(
            f"{r['scenario']:<20}{r['controller']:<17}{r['max_error_rad_rad_m'][0]:12.3e}{r['max_error_rad_rad_m'][1]:12.3e}"
            f"{r['max_error_rad_rad_m'][2]:12.3e}{fe:11.2e}{st:11.3f}{r['peak_force_Nm_Nm_N'][0]:12.3f}"
            f"{100 * r['saturated_fraction']:7.2f}{r.get('real_time_factor', float('nan')):7.2f}"
        )
    return "\n".join(lines)


def format_motor_table(rows) -> str:
    """The motor study's rows as a table."""
    head = (
        f"{'task':<16}{'variant':<24}{'max err th1':>12}{'max err d3':>12}{'peak |V|':>22}{'peak |i| [A]':>22}"
        f"{'E_el [J]':>20}{'place err':>10}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        v = "/".join(f"{x:.2f}" for x in r["peak_voltage_V"]) if "peak_voltage_V" in r else "-"
        i = "/".join(f"{x:.2f}" for x in r["peak_current_A"]) if "peak_current_A" in r else "-"
        e = "/".join(f"{x:.2f}" for x in r["electrical_energy_J"]) if "electrical_energy_J" in r else "-"
        pe = f"{r['max_placement_error_mm']:.3f}" if "max_placement_error_mm" in r else "-"
        lines.append(
            f"{r['task']:<16}{r['variant']:<24}{r['max_error'][0]:12.2e}{r['max_error'][2]:12.2e}"
            f"{v:>22}{i:>22}{e:>20}{pe:>10}"
        )
    return "\n".join(lines)


def format_objects(objects) -> str:
    """One line per pick-and-place object: placement error, grasped, dropped, placed."""
    return "\n".join(
        f"object {o['object']}: placement error {1e3 * o['placement_error_m']:.4f} mm, "
        f"grasped {o['grasped']}, dropped {o['dropped']}, within 5 mm {o['placed']}"
        for o in objects
    )


def _first_sentence(text: str, width: int) -> str:
    """The description's first sentence, cut at ``width`` characters with an ellipsis."""
    # a sentence ends at ". " before a capital ("Fig. 5" goes on)
    first = re.split(r"\.\s+(?=[A-Z])", text.strip(), maxsplit=1)[0].rstrip(".")
    return first if len(first) <= width else first[: width - 3].rstrip() + "..."


def format_table(rows: list[tuple[str, ...]], indent: str = "  ", last_width: int | None = None) -> list[str]:
    """Rows as aligned columns: every column but the last as wide as its longest entry plus
    two spaces (a long name never runs into the next column); the last cut to ``last_width``."""
    if not rows:
        return []
    widths = [max(len(r[c]) for r in rows) + 2 for c in range(len(rows[0]) - 1)]
    out = []
    for r in rows:
        last = r[-1] if last_width is None else _first_sentence(r[-1], last_width)
        out.append(indent + "".join(f"{x:<{w}}" for x, w in zip(r[:-1], widths)) + last)
    return out


def describe_params(p) -> list[str]:
    """What sets a parameter set apart, in two lines: geometry and limits; masses, inertias
    and the passive forces (the presets differ in these, not in their lengths)."""
    g = " ".join(f"{x:g}" for x in p.gravity)
    line1 = (
        f"L1 {p.link1_length:g} m, L2 {p.link2_length:g} m, stroke {p.d3_range[1]:g} m, force limits "
        f"{', '.join(f'{x:g}' for x in p.force_limits)} (N m, N m, N), gravity ({g}) m/s^2"
    )
    line2 = (
        f"masses {p.link1_mass:g}, {p.link2_mass:g}, {p.quill_mass:g} kg; inertias I1 {p.link1_inertia:.3g}, "
        f"I2 {p.link2_inertia:.3g}, Izz3 {p.quill_inertia:.3g} kg m^2; COM {p.link1_com:g}, {p.link2_com:g} L; "
        f"springs {', '.join(f'{x:g}' for x in p.stiffness)}; damping {', '.join(f'{x:g}' for x in p.damping)}"
    )
    extra = []
    if any(p.armature):
        extra.append(f"armature {', '.join(f'{x:g}' for x in p.armature)}")
    if any(p.frictionloss):
        extra.append(f"Coulomb friction {', '.join(f'{x:g}' for x in p.frictionloss)}")
    if p.payload_mass:
        extra.append(f"payload {p.payload_mass:g} kg")
    return [line1, line2 + ("; " + "; ".join(extra) if extra else "")]


def _env_lines(ev: dict) -> list[str]:
    if "skipped" in ev or not ev:
        return [f"environments: {ev.get('skipped', 'not measured')}"]
    lines = ["environment step [us] (unwrapped / through gymnasium.make) against its physics floor:"]
    for k, v in ev.items():
        if isinstance(v, dict):
            lines.append(
                f"  {k:<24} {v['step_us']:6.1f} / {v['step_us_make']:6.1f}  floor {v['physics_floor_us']:6.1f}  "
                f"ratio {v['over_floor']:.2f} / {v['over_floor_make']:.2f}"
            )
        else:
            lines.append(f"  {k:<24} {v}")
    return lines


def _planning_lines(pl: dict | None) -> list[str]:
    if not pl:
        return ["planning: not measured"]
    return [
        f"time-optimal plan of a standard-cycle leg ({pl['grid_points']} grid points): {pl['plan_ms']:.0f} ms "
        f"({pl['solves']} TOPP-RA solves, {pl['ms_per_solve']:.0f} ms each, dense check included); one solve with "
        f"toppra's JointTorqueConstraint {pl['toppra_joint_torque_one_solve_ms']:.0f} ms "
        f"({pl['toppra_own_over_our_solve']:.2f}x ours); limit-scaled quintic bisection {pl['quintic_bisection_ms']:.0f} ms"
    ]


def _identification_lines(ident: dict | None) -> list[str]:
    if not ident:
        return ["identification: not measured"]
    return [
        f"identification of the {ident['log_s']:.0f} s excitation log (robot with Coulomb friction, 0.2 % force "
        f"noise): {ident['identify_wall_s']:.2f} s, {ident['identify_over_simulate']:.2f}x the time to simulate "
        f"that log ({'calibrated' if ident['calibrated'] else 'NOT calibrated'}); against mujoco.sysid: "
        f"{ident['sysid_comparison']}"
    ]


def _sweep_lines(sw: dict | None) -> list[str]:
    if not sw:
        return ["sweep: not measured"]
    return [
        f"sweep, {sw['samples']} samples of robustness_random ({sw['physics_steps_per_sample']} RK4 steps each): "
        f"physics floor {sw['floor_ms_per_sample']:.1f} ms a sample; one by one "
        f"{sw['one_by_one_over_floor']:.2f}x, batched on 1 thread {sw['batch_1_thread_over_floor']:.2f}x, on "
        f"{sw['threads']} threads {sw['batch_all_threads_over_floor_per_core']:.2f}x per core "
        f"(speed-up {sw['speedup_1_to_all_threads']:.2f}x; rows identical: {sw['rows_identical']})"
    ]


def _vector_lines(ve: dict | None) -> list[str]:
    if not ve or "skipped" in ve:
        return ["vector environment: not measured"]
    out = []
    for mode in ("torque", "residual"):
        r = ve[mode]
        out.append(
            f"vector ScaraReach, {ve['num_envs']} envs, {mode}: {r['vector_us_per_step']:.0f} us a step "
            f"({r['state_storage']}, {r['threads']} threads), {r['vector_over_sync_speedup']:.1f}x SyncVectorEnv "
            f"({r['sync_vector_env_us_per_step']:.0f} us), {r['vector_over_floor']:.2f}x mujoco.batch replaying "
            f"its forces ({r['batch_physics_floor_us_per_step']:.0f} us)"
        )
    return out


def _plugin_lines(pl: dict | None) -> list[str]:
    if not pl:
        return ["plug-in law: not measured"]
    return [
        f"plug-in PD (PluginLaw kernel) vs built-in PD, compiled engine, pi/6 path: "
        f"{pl['plugin_real_time_factor_median']:.1f}x vs {pl['builtin_pd_real_time_factor_median']:.1f}x real time "
        f"(built-in / plug-in {pl['builtin_over_plugin']:.2f}; max joint difference {pl['max_joint_difference']:.1e})"
    ]


def _lqr_text(v) -> str:
    return v if isinstance(v, str) else f"{v['median_us']:.1f} us"


def format_bench(r: dict) -> str:
    """The result of :func:`scara_mj.studies.bench.run_bench` as the table ``scara-mj bench``
    prints: the parts that ran, in their order, and a line for each part that failed."""
    v = r["versions"]
    lines = [
        f"machine: {v['cpu_count']} cores {v['machine']}; python {v['python']}, numpy {v['numpy']}, "
        f"scipy {v['scipy']}, mujoco {v['mujoco']}, numba {v['numba']}",
        "",
    ]
    if "sdre_gain" in r or "model_eval" in r:
        lines.append(f"{'what':<52}{'median':>12}{'p99':>12}")
    failed = r.get("failed_parts") or {}
    for part, part_lines in _BENCH_LINES.items():
        if part in r:
            lines += part_lines(r[part])
        elif part in failed:
            lines.append(f"{part}: FAILED: {failed[part]}")
    lines.append(f"bench wall time {r['bench_wall_s']:.1f} s")
    return "\n".join(lines)


def _gain_lines(g: dict) -> list[str]:
    return [
        f"{'SDRE gain, fast kernel (SDC+ctrb+Newton+checks) [us]':<52}{g['fast']['median_us']:12.1f}{g['fast']['p99_us']:12.1f}",
        f"{'SDRE gain, scipy solve_continuous_are [us]':<52}{g['scipy_solve_continuous_are']['median_us']:12.1f}"
        f"{g['scipy_solve_continuous_are']['p99_us']:12.1f}",
        f"{'SDRE gain, same kernel in one compiled sequence [us]':<52}"
        f"{g['fast_in_compiled_sequence']['mean_us_per_gain']:12.1f}{'(mean)':>12}",
        f"  ratio scipy / fast: {g['ratio_median']:.1f}x per Python call, {g['ratio_median_compiled_sequence']:.0f}x "
        f"in sequence; max residual {g['max_relative_residual_fast']:.1e}; "
        f"max gain error vs scipy {g['max_gain_rel_error_vs_scipy']:.1e}; fallbacks {g['fallbacks_to_scipy']}/{g['calls']}",
        f"  python-control lqr: {_lqr_text(g['python_control_lqr'])}",
    ]


def _model_lines(m: dict) -> list[str]:
    return [
        f"{'analytic M + bias [us]':<52}{m['analytic_M_plus_bias']['median_us']:12.1f}{m['analytic_M_plus_bias']['p99_us']:12.1f}",
        f"{'MuJoCo fwdPosition + fullM + rne from Python [us]':<52}{m['mujoco_fwdPosition_fullM_rne']['median_us']:12.1f}"
        f"{m['mujoco_fwdPosition_fullM_rne']['p99_us']:12.1f}",
        f"{'analytic M + bias, fused kernel (numba) [us]':<52}{m['analytic_fused_terms']['median_us']:12.1f}"
        f"{m['analytic_fused_terms']['p99_us']:12.1f}",
        f"  ratio MuJoCo / analytic: {m['ratio_mujoco_over_analytic']:.2f}x (per-function), "
        f"{m['ratio_mujoco_over_fused']:.2f}x (fused)",
    ]


def _loop_lines(lp: dict) -> list[str]:
    return [
        "closed loop, paper pick-and-place (3 boxes), SDRE control at 1 kHz, real-time factor (median):",
        *[
            f"  {lp[k]['physics']:<40} SDRE compiled {lp[k]['sdre_compiled']['real_time_factor_median']:6.1f}x  "
            f"PD compiled {lp[k]['pd_compiled']['real_time_factor_median']:6.1f}x  "
            f"SDRE Python loop {lp[k]['sdre_python_loop']['real_time_factor_median']:5.1f}x"
            + (
                f"  SDRE scipy {lp[k]['sdre_scipy_python_loop']['real_time_factor_median']:4.2f}x"
                if "sdre_scipy_python_loop" in lp[k]
                else ""
            )
            + f"  (PD/SDRE {lp[k]['pd_over_sdre_compiled']:.2f})"
            for k in ("shipped", "fast_physics")
        ],
        f"  {'':<40} SDRE + integral compiled "
        f"{lp['fast_physics']['sdre_integral_compiled']['real_time_factor_median']:.1f}x, Python loop "
        f"{lp['fast_physics']['sdre_integral_python_loop']['real_time_factor_median']:.1f}x",
        f"  fast vs shipped physics, max joint difference: "
        f"{', '.join(f'{x:.1e}' for x in lp['fast_vs_shipped_max_joint_difference'])} (rad, rad, m)",
    ]


def _render_lines(rd: dict) -> list[str]:
    return [
        f"video 640x480, whole path (render + overlay + caption + H.264 + GIF), {rd['gl_renderer']}: "
        f"fast {rd['fast']['whole_video_path_fps']:.1f} frames/s, quality {rd['quality']['whole_video_path_fps']:.1f}"
        f" (MuJoCo's Renderer alone, shipped scene: {rd['mujoco_renderer_alone_fps']:.1f}; fast/alone "
        f"{rd['fast']['over_renderer_alone']:.2f})"
    ]


def _memory_lines(mem: dict) -> list[str]:
    return [
        f"peak memory of `{mem['command']}`: {mem['peak_rss_MB']:.0f} MB (exit {mem['exit_code']}, {mem['wall_s']:.1f} s)"
    ]


def _cold_text(what: str, r: dict | None) -> str:
    if not r:
        return f"{what}: not measured"
    if "skipped" in r:
        return f"{what}: skipped ({r['skipped']})"
    warm = r["warm_s"]
    ratio = r["ratio_cold_over_warm"]
    text = (
        f"{what}: cold {r['cold_s']:.1f} s, warm {statistics.median(warm):.1f} s ({min(warm):.1f}-{max(warm):.1f}), "
        f"cold / warm {'n/a' if ratio is None else f'{ratio:.1f}'}"
    )
    if r.get("errors"):
        text += "; failed: " + ", ".join(f"{k}: {v}" for k, v in r["errors"].items())
    return text


def _cold_start_lines(cs: dict) -> list[str]:
    load = f"load {cs['loadavg_before'][0]:.1f} -> {cs['loadavg_after'][0]:.1f} on {cs['cpu_count']} cores"
    empty = "empty" if cs["numba_cache_dir_was_empty"] else "NOT empty"
    out = [f"first run, fresh processes, numba cache {empty} at the start ({load}):"]
    out += [
        "  " + _cold_text(what, cs.get(key))
        for key, what in (
            ("simulate", "scara-mj simulate paper_path"),
            ("python_api", "python API run(paper_path)"),
            ("demo", "scara-mj demo --no-figures"),
        )
    ]
    pl = cs.get("plugin") or {}
    what = "plug-in law (package kernels cached)"
    if "skipped" in pl or "error" in pl or not pl:
        out.append(f"  {what}: {pl.get('skipped') or pl.get('error') or 'not measured'}")
        return out
    d = pl["first_minus_warm_s"]
    line = f"  {what}: first {pl['first_s']:.1f} s, warm {pl['warm_s']:.1f} s, first - warm "
    line += "n/a" if d is None else f"{d:.1f} s"
    if pl.get("errors"):
        line += "; failed: " + ", ".join(f"{k}: {v}" for k, v in pl["errors"].items())
    return out + [line]


#: The lines of each part of the bench that ``scara-mj bench`` prints, in its order (the
#: step timers' part is in bench.json only).
_BENCH_LINES = {
    "sdre_gain": _gain_lines,
    "model_eval": _model_lines,
    "closed_loop": _loop_lines,
    "plugin_law": _plugin_lines,
    "render": _render_lines,
    "env": _env_lines,
    "planning": _planning_lines,
    "identification": _identification_lines,
    "sweep": _sweep_lines,
    "vector_env": _vector_lines,
    "memory": _memory_lines,
    "cold_start": _cold_start_lines,
}


def format_identification(r: dict) -> str:
    """The report as a table: each base parameter with its standard deviation."""
    lines = [f"{'parameter':10s} {'estimate':>13s} {'std':>10s} {'rel. std':>9s}"]
    for b in r["base_parameters"]:
        rel = f"{abs(b['std'] / b['estimate']):9.2%}" if b["estimate"] else f"{'-':>9s}"
        lines.append(f"{b['name']:10s} {b['estimate']:13.6g} {b['std']:10.3g} {rel}")
    lines.append(
        f"condition number {r['condition']:.3g}; {r['samples_per_joint']} rows per joint; residual RMS "
        f"{', '.join(f'{x:.3g}' for x in r['residual_rms_Nm_Nm_N'])} (N m, N m, N)"
    )
    if r["constrained"]:
        lines.append(f"consistent by a constrained fit, active: {', '.join(r['constrained'])}")
    else:
        lines.append("the plain fit is physically consistent")
    if r.get("uncertainty"):
        lines.append(r["uncertainty"])
    for finding in (r.get("diagnostics") or {}).get("findings", []):
        lines.append(f"  - {finding}")
    if "check" in r:
        rel = r["check"]["relative_rms_error"]
        line = f"check on {r['check']['log']}: RMS force error {', '.join(f'{x:.2%}' for x in rel)} of the RMS force"
        if "near_reversal_share" in r["check"]:
            share = r["check"]["near_reversal_share"]
            every = r["check"]["all_samples_relative_rms_error"]
            line += (
                f" where the joints move ({', '.join(f'{x:.0%}' for x in share)} of the samples are near a "
                f"reversal or rest; over every sample {', '.join(f'{x:.2%}' for x in every)})"
            )
        lines.append(line)
    return "\n".join(lines)
