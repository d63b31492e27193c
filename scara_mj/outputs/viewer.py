"""A run in the browser: an interactive 3D replay with its plots, served on localhost or
exported as one self-contained HTML page.

Built on plotly (``pip install "scara-mj[viewer]"``): plotly.js draws the scene in WebGL,
orbits the camera, runs the timeline (slider, play/pause, speed) and the plots, and its
``to_html(include_plotlyjs=True)`` puts the whole library in the page, which then works from
a ``file://`` URL with the network off. Compared (the choice is recorded in the commit): viser
needs its client build served beside a recording for a static replay; rerun's web viewer is a
WebAssembly bundle a server or a notebook hosts; MuJoCo Studio's web viewer follows a live
simulation. A replay page that must stand alone fits plotly's model best.

The scene is MuJoCo's: every visible geom of the run's model (arm, table, boxes, pads) at the
pose ``mj_kinematics`` gives for each frame's logged positions, as a mesh of its shape
(boxes; cylinders and capsules as 16-sided cylinders; spheres). Also drawn: the planned tool
path (the forward kinematics of the reference), the tool's trace up to the frame. Plots, with
a cursor at the frame's time and its values in the corner: joint positions and references;
forces over their limits; saturation; for a limit-timed plan the active limit, else the
tracking error. Any log of this package (every plant and world, and the partial log of a run
that failed: its frames end where it stopped). Rows with a NaN or an infinity are shown, as
gaps in the plots (the scene holds the last finite pose), and the page says which rows they
are (:func:`nonfinite_note`).

The page's size is bounded whatever the run's length: plotly.js, then at most
``max_frames`` frames of the moving geoms and the tool's trace, and at most
:data:`PLOT_POINTS` rows per line of the plots; the readout's values are the log's own.
"""

from __future__ import annotations

import html
import http.server
import ipaddress
import socket
import textwrap
import threading
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text
from ..model.kinematics import tool_positions
from ..sim.log import describe_rows
from .render import _log_qpos, model_for_log

__all__ = [
    "viewer_figure",
    "viewer_html",
    "export_html",
    "ViewerServer",
    "frame_rows",
    "check_frame_options",
    "check_address",
    "nonfinite_note",
]

JOINTS = ("theta1 [rad]", "theta2 [rad]", "d3 [m]")
COLORS = ("#d62728", "#1f77b4", "#2ca02c")
#: Log rows drawn per line of the plots and of the planned path, at most (a line of 2000
#: points is finer than the plots' pixels; it bounds the page's size for a long run).
PLOT_POINTS = 2000
#: Points of the tool's trace, at most: every frame carries its trace up to that frame.
TRACE_POINTS = 300
#: Scene coordinates are written to 0.1 mm: below a pixel of the scene at any usual zoom.
SCENE_DECIMALS = 4


def check_frame_options(
    fps: float = 25.0, max_frames: int = 400, *, names: tuple[str, str] = ("fps", "max_frames")
) -> None:
    """Refuse frame options :func:`frame_rows` cannot use, before the work that needs them.

    Parameters
    ----------
    fps : float
        Replay frames a second of the run, in (0, 1000].
    max_frames : int
        At most this many frames, an integer in [2, 10000].
    names : tuple of str
        What the message calls ``fps`` and ``max_frames`` (a command's options, e.g.
        ``("--view-fps", "--max-frames")``).

    Raises
    ------
    ValueError
        Naming the option and its allowed range.
    """
    if not (isinstance(fps, (int, float)) and 0 < fps <= 1000):
        raise ValueError(f"{names[0]} = {fps!r}: must lie in (0, 1000] frames a second")
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or not 2 <= max_frames <= 10000:
        raise ValueError(f"{names[1]} = {max_frames!r}: an integer in [2, 10000]")


def check_address(
    host: str, port: int, *, port_name: str = "port", host_name: str = "host", bind: bool = False
) -> socket.AddressFamily:
    """Refuse an address :class:`ViewerServer` cannot serve on, before the work that needs it.

    Parameters
    ----------
    host : str
        A host name, an IPv4 address or an IPv6 one (``::1``, also in brackets: ``[::1]``).
    port : int
        A TCP port in [0, 65535] (0: any free one).
    port_name : str
        What the message calls ``port`` (a command's option, e.g. ``"--port"``).
    host_name : str
        What the message calls ``host`` (e.g. ``"--host"``).
    bind : bool
        Also bind a socket to the address and close it again: a port in use or an address
        this machine does not have is refused now, not after a run (the server binds it
        again later; another program may take the port in between).

    Returns
    -------
    socket.AddressFamily
        ``AF_INET6`` for an IPv6 address, else ``AF_INET``.

    Raises
    ------
    ValueError
        A port out of range, an empty host (every interface, which must be asked for as
        ``0.0.0.0`` or ``::``), IPv6 where this Python has none, a host that does not
        resolve, or (``bind``) an address that cannot be bound; naming the host or the port.
    """
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f"{port_name} = {port!r}: an integer in [0, 65535] (0: any free port)")
    name = host.strip("[]")
    try:
        v6 = ipaddress.ip_address(name).version == 6
    except ValueError:  # a host name: its IPv4 address if it has one, else its IPv6 one
        v6 = None
    if v6 and not socket.has_ipv6:
        raise ValueError(f"cannot serve on host {host!r}: IPv6 is not supported by this Python; give an IPv4 address")
    if name == "":  # the standard library's servers would take it as every interface
        raise ValueError(f"{host_name}: empty; give 127.0.0.1 (default), ::1, or an address to serve on")
    try:
        found = {a[0] for a in socket.getaddrinfo(name, port, 0, socket.SOCK_STREAM)}
    except OSError as e:
        raise ValueError(
            f"cannot serve on host {host!r}: {e.strerror or e}; give a host name or an IPv4 or IPv6 address"
        ) from None
    if v6 is None:
        v6 = socket.AF_INET not in found and socket.AF_INET6 in found and socket.has_ipv6
    family = socket.AF_INET6 if v6 else socket.AF_INET
    if bind:
        try:
            with socket.socket(family, socket.SOCK_STREAM) as s:
                # as the server binds (allow_reuse_address): a port in TIME_WAIT is free to it
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                s.bind((name, port))
        except OSError as e:
            raise _cannot_bind(host, port, e) from None
    return family


def _cannot_bind(host: str, port: int, e: OSError) -> ValueError:
    """The refusal of an address that cannot be bound (in use, or not this machine's)."""
    return ValueError(
        f"cannot serve on host {host!r}, port {port}: {e.strerror or e}; choose another --host or --port "
        "(--port 0: any free one)"
    )


def frame_rows(t, fps: float = 25.0, max_frames: int = 400) -> np.ndarray:
    """The log rows shown as frames: ``fps`` frames a second of the run, at most
    ``max_frames`` (evenly spread), always the first and the last row."""
    check_frame_options(fps, max_frames)
    t = np.asarray(t, float)
    n = len(t)
    if n == 0:
        raise ValueError("log: no steps to show")
    span = float(t[-1] - t[0])
    count = int(min(max_frames, max(2, round(span * fps) + 1))) if n > 1 else 1
    return np.unique(np.round(np.linspace(0, n - 1, count)).astype(int))


def _unit_shapes():
    """Local vertices and triangles of the unit shapes (box, cylinder, sphere)."""
    import itertools

    box_v = np.array(list(itertools.product((-1, 1), repeat=3)), float)
    box_f = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    )  # fmt: skip
    k = 16
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], 1)
    cyl_v = np.vstack([np.c_[ring, -np.ones(k)], np.c_[ring, np.ones(k)], [[0, 0, -1], [0, 0, 1]]])
    f = []
    for i in range(k):
        j = (i + 1) % k
        f += [[i, j, k + j], [i, k + j, k + i], [2 * k, j, i], [2 * k + 1, k + i, k + j]]
    cyl_f = np.array(f)
    th, ph = np.meshgrid(np.linspace(0, np.pi, 7), np.linspace(0, 2 * np.pi, 12, endpoint=False), indexing="ij")
    sph_v = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(-1, 3)
    f = []
    for r in range(6):
        for c in range(12):
            p0, p1 = r * 12 + c, r * 12 + (c + 1) % 12
            f += [[p0, p1, p1 + 12], [p0, p1 + 12, p0 + 12]]
    return {"box": (box_v, box_f), "cylinder": (cyl_v, cyl_f), "sphere": (sph_v, np.array(f))}


def _geoms(model):
    """(id, local vertices, faces, color) of each visible geom (planes and invisible ones left out)."""
    import mujoco

    shapes = _unit_shapes()
    out = []
    for g in range(model.ngeom):
        rgba = model.geom_rgba[g]
        mat = model.geom_matid[g]
        if mat >= 0 and float(rgba[3]) == 1.0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]):
            rgba = model.mat_rgba[mat]
        if float(rgba[3]) < 0.05:
            continue
        typ, size = int(model.geom_type[g]), model.geom_size[g]
        if typ == mujoco.mjtGeom.mjGEOM_BOX:
            v, f = shapes["box"]
            v = v * size[:3]
        elif typ in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
            v, f = shapes["cylinder"]
            half = size[1] + (size[0] if typ == mujoco.mjtGeom.mjGEOM_CAPSULE else 0.0)
            v = v * np.array([size[0], size[0], half])
        elif typ == mujoco.mjtGeom.mjGEOM_SPHERE:
            v, f = shapes["sphere"]
            v = v * size[0]
        else:
            continue
        color = "rgb({},{},{})".format(*(int(255 * c) for c in rgba[:3]))
        out.append((g, v, f, color, float(rgba[3])))
    return out


def _limit_names(log) -> list[str]:
    """The active limit's name for each code of ``diag_active_limit`` (0: none)."""
    return ["none", *log.meta.get("limit_names", [])]


def _series(log):
    """The plots' series: a list of (list of (label, y), title, y-axis settings)."""
    lim = np.asarray(log.meta.get("params_values", {}).get("force_limits", [1.0, 1.0, 1.0]), float)
    q = [(f"{JOINTS[i]}", log.q[:, i]) for i in range(3)] + [
        (f"{JOINTS[i]} reference", log.q_ref[:, i]) for i in range(3)
    ]
    tau = [(f"tau{i + 1} / limit", log.tau[:, i] / lim[i]) for i in range(3)]
    sat = [("saturated", log.saturated.astype(float))]
    axis: dict = {}
    if "active_limit" in log.diagnostics:
        code = np.asarray(log.diagnostics["active_limit"], float)
        last = [("active limit", code)]
        title = "active limit"
        # The codes the run reaches, named on the axis (the full list of names ran across
        # the scene and off the page as the plot's title).
        names = _limit_names(log)
        used = [int(c) for c in np.unique(code[np.isfinite(code)]) if float(c).is_integer() and 0 <= c < len(names)]
        axis = {"tickmode": "array", "tickvals": used, "ticktext": [names[c] for c in used], "tickfont": {"size": 9}}
    else:
        last = [(f"error {JOINTS[i]}", log.q[:, i] - log.q_ref[:, i]) for i in range(3)]
        title = "tracking error"
    return [(q, "joint positions", {}), (tau, "force / limit", {}), (sat, "saturation", {}), (last, title, axis)]


def _thin(n: int, most: int = PLOT_POINTS, keep=None) -> np.ndarray:
    """At most ``most`` rows of ``n``, evenly spread, the first and last included; and the rows
    ``keep`` (the edges of the non-finite runs: every gap shows, however short)."""
    rows = np.round(np.linspace(0, n - 1, min(n, most))).astype(int)
    return np.unique(rows if keep is None else np.r_[rows, keep])


def nonfinite_note(log) -> str | None:
    """What the page (and ``scara-mj view`` on stderr) says of the rows of ``log`` that hold a
    NaN or an infinity: which arrays, how many rows of all and where; None if there is none."""
    bad, which = log.nonfinite_rows()
    if not bad.any():
        return None
    return (
        f"non-finite values ({', '.join(which)}) in {describe_rows(log.t, bad)}: shown as gaps in the plots, "
        "the scene holding the last finite pose"
    )


def cursor_text(log, k: int) -> str:
    """The values the page shows at log row ``k`` (what a test reads back): the log's own."""
    q = log.q[k]
    text = f"t = {log.t[k]:.4f} s   q = {q[0]:.6g}, {q[1]:.6g}, {q[2]:.6g}   tau = " + ", ".join(
        f"{x:.6g}" for x in log.tau[k]
    )
    if "active_limit" in log.diagnostics:
        c, names = float(log.diagnostics["active_limit"][k]), _limit_names(log)
        text += "   limit: " + (names[int(c)] if c.is_integer() and 0 <= c < len(names) else f"{c:g}")
    return text


def viewer_figure(log, *, fps: float = 25.0, max_frames: int = 400) -> dict:
    """The plotly figure of the replay, as plotly's figure dict (see the module's text)."""
    import mujoco
    from plotly.subplots import make_subplots

    log.check()
    n = len(log.t)
    if n == 0:
        raise ValueError("log: no steps to show")
    model, params = model_for_log(log)
    qpos = _log_qpos(log, model.nq)
    finite = np.all(np.isfinite(qpos), axis=1)
    if not finite.any():
        raise ValueError("log: no row holds finite joint positions: nothing to show")
    # The pose drawn at each row: its own, else the last finite one before it (the first one
    # after it, before any).
    pose_row = np.maximum.accumulate(np.where(finite, np.arange(n), -1))
    pose_row[pose_row < 0] = int(np.argmax(finite))
    bad, _ = log.nonfinite_rows()
    edges = np.flatnonzero(np.diff(np.r_[False, bad, False].astype(int))) if bad.any() else None
    edges = None if edges is None else np.unique(np.clip(np.r_[edges - 1, edges], 0, n - 1))
    note = nonfinite_note(log)
    rows = frame_rows(log.t, fps, max_frames)
    series = _series(log)
    fig = make_subplots(
        rows=4,
        cols=2,
        column_widths=[0.55, 0.45],
        specs=[[{"type": "scene", "rowspan": 4}, {"type": "xy"}], [None, {"type": "xy"}],
               [None, {"type": "xy"}], [None, {"type": "xy"}]],
        subplot_titles=("", *[s[1] for s in series]),
        vertical_spacing=0.06,
    )  # fmt: skip
    data = mujoco.MjData(model)
    geoms = _geoms(model)

    def poses(k):
        data.qpos[:] = qpos[pose_row[k]]
        mujoco.mj_kinematics(model, data)
        return [
            np.round(data.geom_xpos[g] + v @ data.geom_xmat[g].reshape(3, 3).T, SCENE_DECIMALS) + 0.0  # no "-0.0"
            for g, v, *_ in geoms
        ]

    # Only geoms on a body that can move get per-frame poses (the table and pads stay put).
    moving = [j for j, (g, *_r) in enumerate(geoms) if model.body_weldid[model.geom_bodyid[g]] != 0]
    _scene_traces(fig, model, geoms, poses(int(rows[0])))
    th = _thin(n, PLOT_POINTS, edges)
    plan = tool_positions(params, log.q_ref[th]).astype(np.float32)
    fig.add_scatter3d(x=plan[:, 0], y=plan[:, 1], z=plan[:, 2], mode="lines", name="planned tool path",
                      line={"color": "#888888", "width": 3, "dash": "dash"}, row=1, col=1)  # fmt: skip
    trace_i = len(fig.data)
    tool = np.round(log.tool, SCENE_DECIMALS) + 0.0
    fig.add_scatter3d(x=tool[:1, 0], y=tool[:1, 1], z=tool[:1, 2], mode="lines", name="tool trace",
                      line={"color": "#ff7f0e", "width": 5}, row=1, col=1)  # fmt: skip
    cursors = _plot_traces(fig, log, series, th, float(log.t[rows[0]]))
    titles = [a.to_plotly_json() for a in fig.layout.annotations]  # the subplots' titles
    trace_rows = _thin(n, TRACE_POINTS, edges)
    frames = []
    # A frame's annotations are merged into the page's one by one: {} keeps a subplot's title,
    # so only the readout's text is written per frame.
    keep: list[dict] = [{} for _ in titles] + [{}] + ([{}] if note else [])  # subplots' titles, title, note
    for k in (int(r) for r in rows):
        tk, ws = float(log.t[k]), poses(k)
        tr = np.append(trace_rows[trace_rows < k], k)
        upd = [{"type": "mesh3d", "x": ws[j][:, 0], "y": ws[j][:, 1], "z": ws[j][:, 2]} for j in moving]
        upd.append({"type": "scatter3d", "x": tool[tr, 0], "y": tool[tr, 1], "z": tool[tr, 2]})
        upd += [{"type": "scatter", "x": [tk, tk], "y": [lo, hi]} for _, lo, hi in cursors]
        frames.append({"name": f"{tk:.4f}", "data": upd, "traces": [*moving, trace_i, *(c[0] for c in cursors)],
                       "layout": {"annotations": [*keep, {"text": cursor_text(log, k)}]}})  # fmt: skip
    _controls(fig, log, frames, titles, cursor_text(log, int(rows[0])), fps, note, series)
    fig.layout.meta = {
        "frame_rows": [int(k) for k in rows],
        "frame_times": [float(log.t[k]) for k in rows],
        "nonfinite_rows": int(bad.sum()),
    }
    out = fig.to_dict()
    out["frames"] = frames  # plain dicts: plotly's per-object validation of every frame is slow
    return out


def _scene_traces(fig, model, geoms, first) -> None:
    """One mesh per visible geom, at its first pose."""
    import mujoco

    for (g, _v, f, color, alpha), w in zip(geoms, first):
        fig.add_mesh3d(
            x=w[:, 0], y=w[:, 1], z=w[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2], color=color, opacity=alpha,
            flatshading=True, name=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}",
            showlegend=False, hoverinfo="name", row=1, col=1,
        )  # fmt: skip


def _plot_traces(fig, log, series, th: np.ndarray, t0: float) -> list:
    """The plots' lines (the log's rows ``th``) and a cursor each; returns (cursor trace index,
    y low, y high) per plot."""
    cursors = []
    # plotly writes a float32 array as 4 bytes (base64) a value, half a float64's: 7 digits are
    # far below a plot's pixels (the readout shows the log's own values)
    t = log.t[th].astype(np.float32)
    for r, (items, _title, _axis) in enumerate(series, start=1):
        for j, (label, y) in enumerate(items):
            dash = "dot" if "reference" in label else "solid"
            fig.add_scatter(x=t, y=y[th].astype(np.float32), mode="lines", name=label, legendgroup=str(r),
                            line={"color": COLORS[j % 3], "dash": dash, "width": 1.5}, row=r, col=2)  # fmt: skip
        ys = np.concatenate([y for _, y in items])
        ys = ys[np.isfinite(ys)]
        lo, hi = (float(ys.min()), float(ys.max())) if ys.size else (-1.0, 1.0)
        pad = 0.05 * (hi - lo) or 0.5
        cursors.append((len(fig.data), lo - pad, hi + pad))
        fig.add_scatter(x=[t0, t0], y=[lo - pad, hi + pad], mode="lines", showlegend=False, hoverinfo="skip",
                        line={"color": "black", "width": 1}, row=r, col=2)  # fmt: skip
    return cursors


#: The page's top, px: the title's lines, the note's, the readout, the plots' titles.
TITLE_LINE, NOTE_LINE, READOUT_LINE, PLOT_TITLES = 22, 16, 18, 26


def _controls(fig, log, frames, titles, first_text: str, fps: float, note, series) -> None:
    """Title, note, readout, camera, the timeline slider and the play / pause buttons: each
    line of text above the plots on a line of its own (a failed run's long title ran over
    the readout)."""
    jump = {"mode": "immediate", "frame": {"duration": 0, "redraw": True}, "transition": {"duration": 0}}
    steps = [{"label": f["name"], "method": "animate", "args": [[f["name"]], jump]} for f in frames]
    speed = lambda s: {  # noqa: E731
        "label": f"play {s:g}x",
        "method": "animate",
        "args": [None, {"frame": {"duration": 1000.0 / fps / s, "redraw": True}, "fromcurrent": True,
                        "transition": {"duration": 0}, "mode": "immediate"}],
    }  # fmt: skip
    pause = {"mode": "immediate", "frame": {"duration": 0, "redraw": False}}
    head = f"{log.meta.get('scenario', 'run')}: {log.meta.get('controller', '')}, {log.meta.get('plant', '')} plant"
    why = [f"stopped: {log.meta['failed']}"] if log.meta.get("failed") else []
    # a reason is a user's exception text: "<lambda>" must not read as markup
    title = [html.escape(line, quote=False) for part in (head, *why) for line in textwrap.wrap(part, 110)]
    notes = textwrap.wrap(note, 170) if note else []
    readout_y = PLOT_TITLES
    note_y = readout_y + READOUT_LINE
    title_y = note_y + NOTE_LINE * len(notes)
    top = title_y + TITLE_LINE * len(title) + 10
    extra = [_note(notes, note_y)] if notes else []
    fig.update_layout(
        height=760 + top - 60,
        margin={"l": 10, "r": 10, "t": top, "b": 10},
        scene={"aspectmode": "data", "camera": {"eye": {"x": 1.4, "y": -1.4, "z": 0.9}}},
        annotations=[*titles, _title(title, title_y), *extra, _annotation(first_text, readout_y)],
        sliders=[{"active": 0, "steps": steps, "currentvalue": {"prefix": "t = ", "suffix": " s"}, "len": 0.75,
                  "x": 0.25, "y": -0.02}],
        updatemenus=[{"type": "buttons", "direction": "left", "x": 0.0, "y": -0.02, "xanchor": "left",
                      "yanchor": "top", "showactive": False,
                      "buttons": [speed(0.25), speed(1.0), speed(4.0),
                                  {"label": "pause", "method": "animate", "args": [[None], pause]}]}],
        legend={"font": {"size": 9}},
    )  # fmt: skip
    for r, (*_s, axis) in enumerate(series, start=1):
        if axis:
            fig.update_yaxes(axis, row=r, col=2)


def _annotation(text: str, above: float) -> dict:
    """The readout, ``above`` px over the plots' top, at their right."""
    return {"text": text, "name": "cursor", "xref": "paper", "yref": "paper", "x": 1.0, "y": 1.0, "yshift": above,
            "yanchor": "bottom", "showarrow": False, "font": {"size": 11, "family": "monospace"},
            "xanchor": "right"}  # fmt: skip


def _title(lines: list[str], above: float) -> dict:
    """The page's title (the run; why it stopped), ``above`` px over the plots' top, from the left
    (an annotation: plotly's own title loses the first of several lines at the page's top)."""
    return {"text": "<br>".join(lines), "name": "title", "xref": "paper", "yref": "paper", "x": 0.0, "y": 1.0,
            "yshift": above, "yanchor": "bottom", "xanchor": "left", "align": "left", "showarrow": False,
            "font": {"size": 16}}  # fmt: skip


def _note(lines: list[str], above: float) -> dict:
    """The note on the log's non-finite rows, ``above`` px over the plots' top, from the left."""
    return {"text": "<br>".join(lines), "name": "note", "xref": "paper", "yref": "paper", "x": 0.0, "y": 1.0,
            "yshift": above, "yanchor": "bottom", "xanchor": "left", "align": "left", "showarrow": False,
            "font": {"size": 12, "color": "#b00020"}}  # fmt: skip


def viewer_html(log, **kwargs) -> str:
    """The replay as one self-contained HTML page (plotly.js inside: no network)."""
    import plotly.io as pio

    fig = viewer_figure(log, **kwargs)
    return pio.to_html(
        fig, include_plotlyjs=True, full_html=True, div_id="scara-viewer", auto_play=False, validate=False
    )


def export_html(log, path: str | Path, **kwargs) -> Path:
    """Write :func:`viewer_html` of ``log`` to ``path`` (atomically); returns the path."""
    path = Path(path)
    atomic_write_text(path, viewer_html(log, **kwargs))
    return path


class ViewerServer:
    """The replay page served over HTTP from a thread: on ``host`` (loopback unless asked
    otherwise; no authentication, so another host is the user's explicit choice) and ``port``
    (0: any free one). :attr:`url` to open; :meth:`stop` shuts it down and joins the thread."""

    def __init__(self, html: str, host: str = "127.0.0.1", port: int = 0):
        body = html.encode("utf-8")

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 - the standard library's name
                if self.path == "/favicon.ico":  # browsers ask for it: no icon, and no error
                    self.send_response(204)
                    self.end_headers()
                    return
                if self.path not in ("/", "/index.html"):
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):  # quiet: the command prints the URL once
                pass

        family = check_address(host, port)

        class Server(http.server.ThreadingHTTPServer):
            address_family = family

        try:
            self._httpd = Server((host.strip("[]"), port), Handler)
        except OSError as e:  # in use, or an address this machine does not have
            raise _cannot_bind(host, port, e) from None
        addr = self._httpd.server_address
        self.host, self.port = str(addr[0]), int(addr[1])
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="scara-mj view", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """Where the page is."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def stop(self) -> None:
        """Shut the server down, close its socket and join its thread."""
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=5.0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
