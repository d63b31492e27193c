"""Text reports of runs: the tables the command line prints (from metrics, never from
physics)."""

from __future__ import annotations

import re

__all__ = ["format_metrics", "format_comparison", "format_motor_table", "format_objects", "format_table",
           "describe_params"]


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


def _first_sentence(text: str, width: int) -> str:
    """The description's first sentence, cut at ``width`` characters with an ellipsis."""
    # a sentence ends at ". " before a capital ("Fig. 5" goes on)
    first = re.split(r"\.\s+(?=[A-Z])", text.strip(), maxsplit=1)[0].rstrip(".")
    return first if len(first) <= width else first[:width - 3].rstrip() + "..."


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
    line1 = (f"L1 {p.link1_length:g} m, L2 {p.link2_length:g} m, stroke {p.d3_range[1]:g} m, force limits "
             f"{', '.join(f'{x:g}' for x in p.force_limits)} (N m, N m, N), gravity ({g}) m/s^2")
    line2 = (f"masses {p.link1_mass:g}, {p.link2_mass:g}, {p.quill_mass:g} kg; inertias I1 {p.link1_inertia:.3g}, "
             f"I2 {p.link2_inertia:.3g}, Izz3 {p.quill_inertia:.3g} kg m^2; COM {p.link1_com:g}, {p.link2_com:g} L; "
             f"springs {', '.join(f'{x:g}' for x in p.stiffness)}; damping {', '.join(f'{x:g}' for x in p.damping)}")
    extra = []
    if any(p.armature):
        extra.append(f"armature {', '.join(f'{x:g}' for x in p.armature)}")
    if any(p.frictionloss):
        extra.append(f"Coulomb friction {', '.join(f'{x:g}' for x in p.frictionloss)}")
    if p.payload_mass:
        extra.append(f"payload {p.payload_mass:g} kg")
    return [line1, line2 + ("; " + "; ".join(extra) if extra else "")]
