"""Figures like the paper's Figs. 4-6, and a controller comparison (matplotlib figures
without pyplot: the host's backend is left alone).

Every function takes a log (and parameters), draws one figure, writes PNG and SVG
atomically, and returns the paths.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from ..atomic import atomic_write_bytes
from ..control.time_optimal import ACTIVE_TOL
from ..model.kinematics import forward_kinematics, workspace

__all__ = [
    "fig4_workspace",
    "fig5_fixed_point",
    "fig6_path_tracking",
    "fig_controller_comparison",
    "fig_limit_profiles",
    "fig_repeatability",
    "fig_identification",
    "fig_sweep_metrics",
    "fig_sweep_success",
    "fig_motor_run",
    "fig_paper_gravity",
    "save_figure",
    "subplots",
    "thin",
    "MAX_POINTS",
]

JOINTS = (r"$\theta_1$", r"$\theta_2$", r"$d_3$")
UNITS = ("rad", "rad", "m")
FORCE_UNITS = ("N m", "N m", "N")


#: At most this many points of a time series go into a figure: beyond it a line shows nothing
#: more at 120 dpi, and an SVG of every point of a long run grows to tens of MB.
MAX_POINTS = 4000


def subplots(nrows: int = 1, ncols: int = 1, **kw):
    """A figure and its axes, as ``pyplot.subplots`` makes them, without pyplot: no backend
    is chosen and no global figure registry is touched (the host process keeps its own)."""
    fig = Figure(figsize=kw.pop("figsize", None))
    return fig, fig.subplots(nrows, ncols, **kw)


def thin(x, *ys, max_points: int = MAX_POINTS):
    """``x`` and the series ``ys`` (each (n,) or (n, k)) cut to about ``max_points`` rows for
    plotting: in each of ``max_points / 2`` buckets the rows of the smallest and the largest
    value of the first series are kept (in time order), so peaks and limits stay visible."""
    x = np.asarray(x)
    n = len(x)
    if n <= max_points:
        return (x, *ys)
    first = np.asarray(ys[0], float) if ys else x.astype(float)
    lead = first if first.ndim == 1 else np.abs(first).max(axis=1)
    edges = np.linspace(0, n, max_points // 2 + 1).astype(int)
    keep = []
    for a, b in zip(edges[:-1], edges[1:]):
        if b > a:
            seg = lead[a:b]
            keep += sorted({a + int(np.argmin(seg)), a + int(np.argmax(seg))})
    rows = np.unique(np.concatenate([[0], keep, [n - 1]]))
    return (x[rows], *(np.asarray(y)[rows] for y in ys))


def save_figure(fig, stem: str | Path, formats: Sequence[str] = ("png", "svg")) -> list[Path]:
    """Write ``fig`` as ``stem.png`` and ``stem.svg`` (atomically); returns the paths."""
    stem = Path(stem)
    out = []
    for fmt in formats:
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=120, bbox_inches="tight")
        out.append(atomic_write_bytes(stem.with_suffix(f".{fmt}"), buf.getvalue()))
    return out


def _series(ax, x, y, *args, **kw):
    """``ax.plot`` of a time series thinned to :data:`MAX_POINTS` (peaks kept)."""
    xs, ys = thin(x, y)
    return ax.plot(xs, ys, *args, **kw)


def fig4_workspace(log, params, stem, objects: Sequence[dict] | None = None, title: str | None = None):
    """Fig. 4: the tool path in the workspace (top view) with the reachable annulus."""
    ws = workspace(params)
    fig, ax = subplots(figsize=(6.2, 6.0))
    th = np.linspace(0, 2 * math.pi, 400)
    ax.fill(ws.r_max * np.cos(th), ws.r_max * np.sin(th), color="0.93", zorder=0, label="reachable annulus")
    ax.fill(ws.r_min * np.cos(th), ws.r_min * np.sin(th), color="white", zorder=0)
    ax.plot(ws.r_max * np.cos(th), ws.r_max * np.sin(th), color="0.6", lw=0.8)
    ax.plot(ws.r_min * np.cos(th), ws.r_min * np.sin(th), color="0.6", lw=0.8)
    ref = np.array([forward_kinematics(params, q)[:3, 3] for q in log.q_ref[:: max(1, len(log.t) // 2000)]])
    ax.plot(ref[:, 0], ref[:, 1], color="tab:green", lw=2.2, label="planned tool path")
    tx, ty = thin(log.tool[:, 0], log.tool[:, 1])
    ax.plot(tx, ty, color="tab:red", lw=1.0, ls="--", label="actual (MuJoCo)")
    for o in objects or []:
        ax.plot(*o["pick"][:2], "s", ms=8, mfc="none", mec="tab:blue")
        ax.plot(*o["target"][:2], "o", ms=10, mfc="none", mec="tab:purple")
        ax.plot(*o["final_position"][:2], "s", ms=5, color="tab:blue")
        ax.annotate(o["object"], o["target"][:2], textcoords="offset points", xytext=(6, 6), fontsize=8)
    if objects:
        ax.plot([], [], "s", mfc="none", mec="tab:blue", label="pick station")
        ax.plot([], [], "o", mfc="none", mec="tab:purple", label="place target")
        ax.plot([], [], "s", color="tab:blue", ms=5, label="object, final")
    L = params.link1_length + params.link2_length
    ax.set_xlim(-1.1 * L, 1.1 * L)
    ax.set_ylim(-1.1 * L, 1.1 * L)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or "Tool path in the workspace (top view)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    return save_figure(fig, stem)


def fig5_fixed_point(log, stem, title: str | None = None):
    """Fig. 5: fixed point: each joint against its target over time, the error, the force."""
    fig, axes = subplots(3, 3, figsize=(12, 8), sharex=True)
    for j in range(3):
        ax = axes[0, j]
        _series(ax, log.t, log.q[:, j], label="actual")
        _series(ax, log.t, log.q_ref[:, j], "k--", lw=1, label="target")
        ax.set_ylabel(f"{JOINTS[j]} [{UNITS[j]}]")
        ax.set_title(f"joint {j + 1}")
        ax.legend(fontsize=8)
        e = np.abs(log.q[:, j] - log.q_ref[:, j])
        axes[1, j].semilogy(log.t, np.maximum(e, 1e-16))
        axes[1, j].axhline(1e-3, color="tab:red", ls=":", lw=1, label="1e-3")
        axes[1, j].set_ylabel(f"|error| [{UNITS[j]}]")
        axes[1, j].legend(fontsize=8)
        _series(axes[2, j], log.t, log.tau[:, j], color="tab:orange")
        axes[2, j].set_ylabel(f"force [{FORCE_UNITS[j]}]")
        axes[2, j].set_xlabel("t [s]")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"Fixed point under {str(log.meta.get('controller', '')).upper()} (MuJoCo plant)")
    fig.tight_layout()
    return save_figure(fig, stem)


def fig6_path_tracking(log, stem, title: str | None = None):
    """Fig. 6: path tracking: reference and actual position and velocity, error, force."""
    fig, axes = subplots(4, 3, figsize=(12, 10), sharex=True)
    for j in range(3):
        _series(axes[0, j], log.t, log.q_ref[:, j], "k--", lw=1.2, label="reference")
        _series(axes[0, j], log.t, log.q[:, j], lw=1, label="actual")
        axes[0, j].set_ylabel(f"{JOINTS[j]} [{UNITS[j]}]")
        axes[0, j].set_title(f"joint {j + 1}")
        axes[0, j].legend(fontsize=8)
        _series(axes[1, j], log.t, log.qd_ref[:, j], "k--", lw=1.2, label="reference")
        _series(axes[1, j], log.t, log.qd[:, j], lw=1, label="actual")
        axes[1, j].set_ylabel(f"velocity [{UNITS[j]}/s]")
        _series(axes[2, j], log.t, log.q[:, j] - log.q_ref[:, j], color="tab:red")
        axes[2, j].set_ylabel(f"error [{UNITS[j]}]")
        _series(axes[3, j], log.t, log.tau[:, j], color="tab:orange")
        axes[3, j].set_ylabel(f"force [{FORCE_UNITS[j]}]")
        axes[3, j].set_xlabel("t [s]")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    fig.suptitle(title or f"Path tracking under {str(log.meta.get('controller', '')).upper()} (MuJoCo plant)")
    fig.tight_layout()
    return save_figure(fig, stem)


def _bar_labels(ax, bars, vals, fmt="{:.2g}"):
    """The value on each bar, so a bar too small to see (a zero, or 0.03 on a 0-4 axis) reads."""
    for b, v in zip(bars, vals):
        if v is None or not math.isfinite(v):
            continue
        ax.annotate(
            "0" if v == 0 else fmt.format(v),
            (b.get_x() + b.get_width() / 2, b.get_height()),
            ha="center",
            va="bottom",
            fontsize=6,
            rotation=90,
            xytext=(0, 2),
            textcoords="offset points",
        )


def fig_controller_comparison(rows: Sequence[dict], stem, title: str | None = None):
    """Bar charts per controller and scenario: max hinge error, final hinge and quill errors,
    settling time and peak hinge torque, each bar labelled with its value; zeros on a log
    axis are drawn at the axis floor and labelled 0."""
    scen = list(dict.fromkeys(r["scenario"] for r in rows))
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    metrics = [
        ("max hinge tracking error [rad]", lambda r: max(r["max_error_rad_rad_m"][:2]), "log"),
        ("final hinge error [rad]", lambda r: max(r["final_error_rad_rad_m"][:2]), "log"),
        ("final quill error [m]", lambda r: r["final_error_rad_rad_m"][2], "log"),
        ("settling time (1e-3 band) [s]", lambda r: max(r["settling_time_s"]), "linear"),
        ("peak |tau1| [N m]", lambda r: r["peak_force_Nm_Nm_N"][0], "log"),
    ]
    fig, axes = subplots(1, len(metrics), figsize=(3.6 * len(metrics), 4.2))
    w = 0.8 / max(1, len(scen))
    x = np.arange(len(ctrls))
    handles: list = []
    for ax, (label, fn, scale) in zip(axes, metrics):
        vals_all = []
        for s in scen:
            vals = [next((fn(r) for r in rows if r["scenario"] == s and r["controller"] == c), np.nan) for c in ctrls]
            vals = [v if v is not None and math.isfinite(v) else np.nan for v in vals]
            vals_all.append(vals)
        pos = [v for vs in vals_all for v in vs if v > 0]
        floor = (min(pos) / 10.0) if (scale == "log" and pos) else 0.0
        for i, (s, vals) in enumerate(zip(scen, vals_all)):
            shown = [max(v, floor) if math.isfinite(v) else np.nan for v in vals]
            bars = ax.bar(x + (i - (len(scen) - 1) / 2) * w, shown, w, label=s, bottom=None)
            _bar_labels(ax, bars, vals)
            if len(handles) < len(scen):
                handles.append(bars)
        ax.set_xticks(x, ctrls, rotation=25, ha="right")
        ax.set_yscale(scale)
        if scale == "log" and pos:
            ax.set_ylim(floor, max(pos) * 30)
        else:
            ax.set_ylim(0, max([v for vs in vals_all for v in vs if math.isfinite(v)] + [1e-9]) * 1.35)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    fig.legend(handles, scen, loc="lower center", ncol=len(scen), fontsize=8, frameon=False)
    fig.suptitle(title or "Controller comparison (paper preset, MuJoCo plant)")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return save_figure(fig, stem)


_KIND_COLOURS = {"velocity": "#4c72b0", "acceleration": "#dd8452", "force": "#c44e52"}


def fig_limit_profiles(log, params, stem, velocity_limits, margin: float, title: str | None = None):
    """Velocities and forces of a limit-timed run against their limits, per joint: the
    plan (``qd_ref``), the tracked run (``qd``, ``tau_cmd``), the full limit and the planned
    one (1 - margin); beneath, the plan's active limit (``diagnostics['active_limit']``, as
    recorded by :func:`scara_mj.sim.scenario.metrics.record_limit_activity`), coloured by kind."""
    names = log.meta.get("limit_names")
    code = log.diagnostics.get("active_limit")
    ratio = log.diagnostics.get("limit_ratio")
    if names is None or code is None:
        raise ValueError("fig_limit_profiles: the log has no limit activity (not a limit-timed plan)")
    t = log.t
    fig, axes = subplots(3, 3, figsize=(12, 7.5), sharex=True, gridspec_kw={"height_ratios": [3, 3, 1]})
    flim = np.asarray(params.force_limits)
    vlim = np.asarray(velocity_limits, float)
    for j in range(3):
        ax = axes[0, j]
        _series(ax, t, np.abs(log.qd_ref[:, j]), lw=1.2, label="plan")
        _series(ax, t, np.abs(log.qd[:, j]), lw=0.8, ls="--", label="MuJoCo, tracked")
        ax.axhline(vlim[j], color="k", lw=0.8, label="limit")
        ax.axhline((1 - margin) * vlim[j], color="k", lw=0.8, ls=":", label=f"planned ({1 - margin:.0%})")
        ax.set_title(f"{JOINTS[j]}")
        ax.set_ylabel(f"|velocity| [{UNITS[j]}/s]")
        ax = axes[1, j]
        _series(ax, t, np.abs(log.tau_cmd[:, j]), lw=0.8, color="C1", label="commanded (SDRE)")
        ax.axhline(flim[j], color="k", lw=0.8)
        ax.axhline((1 - margin) * flim[j], color="k", lw=0.8, ls=":")
        ax.set_ylabel(f"|force| [{FORCE_UNITS[j]}]")
        ax = axes[2, j]
        for k, name in enumerate(names):
            kind, joint = name.split()
            sel = (code == k + 1) & (ratio >= 1.0 - ACTIVE_TOL)
            if joint == ("theta1", "theta2", "d3")[j] and sel.any():
                ts, ss = thin(t, sel.astype(float))
                ax.fill_between(ts, 0, 1, where=ss > 0, color=_KIND_COLOURS[kind], step="mid", lw=0, label=kind)
        ax.set_yticks([])
        ax.set_xlabel("t [s]")
        if j == 0:
            ax.set_ylabel("active", rotation=0, ha="right", va="center")
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[1, 0].legend(fontsize=7, loc="upper right")
    handles = {h.get_label(): h for ax in axes[2] for h in ax.collections}
    if handles:
        axes[2, 2].legend(handles.values(), handles.keys(), fontsize=7, loc="center right", ncol=3)
    fig.suptitle(title or "limit-timed plan against its limits")
    fig.tight_layout()
    return save_figure(fig, stem)


def fig_repeatability(points, stats: dict, stem, title: str | None = None):
    """Attained positions (n, 3), m, about their barycentre, in um (x-y and x-z views), with
    the ISO 9283 repeatability RP = l_mean + 3 S_l as a circle."""
    P = (np.asarray(points, float) - np.asarray(stats["barycentre_m"])[None, :]) * 1e6
    fig, axes = subplots(1, 2, figsize=(9, 4.2))
    rp = stats["RP_m"] * 1e6
    for ax, (a, b, la, lb) in zip(axes, ((0, 1, "x", "y"), (0, 2, "x", "z"))):
        ax.scatter(P[:, a], P[:, b], s=12)
        ax.add_patch(Circle((0, 0), rp, fill=False, ls="--", color="k"))
        ax.set_aspect("equal")
        lim = 1.15 * max(rp, float(np.abs(P).max()) if len(P) else 1.0)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_xlabel(f"{la} - barycentre [um]")
        ax.set_ylabel(f"{lb} - barycentre [um]")
    axes[0].set_title(
        f"RP = {rp:.2f} um (l_mean {stats['l_mean_m'] * 1e6:.2f} + 3 S_l {3 * stats['S_l_m'] * 1e6:.2f})", fontsize=9
    )
    fig.suptitle(title or "pose repeatability (ISO 9283)")
    fig.tight_layout()
    return save_figure(fig, stem)


def fig_identification(t, measured, predicted, stem, title: str | None = None):
    """Logged against predicted joint forces (n, 3) on a validation motion, per joint, with
    the difference beneath each."""
    t, measured, predicted = (np.asarray(x, float) for x in (t, measured, predicted))
    fig, axes = subplots(2, 3, figsize=(12, 5.5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for j in range(3):
        rms = math.sqrt(float(np.mean(measured[:, j] ** 2))) or 1.0
        err = math.sqrt(float(np.mean((predicted[:, j] - measured[:, j]) ** 2)))
        ax = axes[0, j]
        _series(ax, t, measured[:, j], lw=1.0, label="logged (filtered)")
        _series(ax, t, predicted[:, j], lw=0.8, ls="--", label="identified model")
        ax.set_title(f"{JOINTS[j]}: RMS error {err:.3g} {FORCE_UNITS[j]} ({err / rms:.2%})", fontsize=9)
        ax.set_ylabel(f"force [{FORCE_UNITS[j]}]")
        _series(axes[1, j], t, predicted[:, j] - measured[:, j], lw=0.6, color="C3")
        axes[1, j].set_ylabel("difference")
        axes[1, j].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title or "identified model: logged vs predicted forces")
    fig.tight_layout()
    return save_figure(fig, stem)


def fig_sweep_metrics(
    rows: Sequence[dict],
    out_stem,
    x: str,
    group_by: tuple[str, ...] = ("controller", "integral"),
    ys=(
        ("max hinge error [rad]", lambda r: max(float(r["max_err_theta1"]), float(r["max_err_theta2"]))),
        ("max quill error [m]", lambda r: float(r["max_err_d3"])),
        ("final error, largest joint [rad | m]", lambda r: float(r["final_err_max"])),
        ("peak |f3| [N]", lambda r: float(r["peak_f3"])),
    ),
    logy=True,
    xlabel=None,
    title=None,
):
    """A sweep's metrics (``rows`` of its table.csv) against one swept parameter, one line per
    group (e.g. controller x integral)."""
    rows = [r for r in rows if r["status"] == "ok"]
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(g, "") for g in group_by), []).append(r)
    fig, axes = subplots(1, len(ys), figsize=(4.6 * len(ys), 4.4))
    # Groups that coincide (LQR and SDRE at rest) must stay visible: each its own line style
    # and marker, drawn in decreasing width so the one beneath shows around the one above.
    styles = [("-", "o"), ("--", "s"), (":", "^"), ("-.", "D"), ((0, (5, 1, 1, 1)), "v"), ((0, (1, 2)), "x")]
    for gi, (key, rs) in enumerate(sorted(groups.items())):
        rs = sorted(rs, key=lambda r: float(r[x]))
        xs = np.array([float(r[x]) for r in rs])
        label = ", ".join(f"{g}={k}" for g, k in zip(group_by, key))
        ls, mk = styles[gi % len(styles)]
        for ax, (lab, fn) in zip(axes, ys):
            v = np.array([fn(r) for r in rs], float)
            if logy and "peak" not in lab:
                v = np.where(v > 0, v, np.nan)  # a zero has no place on a log axis: not drawn
            n = len(groups)
            ax.plot(
                xs,
                v,
                linestyle=ls,
                marker=mk,
                ms=9 - 6 * gi / max(1, n - 1),
                mfc="none",
                lw=4.0 - 3.0 * gi / max(1, n - 1),
                zorder=2 + gi,
                label=label,
            )
    for ax, (lab, _) in zip(axes, ys):
        ax.set_xlabel(xlabel or x)
        ax.set_ylabel(lab)
        if logy and "peak" not in lab:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize=7, frameon=False)
    fig.suptitle(title or f"Sweep over {x}" + ("  (exact zeros are not drawn on the log axes)" if logy else ""))
    fig.tight_layout(rect=(0, 0.06 + 0.03 * ((len(labels) - 1) // 4), 1, 1))
    return save_figure(fig, out_stem)


def fig_sweep_success(rows: Sequence[dict], out_stem, group_by: tuple[str, ...] = ("controller",), title=None):
    """Success rate (max error below the sweep's ``success_error``) per group, with failures
    (``rows`` of the sweep's table.csv)."""
    groups: dict[str, list] = {}
    for r in rows:
        groups.setdefault(", ".join(f"{g}={r.get(g, '')}" for g in group_by), []).append(r)
    names = sorted(groups)
    rate = [100.0 * sum(r["success"] == "True" for r in groups[n]) / len(groups[n]) for n in names]
    failed = [100.0 * sum(r["status"] == "failed" for r in groups[n]) / len(groups[n]) for n in names]
    fig, ax = subplots(figsize=(max(5, 1.2 * len(names) + 2), 4))
    x = np.arange(len(names))
    ax.bar(x - 0.2, rate, 0.4, label="success")
    ax.bar(x + 0.2, failed, 0.4, label="failed (raised)", color="tab:red")
    ax.set_xticks(x, names, rotation=20, ha="right")
    ax.set_ylabel("share of samples [%]")
    ax.set_xlabel(" x ".join(group_by))
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3, axis="y")
    ax.legend()
    ax.set_title(title or "Success rate per group")
    fig.tight_layout()
    return save_figure(fig, out_stem)


def fig_motor_run(t, history: dict, V_max, I_max, stem, title: str):
    """A motor-driven run: voltage, current, joint force and electrical power per joint
    (``history``: arrays (n, 3) under those names, the motor plant's), with the voltage and
    current limits (3,)."""
    H = {k: np.asarray(v) for k, v in history.items()}
    t = np.asarray(t)[: len(H["current"])]
    fig, axes = subplots(4, 3, figsize=(12, 9), sharex=True)
    # Short labels, units per column where they differ (the quill's force is in N).
    labels = (
        ("voltage", "V", "voltage [V]"),
        ("current", "A", "current [A]"),
        ("torque", "", "joint force"),
        ("power", "W", "power [W]"),
    )
    for r, (key, _, ylabel) in enumerate(labels):
        for j in range(3):
            ax = axes[r, j]
            _series(ax, t, H[key][:, j], lw=1)
            if key == "voltage":
                ax.axhline(V_max[j], color="tab:red", ls=":", lw=1)
                ax.axhline(-V_max[j], color="tab:red", ls=":", lw=1)
            if key == "current":
                ax.axhline(I_max[j], color="tab:red", ls=":", lw=1)
                ax.axhline(-I_max[j], color="tab:red", ls=":", lw=1)
            unit = (" [N]" if j == 2 else " [N m]") if key == "torque" else ""
            ax.set_ylabel((ylabel + unit) if (j == 0 or key == "torque") else "", fontsize=9)
            ax.grid(alpha=0.3)
            if r == 0:
                ax.set_title(f"joint {j + 1}")
            if r == 3:
                ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.align_ylabels(axes[:, 0])
    fig.tight_layout()
    return save_figure(fig, stem)


def fig_paper_gravity(theta1, curves: dict, kp1: float, stem) -> list[Path]:
    """The paper's G(q) (eq. 22) on a horizontal SCARA against theta1 (rad), one pair of
    curves per theta2 (``curves``: theta2 -> (n, 3) torques), and the steady-state theta1
    error ~ G1 / kp1 a PD controller compensating it would keep. PNG only."""
    th1 = np.asarray(theta1)
    fig, ax = subplots(1, 2, figsize=(11, 4))
    for t2, G in curves.items():
        ax[0].plot(th1, G[:, 0], label=f"G1, theta2 = {t2:.2f} rad")
        ax[0].plot(th1, G[:, 1], "--", label=f"G2, theta2 = {t2:.2f} rad")
        ax[1].plot(th1, np.degrees(G[:, 0] / kp1), label=f"theta1 error, theta2 = {t2:.2f} rad")
    ax[0].axhline(0.0, color="k", lw=2, label="correct (horizontal SCARA): 0")
    ax[0].set_xlabel("theta1 [rad]")
    ax[0].set_ylabel("hinge torque from eq. 22 [N m]")
    ax[0].set_title("The paper's G(q) on a horizontal SCARA")
    ax[1].set_xlabel("theta1 [rad]")
    ax[1].set_ylabel("steady-state theta1 error ~ G1 / kp1 [deg]")
    ax[1].set_title(f"PD (kp1 = {kp1:g} N m/rad) compensating eq. 22")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, stem, formats=("png",))
