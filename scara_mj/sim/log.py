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

from ..atomic import atomic_write_bytes
from ..model.params import ScaraParams
from .errors import ControllerError

__all__ = ["SimLog", "LOG_ARRAYS", "read_npz", "Recorder", "compute_metrics", "overshoot", "motor_metrics"]


LOG_ARRAYS = ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tool", "saturated")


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
        with np.load(path, allow_pickle=False) as z:
            if not hasattr(z, "files"):
                raise ValueError("it holds a single array, not an archive of arrays")
            arrays = {k: z[k] for k in z.files}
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

    def save_npz(self, path) -> Path:
        """Save the log as a compressed NumPy archive (atomically); :meth:`load_npz` reads it."""
        arrays = {k: getattr(self, k) for k in LOG_ARRAYS}
        for k, v in self.diagnostics.items():
            arrays[f"diag_{k}"] = v
        if self.qpos_full is not None:
            arrays["qpos_full"] = self.qpos_full
        arrays["meta_json"] = np.array(json.dumps({"meta": self.meta, "events": self.events}, default=float))
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load_npz(cls, path) -> SimLog:
        """The log saved at ``path`` by :meth:`save_npz`; a file that is not one is a one-line
        ValueError naming it and what is wrong (missing, a folder, truncated, not an .npz
        archive, arrays missing or of different lengths)."""
        z = read_npz(path, required=(*LOG_ARRAYS, "meta_json"), what="a scara-mj log (saved by SimLog.save_npz)")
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
        n = len(log.t)
        bad = [k for k in LOG_ARRAYS if len(getattr(log, k)) != n]
        if bad:
            raise ValueError(f"log {str(path)!r} is inconsistent: {', '.join(bad)} have not {n} rows like t")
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
    """Preallocated log arrays, one row per control step; rows 0 .. n-1 are filled."""

    def __init__(self, n_steps: int, dt: float, keep_qpos: bool, nq: int):
        self.n = 0
        self.dt = dt
        self.t = np.arange(n_steps) * dt
        for k in ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tool"):
            setattr(self, k, np.zeros((n_steps, 3)))
        self.saturated = np.zeros(n_steps, dtype=bool)
        self.qpos = np.zeros((n_steps, nq)) if keep_qpos else None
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
        if self.qpos is not None:
            qp = np.zeros((n_steps, self.qpos.shape[1]))
            qp[:old] = self.qpos
            self.qpos = qp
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
            raise ControllerError(
                f"controller {label!r}: diagnostics() failed at t = {t:.4f} s: "
                f"{type(e).__name__}: {' '.join(str(e).split())}"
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
        qpos = self.qpos[:n] if self.qpos is not None and n else None
        return SimLog(**arr, diagnostics=diag, qpos_full=qpos, events=list(events), meta=dict(meta))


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
