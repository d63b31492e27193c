"""The run log (:class:`SimLog`, one row per control step), its recorder and the metrics
computed from it."""

from __future__ import annotations

import csv
import io
import json
import math
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._deprecation import renamed
from ..atomic import atomic_write_bytes
from ..model.params import ScaraParams
from ..model.sampling import check_time_axis
from ..plugins import plugin_home, raised_at
from .errors import ControllerError

__all__ = [
    "SimLog",
    "LOG_ARRAYS",
    "LOG_COLUMNS",
    "read_npz",
    "check_log_arrays",
    "describe_rows",
    "Recorder",
    "compute_metrics",
    "overshoot",
    "motor_metrics",
]


LOG_ARRAYS = ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tool", "saturated")
#: The columns of each array of a log, one row per step (None: one value a row, shape (n,)).
LOG_COLUMNS: dict[str, int | None] = {k: 3 for k in LOG_ARRAYS} | {"t": None, "saturated": None}


def read_npz(path, *, required=(), what: str = "a log") -> dict[str, np.ndarray]:
    """Every array of the NumPy ``.npz`` archive at ``path``, read in full.

    The one reader of archives for every command (``render``, ``identify``, ``SimLog.load_npz``):
    a missing file, a folder, a truncated archive, a file that is not an ``.npz`` archive
    (pickled data is never loaded) or one without the ``required`` arrays is a one-line
    ValueError naming the file and ``what`` it should be."""
    path = Path(path)
    label = f"log {str(path)!r}"
    if not path.exists():
        raise ValueError(f"{label} does not exist")
    if path.is_dir():
        raise ValueError(f"{label} is a folder, not a file")
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):  # an .npy file, read whole and closed already
            raise _Refusal(f"{label}: a single NumPy array (.npy), not an .npz archive of a log")
        with z:
            arrays = {k: _array(z, k, label, what) for k in z.files}
    except _Refusal as e:
        raise ValueError(str(e)) from None
    except (zipfile.BadZipFile, EOFError, zlib.error):
        raise ValueError(f"{label} is not {what}: the archive is truncated or damaged") from None
    except (OSError, ValueError) as e:
        why = " ".join(str(e).split()) or type(e).__name__
        if "pickle" in why or "Cannot load file" in why or "Failed to interpret" in why:
            why = "not a NumPy .npz archive"
        raise ValueError(f"{label} is not {what}: {why}") from None
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ValueError(f"{label} is not {what}: arrays {', '.join(missing)} are missing")
    return arrays


class _Refusal(Exception):
    """An archive's array of Python objects, or a file that is no archive (its message is the
    one-line refusal)."""


def _array(z, key: str, label: str, what: str) -> np.ndarray:
    """Array ``key`` of the open archive ``z``; one of Python objects is refused by name
    (NumPy would have to unpickle it, which can run code)."""
    try:
        return z[key]
    except ValueError as e:
        if "allow_pickle" not in str(e):
            raise
        raise _Refusal(
            f"{label}: array {key!r} holds Python objects (dtype object); {what} holds only numeric "
            "arrays (objects are never unpickled: that can run code)"
        ) from None


def _expected_shape(key: str, n: int | str, a: np.ndarray) -> tuple | None:
    """The shape array ``key`` of an ``n``-row log must have (None: not an array of a log)."""
    if key in LOG_COLUMNS:
        cols = LOG_COLUMNS[key]
        return (n,) if cols is None else (n, cols)
    if key.startswith("diag_"):
        return (n,)
    if key == "qpos_full":  # the scene's coordinates: the arm's 3, then its world's
        return (n, a.shape[1] if a.ndim == 2 and a.shape[1] >= 3 else "m >= 3")
    return None


def check_log_arrays(arrays: Mapping[str, Any], where: str = "log", names=None) -> int:
    """Check the arrays of a log: each there, of numbers, of its shape, all with the rows of
    a finite time axis that increases at a constant rate (:func:`~scara_mj.model.sampling.check_time_axis`).

    The one check of a log for every reader (``SimLog.load_npz``, so ``view`` and ``render``;
    ``identify``; :meth:`SimLog.check` of a log in memory).

    Parameters
    ----------
    arrays : mapping of str to array_like
        The log's arrays by their name in ``log.npz``: ``t`` (n,) s; ``q``, ``qd``, ``q_ref``,
        ``qd_ref``, ``qdd_ref``, ``tau_cmd``, ``tau``, ``tool`` (n, 3); ``saturated`` (n,);
        ``diag_NAME`` (n,); ``qpos_full`` (n, m). Other names are not checked.
    where : str
        How the message names the log (e.g. ``"log 'runs/p/log.npz'"``).
    names : iterable of str, optional
        The arrays that must be there and are checked (default: every one ``arrays`` holds).

    Returns
    -------
    int
        n, the number of rows.

    Raises
    ------
    ValueError
        One line naming ``where``, the array, its shape or dtype and the expected one; or
        that the log has no rows.
    """
    names = list(arrays) if names is None else list(names)
    if "t" not in names:
        names.insert(0, "t")
    missing = [k for k in names if k not in arrays]
    if missing:
        shapes = ", ".join(
            f"{k!r} {_shape_text(_expected_shape(k, 'n', np.zeros(0)) or ('n', '...'))}" for k in missing
        )
        raise ValueError(f"{where}: no array {shapes}")
    t = np.asarray(arrays["t"])
    if t.ndim != 1:
        raise ValueError(f"{where}: array 't' has shape {t.shape}; expected (n,), one time per row (s)")
    n = len(t)
    for k in names:
        a = np.asarray(arrays[k])
        want = _expected_shape(k, n, a)
        if want is None:
            continue
        if a.dtype.kind not in "biuf":
            raise ValueError(
                f"{where}: array {k!r} holds {a.dtype} values; expected numbers, shape {_shape_text(want)}"
            )
        if a.shape != want:
            raise ValueError(
                f"{where}: array {k!r} has shape {a.shape}; expected {_shape_text(want)} "
                f"(a row for each of the {n} times in t{_columns_text(k)})"
            )
    if n == 0:  # nothing to show, render or fit (a reader would fail on row -1)
        raise ValueError(f"{where}: no rows")
    check_time_axis(t, where)
    return n


def _shape_text(shape) -> str:
    return "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


def _columns_text(key: str) -> str:
    if key == "tool":
        return ", 3 columns: x, y, z in m"
    if LOG_COLUMNS.get(key) == 3:
        return ", 3 columns: theta1, theta2, d3"
    if key == "qpos_full":
        return ", the scene's coordinates"
    return ""


def describe_rows(t, rows, most: int = 3) -> str:
    """Where the marked rows of a log are, in words: how many of all, and the first ``most``
    runs of consecutive rows by row number and time (e.g. ``"100 of 2500 rows: 100-199
    (t = 0.1000-0.1990 s)"``).

    Parameters
    ----------
    t : array_like, shape (n,)
        The log's times, s.
    rows : array_like of bool, shape (n,)
        The marked rows.
    most : int
        How many runs to name; the rest are counted.
    """
    t, rows = np.asarray(t, float), np.asarray(rows, bool)
    k = np.flatnonzero(rows)
    if k.size == 0:
        return f"0 of {len(t)} rows"
    breaks = np.flatnonzero(np.diff(k) > 1)
    starts, ends = np.r_[k[0], k[breaks + 1]], np.r_[k[breaks], k[-1]]
    spans = [
        f"{a} (t = {t[a]:.4f} s)" if a == b else f"{a}-{b} (t = {t[a]:.4f}-{t[b]:.4f} s)"
        for a, b in zip(starts[:most], ends[:most])
    ]
    more = f" and {len(starts) - most} more runs of rows" if len(starts) > most else ""
    return f"{k.size} of {len(t)} rows: {', '.join(spans)}{more}"


@dataclass
class SimLog:
    """Everything a run produced, one row per control step."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    tool: np.ndarray
    saturated: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    qpos_full: np.ndarray | None = None
    events: list[dict] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)
    #: The motor plant of a run with DC motors (its history; in memory only, not saved).
    motor_plant: Any = field(default=None, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def tool_yaw(self) -> np.ndarray:
        """Tool yaw theta1 + theta2 about the vertical, rad, wrapped to (-pi, pi] (the tool
        pose is ``tool`` (position) and this yaw; the tool z axis always points down)."""
        return np.remainder(self.q[:, 0] + self.q[:, 1] + np.pi, 2 * np.pi) - np.pi

    def arrays(self) -> dict[str, np.ndarray]:
        """The log's arrays by their name in ``log.npz`` (``diag_NAME``, ``qpos_full`` if recorded)."""
        arrays = {k: getattr(self, k) for k in LOG_ARRAYS}
        for k, v in self.diagnostics.items():
            arrays[f"diag_{k}"] = v
        if self.qpos_full is not None:
            arrays["qpos_full"] = self.qpos_full
        return arrays

    def check(self, where: str = "log") -> int:
        """Check the log's arrays as :meth:`load_npz` checks a file's (:func:`check_log_arrays`);
        returns its row count. Raises ValueError naming the array and the shape expected."""
        return check_log_arrays(self.arrays(), where)

    def nonfinite_rows(self, names=(*LOG_ARRAYS, "qpos_full")) -> tuple[np.ndarray, list[str]]:
        """The rows where an array of ``names`` holds NaN or an infinity (bool, shape (n,)),
        and those arrays' names. Diagnostics are not looked at (NaN there: not reported)."""
        bad = np.zeros(len(self.t), bool)
        which = []
        for k, a in self.arrays().items():
            if k in names and len(a):
                rows = ~np.isfinite(np.asarray(a, float).reshape(len(a), -1)).all(axis=1)
                if rows.any():
                    bad |= rows
                    which.append(k)
        return bad, which

    def save_npz(self, path) -> Path:
        """Save the log as a compressed NumPy archive (atomically); :meth:`load_npz` reads it."""
        arrays: dict[str, Any] = self.arrays()
        arrays["meta_json"] = np.array(json.dumps({"meta": self.meta, "events": self.events}, default=float))
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load_npz(cls, path) -> SimLog:
        """The log saved at ``path`` by :meth:`save_npz`; a file that is not one is a one-line
        ValueError naming it and what is wrong (missing, a folder, truncated, not an .npz
        archive, an array missing, of Python objects or text, of a shape other than its
        own, or a time axis that is not finite, increasing and evenly sampled:
        :func:`check_log_arrays`)."""
        z = read_npz(path, required=(*LOG_ARRAYS, "meta_json"), what="a scara-mj log (saved by SimLog.save_npz)")
        check_log_arrays(z, f"log {str(path)!r}")
        try:
            extra = json.loads(str(z["meta_json"]))
            log = cls(
                **{k: z[k] for k in LOG_ARRAYS},
                diagnostics={k[5:]: z[k] for k in z if k.startswith("diag_")},
                qpos_full=z.get("qpos_full"),
                events=extra["events"],
                meta=extra["meta"],
            )
        except (KeyError, TypeError, json.JSONDecodeError) as e:
            raise ValueError(
                f"log {str(path)!r} is not a scara-mj log (saved by SimLog.save_npz): its meta_json "
                f"is not the one save_npz writes ({type(e).__name__}: {e})"
            ) from None
        return log

    def save_csv(self, path) -> Path:
        """Save the log as CSV, one row per step (atomically): t, q, qd, references, forces, tool,
        saturated, diagnostics."""
        buf = io.StringIO()
        w = csv.writer(buf)
        cols = ["t"]
        for name in ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau"):
            cols += [f"{name}{i + 1}" for i in range(3)]
        cols += ["tool_x", "tool_y", "tool_z", "tool_yaw", "saturated"] + list(self.diagnostics)
        w.writerow(cols)
        yaw = self.tool_yaw
        for k in range(len(self.t)):
            row = [self.t[k]]
            for name in ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau"):
                row += list(getattr(self, name)[k])
            row += (
                list(self.tool[k]) + [float(yaw[k]), int(self.saturated[k])] + [v[k] for v in self.diagnostics.values()]
            )
            w.writerow([f"{x:.12g}" if isinstance(x, float) else x for x in row])
        return atomic_write_bytes(path, buf.getvalue().encode())


class Recorder:
    """Preallocated log arrays, one row per control step; rows 0 .. n-1 are filled
    (``qpos_full`` (n_steps, nq): every position of the scene, when ``keep_qpos_full``)."""

    def __init__(self, n_steps: int, dt: float, keep_qpos_full: bool, nq: int):
        self.n = 0
        self.dt = dt
        self.t = np.arange(n_steps) * dt
        for k in ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tool"):
            setattr(self, k, np.zeros((n_steps, 3)))
        self.saturated = np.zeros(n_steps, dtype=bool)
        self.qpos_full = np.zeros((n_steps, nq)) if keep_qpos_full else None
        self.diag: dict[str, np.ndarray] = {}
        self.diag_block = np.zeros((0, 0))

    def grow(self, n_steps: int) -> None:
        """Room for ``n_steps`` rows (a run stepped past its planned duration)."""
        old = len(self.t)
        if n_steps <= old:
            return
        dt = self.t[1] - self.t[0] if old > 1 else self.dt
        self.t = np.arange(n_steps) * dt
        for k in ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tool"):
            a = np.zeros((n_steps, 3))
            a[:old] = getattr(self, k)
            setattr(self, k, a)
        sat = np.zeros(n_steps, dtype=bool)
        sat[:old] = self.saturated
        self.saturated = sat
        if self.qpos_full is not None:
            qp = np.zeros((n_steps, self.qpos_full.shape[1]))
            qp[:old] = self.qpos_full
            self.qpos_full = qp
        for name, v in list(self.diag.items()):
            col = np.full(n_steps, math.nan)
            col[:old] = v
            self.diag[name] = col
        self.diag_block = np.zeros((0, 0))

    def record_diagnostics(self, k: int, controller, label: str) -> None:
        """Row k of the controller's ``diagnostics()``: each a name and one number. Anything
        else (an array, a string, a raising ``diagnostics()``) stops the run with a
        :class:`~scara_mj.sim.errors.ControllerError` naming the controller and the key."""
        t = float(self.t[k]) if k < len(self.t) else k * self.dt
        try:
            values = controller.diagnostics()
        except Exception as e:  # noqa: BLE001 - a user's controller: one line, the log kept
            where = raised_at(e, [plugin_home(getattr(controller, "wrapped", controller))])
            raise ControllerError(
                f"controller {label!r}: diagnostics() failed at t = {t:.4f} s: "
                f"{type(e).__name__}: {' '.join(str(e).split())}{where}"
            ) from e
        if not values:
            return
        if not isinstance(values, Mapping):
            raise ControllerError(
                f"controller {label!r}: diagnostics() returned {type(values).__name__} at "
                f"t = {t:.4f} s; expected a dict of name: number"
            )
        for name, v in values.items():
            if not isinstance(name, str) or not name.isidentifier():
                raise ControllerError(
                    f"controller {label!r}: diagnostic name {name!r}: use letters, digits and _ "
                    "(it becomes a column of log.csv and an array diag_NAME of log.npz)"
                )
            if isinstance(v, (str, bytes)) or np.ndim(v) != 0:
                raise ControllerError(
                    f"controller {label!r}: diagnostic {name!r} = {v!r} at t = {t:.4f} s: "
                    f"expected one number per step (log an array as several names)"
                )
            try:
                x = float(v)
            except (TypeError, ValueError):
                raise ControllerError(
                    f"controller {label!r}: diagnostic {name!r} = {v!r} at t = {t:.4f} s: expected a number"
                ) from None
            self.diag_column(name)[k] = x

    def diag_column(self, name: str) -> np.ndarray:
        """The column of diagnostic ``name`` (made, NaN-filled, on first use)."""
        if name not in self.diag:
            self.diag[name] = np.full(len(self.t), math.nan)
        return self.diag[name]

    def use_diag_block(self, names) -> np.ndarray:
        """(n_steps, len(names)) array whose columns are the named diagnostics (the
        compiled loop writes the block, Python steps the columns: the same memory)."""
        names = tuple(names)
        if not names:
            return np.zeros((0, 0))
        if self.diag_block.shape[1:] != (len(names),) or tuple(self.diag) != names:
            block = np.full((len(self.t), len(names)), math.nan)
            for i, nm in enumerate(names):
                if nm in self.diag:
                    block[:, i] = self.diag[nm]
                self.diag[nm] = block[:, i]
            self.diag_block = block
        return self.diag_block

    def finish(self, meta, events) -> SimLog:
        """The rows filled so far as a :class:`SimLog` with ``meta`` and ``events``."""
        n = self.n
        arr = {k: getattr(self, k)[:n] for k in LOG_ARRAYS}
        diag = {k: np.ascontiguousarray(v[:n]) for k, v in self.diag.items()}
        qpos = self.qpos_full[:n] if self.qpos_full is not None and n else None
        return SimLog(**arr, diagnostics=diag, qpos_full=qpos, events=list(events), meta=dict(meta))

    @property
    def qpos(self) -> np.ndarray | None:
        """Deprecated spelling of ``qpos_full`` (until the next release)."""
        renamed("Recorder.qpos", "Recorder.qpos_full")
        return self.qpos_full


def overshoot(q, q_ref, q_end, band) -> tuple[list[float | None], list[str | None]]:
    """Per joint, how far the motion went past the end of its move, in % of the move, where
    that means something: the joint moves from ``q[0]`` to ``q_end`` by more than its
    settling ``band``, and its reference is one move between them (a step, or a
    point-to-point move: it never turns back nor passes either end by more than ``band``).
    Elsewhere (a joint at rest, a pick-and-place plan going out and back) the overshoot is
    None and the second list says why.

    Parameters
    ----------
    q, q_ref : (n, 3) array
        The motion and its reference (rad, rad, m).
    q_end : (3,) array
        Where the move ends (the plan's end point).
    band : (3,) array
        The settling band (rad, rad, m): smaller moves and excursions do not count.

    Returns
    -------
    (percent, reason) : two lists of 3
        ``percent[j]``: 100 max(0, max_t s (q_j(t) - q_end_j)) / abs(q_end_j - q_j(0)), s the
        sign of the move, or None; ``reason[j]``: None, or why there is no overshoot.
    """
    q, q_ref = np.asarray(q, float), np.asarray(q_ref, float)
    q_end, band = np.asarray(q_end, float), np.asarray(band, float)
    percent: list[float | None] = []
    reason: list[str | None] = []
    for j, unit in enumerate(("rad", "rad", "m")):
        a, b = float(q[0, j]), float(q_end[j])
        amp = abs(b - a)
        if not amp > band[j]:
            percent.append(None)
            reason.append(f"no move: start and end differ by {amp:.3g} {unit}, within the settling band {band[j]:g}")
            continue
        sign = math.copysign(1.0, b - a)
        progress = sign * (q_ref[:, j] - a)  # 0 at the start, amp at the end
        back = np.maximum.accumulate(progress) - progress
        if progress.min() < -band[j] or progress.max() > amp + band[j] or back.max() > band[j]:
            percent.append(None)
            reason.append("the reference is not one move from start to end (it turns back or passes an end)")
            continue
        percent.append(float(max(0.0, float((sign * (q[:, j] - b)).max())) / amp * 100.0))
        reason.append(None)
    return percent, reason


def compute_metrics(log: SimLog, params: ScaraParams, band=(1e-3, 1e-3, 1e-3)) -> dict[str, Any]:
    """Tracking and effort metrics of a run.

    Per joint: RMS and max ``|q - q_ref|``, final error, settling time (first time after which
    ``|q - q_ref|`` stays within ``band``), overshoot (:func:`overshoot`: of a step or a
    point-to-point move only), peak and RMS force; and in all: energy used (integral of
    sum ``|tau_i qd_i|`` dt, J), the fraction of steps with a saturated command.
    """
    band = np.asarray(band, float)
    e = log.q - log.q_ref
    dt = float(log.t[1] - log.t[0]) if len(log.t) > 1 else 0.0
    out: dict[str, Any] = {"joints": ["theta1", "theta2", "d3"], "units": ["rad", "rad", "m"]}
    out["rms_error_rad_rad_m"] = np.sqrt(np.mean(e**2, axis=0)).tolist()
    out["max_error_rad_rad_m"] = np.max(np.abs(e), axis=0).tolist()
    # Against the plan's end point (meta "q_end"), not the reference at the last step: a run
    # that stopped before its plan ended has not arrived, whatever it tracked until then.
    q_end = np.asarray(log.meta.get("q_end", log.q_ref[-1]), float)
    out["final_error_rad_rad_m"] = np.abs(log.q[-1] - q_end).tolist()
    if "plan_duration" in log.meta and len(log.t):
        out["plan_duration_s"] = float(log.meta["plan_duration"])
        out["stopped_before_plan_end"] = bool(log.t[-1] + dt < log.meta["plan_duration"] - 1e-9)
    settle = []
    for j in range(3):
        outside = np.nonzero(np.abs(e[:, j]) > band[j])[0]
        if outside.size == 0:
            settle.append(0.0)
        elif outside[-1] == len(e) - 1:
            settle.append(math.inf)
        else:
            settle.append(float(log.t[outside[-1] + 1]))
    out["settling_time_s"] = settle
    out["settling_band_rad_rad_m"] = band.tolist()
    out["overshoot_percent"], out["overshoot_null_reason"] = overshoot(log.q, log.q_ref, q_end, band)
    out["peak_force_Nm_Nm_N"] = np.max(np.abs(log.tau), axis=0).tolist()
    out["rms_force_Nm_Nm_N"] = np.sqrt(np.mean(log.tau**2, axis=0)).tolist()
    out["force_limits_Nm_Nm_N"] = list(params.force_limits)
    out["energy_used_J"] = float(np.sum(np.abs(log.tau * log.qd)) * dt)
    out["saturated_fraction"] = float(np.mean(log.saturated)) if len(log.saturated) else 0.0
    out["duration_s"] = float(log.t[-1] + dt) if len(log.t) else 0.0
    if "wall_time" in log.meta:
        out["wall_time_s"] = log.meta["wall_time"]
    for key in ("real_time_factor", "controller", "plant"):
        if key in log.meta:
            out[key] = log.meta[key]
    for k, v in log.diagnostics.items():
        if len(v):
            out[f"diag_{k}_final"] = float(v[-1])
    return out


def motor_metrics(plant, dt: float) -> dict:
    """Peak ``|V|``, ``|i|``, ``|tau|``, electrical power and energy per joint along the run of a
    :class:`~scara_mj.sim.plants.MotorPlant` (its ``history``), control period ``dt`` s."""
    H = {k: np.array(v) for k, v in plant.history.items()}
    return {
        "peak_voltage_V": np.abs(H["voltage"]).max(axis=0).tolist(),
        "peak_current_A": np.abs(H["current"]).max(axis=0).tolist(),
        "rms_current_A": np.sqrt(np.mean(H["current"] ** 2, axis=0)).tolist(),
        "peak_motor_force": np.abs(H["torque"]).max(axis=0).tolist(),
        "peak_power_W": np.abs(H["power"]).max(axis=0).tolist(),
        "electrical_energy_J": (np.sum(np.abs(H["power"]), axis=0) * dt).tolist(),
        "voltage_limit_V": plant.V_max.tolist(),
        "current_limit_A": plant.I_max.tolist(),
    }
