"""Text reports of runs: the tables the command line prints (from metrics, never from
physics)."""

from __future__ import annotations

__all__ = ["format_metrics", "format_comparison", "format_motor_table", "format_objects"]


def format_metrics(m: dict) -> str:
    f3 = lambda xs: "  ".join(f"{x:10.3e}" if isinstance(x, (int, float)) else f"{x!s:>10}" for x in xs)
    rows = [f"{'':22}{'theta1':>10}  {'theta2':>10}  {'d3':>10}",
            f"{'RMS error':22}{f3(m['rms_error_rad_rad_m'])}",
            f"{'max error':22}{f3(m['max_error_rad_rad_m'])}",
            f"{'final error':22}{f3(m['final_error_rad_rad_m'])}",
            f"{'settling time [s]':22}{f3(m['settling_time_s'])}",
            f"{'overshoot [%]':22}{f3(m['overshoot_percent'])}",
            f"{'peak force':22}{f3(m['peak_force_Nm_Nm_N'])}",
            f"{'RMS force':22}{f3(m['rms_force_Nm_Nm_N'])}",
            f"energy used {m['energy_used_J']:.4g} J; saturated steps {100 * m['saturated_fraction']:.2f} %; "
            f"wall time {m.get('wall_time_s', float('nan')):.2f} s; real-time factor {m.get('real_time_factor', float('nan')):.2f}"]
    return "\n".join(rows)


def format_comparison(rows: list[dict]) -> str:
    head = (f"{'scenario':<20}{'controller':<17}{'max err th1':>12}{'max err th2':>12}{'max err d3':>12}"
            f"{'final err':>11}{'settle [s]':>11}{'peak |tau1|':>12}{'sat %':>7}{'RTF':>7}")
    lines = [head, "-" * len(head)]
    for r in rows:
        fe = max(r["final_error_rad_rad_m"])
        st = max(r["settling_time_s"])
        lines.append(f"{r['scenario']:<20}{r['controller']:<17}{r['max_error_rad_rad_m'][0]:12.3e}{r['max_error_rad_rad_m'][1]:12.3e}"
                     f"{r['max_error_rad_rad_m'][2]:12.3e}{fe:11.2e}{st:11.3f}{r['peak_force_Nm_Nm_N'][0]:12.3f}"
                     f"{100 * r['saturated_fraction']:7.2f}{r.get('real_time_factor', float('nan')):7.2f}")
    return "\n".join(lines)


def format_motor_table(rows) -> str:
    head = (f"{'task':<16}{'variant':<24}{'max err th1':>12}{'max err d3':>12}{'peak |V|':>22}{'peak |i| [A]':>22}"
            f"{'E_el [J]':>20}{'place err':>10}")
    lines = [head, "-" * len(head)]
    for r in rows:
        v = "/".join(f"{x:.2f}" for x in r["peak_voltage_V"]) if "peak_voltage_V" in r else "-"
        i = "/".join(f"{x:.2f}" for x in r["peak_current_A"]) if "peak_current_A" in r else "-"
        e = "/".join(f"{x:.2f}" for x in r["electrical_energy_J"]) if "electrical_energy_J" in r else "-"
        pe = f"{r['max_placement_error_mm']:.3f}" if "max_placement_error_mm" in r else "-"
        lines.append(f"{r['task']:<16}{r['variant']:<24}{r['max_error'][0]:12.2e}{r['max_error'][2]:12.2e}"
                     f"{v:>22}{i:>22}{e:>20}{pe:>10}")
    return "\n".join(lines)


def format_objects(objects) -> str:
    """One line per pick-and-place object: placement error, grasped, dropped, placed."""
    return "\n".join(f"object {o['object']}: placement error {1e3 * o['placement_error_m']:.4f} mm, "
                     f"grasped {o['grasped']}, dropped {o['dropped']}, within 5 mm {o['placed']}" for o in objects)
