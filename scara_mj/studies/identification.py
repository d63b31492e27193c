"""``scara-mj identify``: from a robot's log to a parameter file, a report and a check.

A log is a ``log.npz`` of this package (arrays ``t``, ``q``, ``tau``) or a CSV file with the
columns ``t, q1, q2, q3, tau1, tau2, tau3`` (s; rad, rad, m; N m, N m, N), one row per
control step, the forces as applied (held until the next row) unless ``hold="sample"``.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_json, atomic_write_text
from ..model.identify import (
    check_option,
    emulate_sensors,
    identify,
    make_consistent,
    prepare,
    sampling_rate,
    slow_rows,
    to_params,
)
from ..model.params import ScaraParams, load_params, params_toml, preset
from ..model.regressor import has_off_axis, inverse_dynamics_many
from ..outputs.plots import fig_identification
from ..sim.log import check_log_arrays, read_npz

__all__ = ["read_log", "identify_log", "check_prediction", "closed_loop_tracking", "robot_with_friction"]

_COLUMNS = ("t", "q1", "q2", "q3", "tau1", "tau2", "tau3")


def read_log(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, tau) of a log file; a file that is not a 3-joint SCARA log, or has a non-finite
    sample, is one line naming the file and what is wrong."""
    t, q, tau, _ = _read_log(path)
    return t, q, tau


def _read_log(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """(t, q, tau, written_by_scara_mj)."""
    path = Path(path)
    what = (
        "identify reads logs of the 3-joint SCARA: t, q (theta1, theta2 rad, d3 m) and tau (N m, N m, N); "
        "a log of another robot?"
    )
    ours = False
    if path.suffix == ".npz":
        z = read_npz(path, what="a log with arrays t, q and tau")
        missing = [k for k in ("t", "q", "tau") if k not in z]
        if missing:
            raise ValueError(f"log {str(path)!r}: no array(s) {', '.join(missing)}: {what}")
        check_log_arrays(z, f"log {str(path)!r}", ("t", "q", "tau"))
        t, q, tau = (np.asarray(z[k], float) for k in ("t", "q", "tau"))
        ours = "meta_json" in z
    elif not path.is_file():
        raise ValueError(f"log {str(path)!r} does not exist or is not a file")
    else:
        t, q, tau = _read_csv(path, what)
        check_log_arrays({"t": t, "q": q, "tau": tau}, f"log {str(path)!r}")
    finite = np.isfinite(t) & np.isfinite(q).all(1) & np.isfinite(tau).all(1)
    if not finite.all():
        k = int(np.argmax(~finite))
        cols = [
            name
            for name, ok in (
                ("t", np.isfinite(t[k])),
                ("q", np.isfinite(q[k]).all()),
                ("tau", np.isfinite(tau[k]).all()),
            )
            if not ok
        ]
        raise ValueError(
            f"log {str(path)!r}: non-finite {' and '.join(cols)} at row {k} (t = {t[k]:g} s) and "
            f"{int((~finite).sum()) - 1} more row(s); remove or fill them first"
        )
    return t, q, tau, ours


def _read_csv(path: Path, what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None:
                raise ValueError(f"log {str(path)!r}: empty file")
            missing = [c for c in _COLUMNS if c not in header]
            extra = [c for c in header if re.fullmatch(r"(q|tau)\d+", c) and int(re.sub(r"\D", "", c)) > 3]
            if extra:
                raise ValueError(f"log {str(path)!r}: columns {', '.join(extra)}: more than 3 joints: {what}")
            if missing:
                raise ValueError(f"log {str(path)!r}: no column(s) {', '.join(missing)}: {what}")
            cols = [header.index(c) for c in _COLUMNS]
            rows = [[float(r[c]) for c in cols] for r in reader if r]
    except UnicodeDecodeError:
        raise ValueError(f"log {str(path)!r}: not a text (CSV) file; give a .npz or .csv log") from None
    except (IndexError, ValueError) as e:
        if str(e).startswith("log "):
            raise
        raise ValueError(f"log {str(path)!r}: a row is not numbers ({' '.join(str(e).split())})") from None
    data = np.array(rows, float).reshape(-1, 7)
    return data[:, 0], data[:, 1:4], data[:, 4:7]


def _check_hold(path, ours: bool, hold: str) -> None:
    if ours and hold == "sample":
        raise ValueError(
            f"--hold sample: log {str(path)!r} was written by scara-mj, whose forces are held over each "
            f"control period (as a drive applies them): identify it with --hold zoh (the default); "
            f"'sample' is for logs whose forces were sampled, not held"
        )


def _prior(spec: str | None) -> tuple[ScaraParams, str]:
    """The prior parameters and how the report names them (a preset's name, or the file)."""
    if spec is None:
        return preset("paper"), "paper"
    if spec.endswith(".toml") or Path(spec).exists():
        return load_params(spec), str(spec)
    return preset(spec), spec


def check_prediction(
    params: ScaraParams,
    t,
    q,
    tau,
    *,
    cutoff_hz: float = 20.0,
    hold: str = "zoh",
    slow_fraction: float = 0.1,
    slow_window_s: float | None = None,
) -> dict:
    """Forces a parameter set predicts on a logged motion against the logged forces (both
    through the identification's filtering): per-joint RMS of the difference, absolute and
    relative to the RMS force, and the arrays (for a figure).

    The RMS errors are over the samples where the joint moves (away from velocity reversal
    and rest, as :func:`scara_mj.model.identify.slow_rows` with ``slow_fraction`` and
    ``slow_window_s``, default 2 / cutoff_hz): there no sign(qd) friction law predicts the
    force (a resting joint's dry friction can be anything up to its level). The samples near
    reversal have their own RMS error (``near_reversal_rms_error_Nm_Nm_N``) and share
    (``near_reversal_share``); ``all_samples_relative_rms_error`` counts every sample."""
    check_option("cutoff_hz", cutoff_hz, fs=sampling_rate(t))
    check_option("hold", hold)
    check_option("slow_fraction", slow_fraction)
    if slow_window_s is not None:
        check_option("slow_window_s", slow_window_s)
    ts, qf, qd, qdd, measured = prepare(t, q, tau, cutoff_hz=cutoff_hz, decimate=1, hold=hold)
    predicted = inverse_dynamics_many(params, qf, qd, qdd)
    window = 2.0 / cutoff_hz if slow_window_s is None else slow_window_s
    near = slow_rows(qd, float(ts[1] - ts[0]), slow_fraction, window)
    diff2 = (predicted - measured) ** 2
    err = np.array([np.sqrt(np.mean(diff2[~near[:, j], j])) if (~near[:, j]).any() else np.nan for j in range(3)])
    err_near = np.array([np.sqrt(np.mean(diff2[near[:, j], j])) if near[:, j].any() else 0.0 for j in range(3)])
    rms = np.sqrt(np.mean(measured**2, axis=0))
    return {
        "rms_error_Nm_Nm_N": err.tolist(),
        "rms_force_Nm_Nm_N": rms.tolist(),
        "relative_rms_error": (err / np.maximum(rms, 1e-300)).tolist(),
        "near_reversal_rms_error_Nm_Nm_N": err_near.tolist(),
        "near_reversal_share": near.mean(axis=0).tolist(),
        "all_samples_relative_rms_error": (np.sqrt(np.mean(diff2, axis=0)) / np.maximum(rms, 1e-300)).tolist(),
        "t": ts,
        "measured": measured,
        "predicted": predicted,
    }


def _uncertainty_text(ident) -> str:
    """How the standard deviations of ``ident`` may be read, in one sentence."""
    d = ident.diagnostics
    left = [f"joint {j + 1} ({share:.0%} of its rows)" for j, share in enumerate(d.excluded_share) if share > 0]
    out = (
        "std: the larger of Newey-West (robust to a residual whose spread varies and that is correlated "
        "in time) and the classical sigma^2 (A'A)^-1; "
        + (f"rows near velocity reversal left out for {', '.join(left)}; " if left else "")
    )
    if d.calibrated:
        return out + "the residual is noise on every joint: the standard deviations are calibrated"
    return (
        out + "NOT CALIBRATED: the residual is not noise (see findings): the model lacks a force this robot "
        "has; read the standard deviations as lower bounds"
    )


def _check_section(params, p0, check, checked, emulate, figure, cutoff_hz, hold) -> dict:
    """The report's ``check``: the identified model's forces on the second log (and its figure)."""
    tc, qc, tauc, _ = checked
    if emulate is not None:
        qc, tauc = emulate_sensors(p0, qc, tauc, **{**emulate, "seed": emulate.get("seed", 0) + 1})
    c = check_prediction(params, tc, qc, tauc, cutoff_hz=cutoff_hz, hold=hold)
    out = {
        "log": str(check),
        **{
            k: c[k]
            for k in (
                "rms_error_Nm_Nm_N",
                "rms_force_Nm_Nm_N",
                "relative_rms_error",
                "near_reversal_rms_error_Nm_Nm_N",
                "near_reversal_share",
                "all_samples_relative_rms_error",
            )
        },
    }
    if figure is not None:
        fig_identification(
            c["t"],
            c["measured"],
            c["predicted"],
            figure,
            title=f"forces of {Path(check).parent.name}/{Path(check).name}: logged vs predicted by the "
            "identified model",
        )
    return out


_EMULATE_KEYS = ("encoder_bits", "quill_step", "force_noise", "seed")


def _check_emulate(emulate) -> None:
    """``emulate``: None or keywords of :func:`~scara_mj.model.identify.emulate_sensors`, each
    in its range."""
    if emulate is None:
        return
    if not isinstance(emulate, dict):
        raise ValueError(f"emulate = {emulate!r}: expected None or a dict of {', '.join(_EMULATE_KEYS)}")
    unknown = sorted(set(emulate) - set(_EMULATE_KEYS))
    if unknown:
        raise ValueError(
            f"emulate: unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(_EMULATE_KEYS)}"
        )
    for k, v in emulate.items():
        check_option(k, v)


def identify_log(
    log: str | Path,
    out: str | Path,
    *,
    prior: str | None = None,
    report: str | Path | None = None,
    check: str | Path | None = None,
    figure: str | Path | None = None,
    cutoff_hz: float = 20.0,
    hold: str = "zoh",
    emulate: dict | None = None,
    reversals: str = "auto",
) -> dict:
    """Identify the model from ``log`` and write the parameter file ``out`` (and the JSON
    ``report``; with ``check``, a second log the model predicts, and the ``figure`` of it).
    ``emulate``: keywords of :func:`scara_mj.model.identify.emulate_sensors` applied to the
    log first (for simulated logs, whose positions and forces are exact). ``reversals``: as
    :func:`scara_mj.model.identify.identify` (rows near velocity reversal left out when dry
    friction there is not sign(qd): "auto", "exclude", "keep").

    The report's ``diagnostics`` say whether the fit's residual is noise (``calibrated``) and
    otherwise name the joint and the region (``findings``); its ``uncertainty`` line says
    how the standard deviations may be read.

    Every option is checked before the work (:func:`scara_mj.model.identify.check_option`:
    an :class:`~scara_mj.model.identify.OptionError` naming it and its range; ``cutoff_hz``
    also below the Nyquist frequency of each log)."""
    check_option("hold", hold)
    check_option("reversals", reversals)
    _check_emulate(emulate)
    p0, prior_label = _prior(prior)
    t, q, tau, ours = _read_log(log)
    check_option("cutoff_hz", cutoff_hz, fs=sampling_rate(t), log=f"log {str(log)!r}")
    _check_hold(log, ours, hold)
    checked = None
    if check is not None:
        checked = _read_log(check)  # refused before the work, not after it
        check_option("cutoff_hz", cutoff_hz, fs=sampling_rate(checked[0]), log=f"log {str(check)!r}")
        _check_hold(check, checked[3], hold)
    if emulate is not None:
        q, tau = emulate_sensors(p0, q, tau, **emulate)
    # a prior with centres of mass off the links' axes (an imported robot): fit their columns too
    off_axis = has_off_axis(p0)
    plain = identify(t, q, tau, p0.gravity, cutoff_hz=cutoff_hz, hold=hold, reversals=reversals, off_axis=off_axis)
    ident = make_consistent(plain, p0)
    params = to_params(ident, p0, name="identified")
    classical = plain.std_classical if plain.std_classical is not None else plain.std
    result = {
        "log": str(log),
        "prior": prior_label,
        "samples_per_joint": ident.samples,
        "condition": ident.condition,
        "cutoff_hz": cutoff_hz,
        "hold": hold,
        "emulated_sensors": emulate,
        "reversals": reversals,
        "residual_rms_Nm_Nm_N": ident.residual_rms.tolist(),
        "constrained": list(ident.constrained),
        "uncertainty": _uncertainty_text(plain),
        "diagnostics": plain.diagnostics.to_dict() if plain.diagnostics is not None else None,
        "base_parameters": [
            {
                "name": n,
                "estimate": float(e),
                "std": float(s),
                "std_classical": float(sc),
                "plain_estimate": float(e0),
            }
            for n, e, s, sc, e0 in zip(ident.names, ident.estimate, ident.std, classical, plain.estimate)
        ],
        "params_file": str(out),
        "params": params.to_dict(),
    }
    if check is not None and checked is not None:
        result["check"] = _check_section(params, p0, check, checked, emulate, figure, cutoff_hz, hold)
    header = (
        f"identified by scara-mj identify from {log} (prior: {result['prior']})\n"
        f"condition {ident.condition:.3g}, residual RMS {', '.join(f'{x:.3g}' for x in ident.residual_rms)}"
    )
    atomic_write_text(out, params_toml(params, header))
    if report is not None:
        atomic_write_json(report, result)
    return result


def closed_loop_tracking(sc, truth: ScaraParams, models: dict[str, ScaraParams], **options) -> dict[str, dict]:
    """How the scenario ``sc``'s controller tracks on the robot ``truth`` when its model
    (and the plan's) is each of ``models`` (name -> parameters; e.g. the truth itself, the
    identified model, the prior): name -> RMS, largest and final tracking error per joint
    (rad, rad, m) and the peak forces. ``options``: of :func:`scara_mj.sim.scenario.running.run`."""
    from ..sim.log import compute_metrics
    from ..sim.scenario import run

    out = {}
    for name, model in models.items():
        log = run(sc.with_params(model).with_plant(truth), **options)
        m = compute_metrics(log, truth)
        out[name] = {
            k: m[k]
            for k in ("rms_error_rad_rad_m", "max_error_rad_rad_m", "final_error_rad_rad_m", "peak_force_Nm_Nm_N")
        }
    return out


def robot_with_friction(kind: str = "paper") -> ScaraParams:
    """A robot unlike any preset, to identify from a simulated log: the ``kind`` preset
    ("paper" or "industrial") with a heavier quill, link 2 heavier with its COM moved, other
    link inertias, viscous damping, armature and Coulomb friction (MuJoCo ``frictionloss``) on
    every joint. Its excitation scenario: ``excitation`` (paper) or ``excitation_industrial``."""
    if kind == "paper":
        p = preset("paper")
        return p.replace(
            quill_mass=0.21,
            link2_mass=0.31,
            link2_com=0.42,
            link2_inertia=p.link2_inertia * 1.3,
            link1_inertia=p.link1_inertia * 0.8,
            damping=(0.02, 0.015, 0.4),
            armature=(0.002, 0.001, 0.05),
            frictionloss=(0.08, 0.05, 0.6),
            name="paper-class robot with friction",
        )
    if kind == "industrial":
        p = preset("industrial")
        return p.replace(
            quill_mass=0.62,
            link2_mass=1.8,
            link2_com=0.33,
            link2_inertia=p.link2_inertia * 1.25,
            link1_inertia=p.link1_inertia * 1.2,
            damping=(0.35, 0.28, 3.5),
            armature=(0.01, 0.004, 0.3),
            frictionloss=(0.6, 0.3, 4.0),
            name="industrial-class robot with friction",
        )
    raise ValueError(f"kind = {kind!r}: choose 'paper' or 'industrial'")
