"""Cross-validation of the closed-form model against MuJoCo.

For each sampled state (q inside the joint ranges, qd, qdd, tau random) the analytic
quantities are compared with MuJoCo's own:

=============  =====================================  ==============================
quantity       analytic                               MuJoCo
=============  =====================================  ==============================
M              ``mass_matrix``                        ``mj_fullM``
bias           ``bias_force`` (C qd + G)              ``qfrc_bias``
passive        ``passive_force``                      ``qfrc_passive``
inverse        ``inverse_dynamics``                   ``mj_inverse`` -> ``qfrc_inverse``
forward        ``forward_dynamics``                   ``mj_forward`` -> ``qacc``
FK             ``forward_kinematics``                 ``site_xpos``, ``site_xmat``
Jacobian       ``jacobian``                           ``mj_jacSite``
energy         ``potential_energy``, ``kinetic_...``  ``energy`` (flag enabled)
=============  =====================================  ==============================

Error norm: relative error ``||a - b|| / ||b||`` with the 2-norm for vectors and the
Frobenius norm for matrices (for FK, the 4x4 pose's Frobenius norm); for the energy, the
denominator is ``max(|V| + |T|, E0)`` with ``E0 = |g| sum(m) (L1 + L2 + d1 + L3)``, the
scale of the potential over the workspace, since V alone may cross zero. A quantity
passes when its largest relative error over all samples is <= ``tol`` (default 1e-9).
MuJoCo's Coulomb friction (``frictionloss``, a constraint force) is switched off for the
comparison: the analytic model has no such term.

:func:`compare_with_source` checks the parameters imported from a robot description
(:func:`scara_mj.model.importer.import_robot`) against the original file, loaded by Pinocchio
(a URDF) or MuJoCo (an MJCF).
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from . import dynamics as dyn
from . import kinematics as kin
from .params import ScaraParams, random_params

__all__ = [
    "QUANTITIES",
    "ValidationReport",
    "cross_validate",
    "check_tolerance",
    "sample_state",
    "compare_with_source",
]

QUANTITIES = ("M", "bias", "passive", "inverse", "forward", "FK", "Jacobian", "energy")


@dataclass
class ValidationReport:
    """The cross-validation of the analytic model against MuJoCo: worst relative error per quantity and the
    verdict."""

    tol: float
    samples: int = 0
    param_sets: int = 0
    max_abs: dict[str, float] = field(default_factory=lambda: {q: 0.0 for q in QUANTITIES})
    max_rel: dict[str, float] = field(default_factory=lambda: {q: 0.0 for q in QUANTITIES})
    seconds: float = 0.0

    @property
    def passed(self) -> dict[str, bool]:
        return {q: bool(self.max_rel[q] <= self.tol) for q in QUANTITIES}

    @property
    def ok(self) -> bool:
        return all(self.passed.values())

    def table(self) -> str:
        """The report as the table ``scara-mj validate`` prints."""
        lines = [f"{'quantity':<10} {'max abs err':>12} {'max rel err':>12}  result (tol {self.tol:.0e})", "-" * 52]
        for q in QUANTITIES:
            lines.append(
                f"{q:<10} {self.max_abs[q]:12.3e} {self.max_rel[q]:12.3e}  {'PASS' if self.passed[q] else 'FAIL'}"
            )
        lines.append(
            f"{self.samples} states over {self.param_sets} parameter set(s) in "
            f"{self.seconds:.2f} s: {'PASS' if self.ok else 'FAIL'}"
        )
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """The report as JSON-ready data."""
        return {
            "tol": self.tol,
            "samples": self.samples,
            "param_sets": self.param_sets,
            "seconds": self.seconds,
            "ok": self.ok,
            "quantities": {
                q: {"max_abs": self.max_abs[q], "max_rel": self.max_rel[q], "pass": self.passed[q]} for q in QUANTITIES
            },
        }


def sample_state(p: ScaraParams, rng: np.random.Generator, margin: float = 1e-3):
    """Random (q, qd, qdd, tau) with q strictly inside the joint ranges (no limit forces)."""
    span = p.upper - p.lower
    q = rng.uniform(p.lower + margin * span, p.upper - margin * span)
    qd = rng.uniform(-3.0, 3.0, 3) * np.array([1.0, 1.0, 0.3])
    qdd = rng.uniform(-20.0, 20.0, 3) * np.array([1.0, 1.0, 0.3])
    tau = rng.uniform(-1.0, 1.0, 3) * np.asarray(p.force_limits)
    return q, qd, qdd, tau


def _rel(a, b) -> tuple[float, float]:
    err = float(np.linalg.norm(np.asarray(a) - np.asarray(b)))
    ref = float(np.linalg.norm(b))
    if err == 0.0:
        return 0.0, 0.0
    return err, (err / ref if ref > 0.0 else math.inf)


def _check_params(p: ScaraParams, n: int, rng: np.random.Generator, rep: ValidationReport) -> None:
    import mujoco

    from .mjcf import build_model

    m = build_model(p)
    # Coulomb friction (frictionloss) is a constraint force in MuJoCo, not a smooth one: the
    # analytic model leaves it out (the regressor carries it as Fc sign(qd)), so the smooth
    # dynamics are compared with it switched off.
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS)
    d = mujoco.MjData(m)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool")
    Mmj = np.zeros((3, 3))
    jp, jr = np.zeros((3, 3)), np.zeros((3, 3))
    E0: float = float(
        np.linalg.norm(p.gravity)
        * (p.link1_mass + p.link2_mass + p.quill_mass + p.payload_mass)
        * (p.link1_length + p.link2_length + p.base_height + p.quill_length)
    )
    E0 = max(E0, 1e-12)
    for _ in range(n):
        q, qd, qdd, tau = sample_state(p, rng)
        d.qpos[:] = q
        d.qvel[:] = qd
        d.ctrl[:] = tau
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, Mmj)
        mujoco.mj_jacSite(m, d, jp, jr, site)
        T_mj = np.eye(4)
        T_mj[:3, :3] = d.site_xmat[site].reshape(3, 3)
        T_mj[:3, 3] = d.site_xpos[site]
        results = {
            "M": _rel(dyn.mass_matrix(p, q), Mmj),
            "bias": _rel(dyn.bias_force(p, q, qd), d.qfrc_bias),
            "passive": _rel(dyn.passive_force(p, q, qd), d.qfrc_passive),
            "forward": _rel(dyn.forward_dynamics(p, q, qd, tau), d.qacc),
            "FK": _rel(kin.forward_kinematics(p, q), T_mj),
            "Jacobian": _rel(kin.jacobian(p, q), np.vstack([jp, jr])),
        }
        V, T = dyn.potential_energy(p, q), dyn.kinetic_energy(p, q, qd)
        e_err = abs(V - d.energy[0]) + abs(T - d.energy[1])
        results["energy"] = (e_err, e_err / max(abs(d.energy[0]) + abs(d.energy[1]), E0))
        d.qacc[:] = qdd
        mujoco.mj_inverse(m, d)
        results["inverse"] = _rel(dyn.inverse_dynamics(p, q, qd, qdd), d.qfrc_inverse)
        for k, (a, r) in results.items():
            rep.max_abs[k] = max(rep.max_abs[k], a)
            rep.max_rel[k] = max(rep.max_rel[k], r)
    rep.samples += n
    rep.param_sets += 1


#: ``--random`` spreads the samples over one random parameter set per this many samples.
SAMPLES_PER_RANDOM_SET = 50


def random_sets_for(samples: int) -> int:
    """How many random parameter sets a random validation of ``samples`` states uses."""
    return max(1, -(-int(samples) // SAMPLES_PER_RANDOM_SET))


def check_tolerance(tol, name: str = "tol") -> float:
    """Refuse a tolerance of PASS that is no finite number > 0 (NaN would fail every
    quantity, 0 or less all but exact ones: a FAIL that says nothing about the model).

    Parameters
    ----------
    tol : float
        The relative tolerance.
    name : str
        What the message calls it (``"--tol"`` on the command line).

    Returns
    -------
    float
        ``tol``.

    Raises
    ------
    ValueError
        One line naming ``name``, the value and the range.
    """
    if isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not (math.isfinite(tol) and float(tol) > 0):
        raise ValueError(f"{name} = {tol!r}: must be a finite number > 0 (the relative error a quantity may have)")
    return float(tol)


def cross_validate(
    params: ScaraParams | None = None,
    *,
    samples: int = 200,
    seed: int = 0,
    random_sets: int = 0,
    tol: float = 1e-9,
    off_axis: bool = False,
) -> ValidationReport:
    """Compare the closed form with MuJoCo.

    Parameters
    ----------
    params : ScaraParams, optional
        The parameter set to check (ignored when ``random_sets > 0``).
    samples : int
        Number of random states in all (>= 1).
    seed : int
        Seed of the random generator: the same seed gives the same states.
    random_sets : int
        If > 0, the samples are spread over this many random valid parameter sets (random
        geometry, masses, inertias, springs, dampers, gravity direction and payload).
    tol : float
        Relative tolerance for PASS, finite and > 0 (:func:`check_tolerance`).
    off_axis : bool
        With ``random_sets``: the random sets also have their links' centres of mass off the
        links' axes and the quill's off its slide axis.
    """
    if samples < 1:
        raise ValueError(f"samples = {samples}: must be >= 1")
    if random_sets < 0:
        raise ValueError(f"random_sets = {random_sets}: must be >= 0")
    check_tolerance(tol)
    rng = np.random.default_rng(seed)
    rep = ValidationReport(tol=tol)
    t0 = time.perf_counter()
    if random_sets:
        counts = np.full(random_sets, samples // random_sets)
        counts[: samples % random_sets] += 1
        for n in counts:
            if n:
                _check_params(random_params(rng, off_axis=off_axis), int(n), rng, rep)
    else:
        _check_params(params if params is not None else ScaraParams(name="paper"), samples, rng, rep)
    rep.seconds = time.perf_counter() - t0
    return rep


# ---- an imported robot against its original file ------------------------------------------------
def _pinocchio_terms(robot, path, snapped: bool, states):
    """(M, C, G, bias, passive) of the original URDF at each package state, in the file's
    coordinates of the three joints (Pinocchio; a locked wrist removed by buildReducedModel)."""
    import pinocchio as pin

    from .importer import snapped_urdf_text

    src = robot.source
    model = pin.buildModelFromXML(snapped_urdf_text(path)) if snapped else pin.buildModelFromUrdf(str(path))

    def config(model, values: dict) -> np.ndarray:
        # the configuration of joint positions by name (continuous joints hold cos and sin:
        # integrate from the neutral one)
        v = np.zeros(model.nv)
        for n, x in values.items():
            v[model.idx_vs[model.getJointId(n)]] = x
        return pin.integrate(model, pin.neutral(model), v)

    if src["locked"]:
        ids = [model.getJointId(n) for n in src["locked"]]
        model = pin.buildReducedModel(model, ids, config(model, dict(zip(src["locked"], src["locked_at"]))))
    data = model.createData()
    iv = [model.idx_vs[model.getJointId(n)] for n in src["joints"]]
    sign = np.asarray(src["sign"], float)
    for q, qd in states:
        qq = config(model, dict(zip(src["joints"], robot.to_file(q))))
        vv = np.zeros(model.nv)
        vv[iv] = sign * qd
        M = pin.crba(model, data, qq)
        M = (np.triu(M) + np.triu(M, 1).T)[np.ix_(iv, iv)]
        C = pin.computeCoriolisMatrix(model, data, qq, vv)[np.ix_(iv, iv)]
        G = pin.computeGeneralizedGravity(model, data, qq)[iv]
        bias = pin.rnea(model, data, qq, vv, np.zeros(model.nv))[iv]
        yield M, C, G, bias, -np.asarray(model.damping)[iv] * vv[iv]


def _mujoco_terms(robot, path, states):
    """(M, None, G, bias, passive) of the original MJCF at each package state (MuJoCo; the
    rows and columns of the three joints, a locked wrist at rest at its ``locked_at``)."""
    import mujoco

    src = robot.source
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS) | int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
    d = mujoco.MjData(m)
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in src["joints"]]
    iq, iv = [int(m.jnt_qposadr[j]) for j in jid], [int(m.jnt_dofadr[j]) for j in jid]
    locked = [int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in src["locked"]]
    sign = np.asarray(src["sign"], float)
    Mfull = np.zeros((m.nv, m.nv))
    for q, qd in states:
        d.qpos[:] = m.qpos0
        d.qpos[locked] = src["locked_at"]
        d.qpos[iq] = robot.to_file(q)
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        G = d.qfrc_bias[iv].copy()
        d.qvel[iv] = sign * qd
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, Mfull)
        yield Mfull[np.ix_(iv, iv)].copy(), None, G, d.qfrc_bias[iv].copy(), d.qfrc_passive[iv].copy()


def compare_with_source(robot, *, samples: int = 50, seed: int = 0, snapped: bool = False, path=None) -> dict:
    """The closed form of an imported robot's parameters against its original file.

    A URDF is loaded by Pinocchio (``buildModelFromUrdf``; a locked wrist removed by
    ``buildReducedModel`` at its ``locked_at``), an MJCF by MuJoCo (the rows and columns of
    the three joints, a locked wrist at rest at ``locked_at``), at random states. The
    package's states map to the file's by the ``[source]`` signs and offsets, M, C, G to
    the package's by the same signs.

    Parameters
    ----------
    robot : scara_mj.model.importer.ImportedRobot
    samples : int
        Random states (q uniform inside the ranges, qd standard normal, rad/s and m/s).
    seed : int
    snapped : bool
        URDF only: compare with the file whose joint-origin angles are snapped as the import
        took them (:func:`scara_mj.model.importer.snapped_urdf_text`), not as written.
    path : str or Path, optional
        The file (default: ``robot.source["file"]``).

    Returns
    -------
    dict
        The largest relative error ``||a - b|| / ||b||`` (Frobenius or 2-norm, b the
        file's) of ``M``, ``G``, ``passive`` (springs and dampers), ``bias`` (C qd + G); of
        ``C`` (the Coriolis matrix; URDF only) and ``Cqd`` (C qd) with ``||b||`` their
        largest norm over the states (C vanishes at some theta2); 0 where both are 0.

    Raises
    ------
    ImportError
        Pinocchio (``pin`` on PyPI, in the test extra) is needed for a URDF.
    ValueError
        The robot was imported with ``masses`` (``ImportedRobot.given_masses``): the original
        file has no inertials for those bodies, so Pinocchio or MuJoCo sees no mass there and
        there is nothing to compare the given masses with (refused rather than comparing with
        a file of the package's own making).
    """
    from pathlib import Path

    given = getattr(robot, "given_masses", ())
    if given:
        raise ValueError(
            f"compare_with_source: the original file has no inertials for {', '.join(given)} (their masses "
            "given by masses=): there is nothing to compare the given masses with"
        )
    src = robot.source
    path = Path(path or src["file"])
    p = robot.params
    am = dyn.AnalyticModel(p)
    S = np.diag(np.asarray(src["sign"], float))
    rng = np.random.default_rng(seed)
    states = [(rng.uniform(p.lower, p.upper), rng.normal(size=3)) for _ in range(samples)]
    if src["format"] == "urdf":
        terms = _pinocchio_terms(robot, path, snapped, states)
    else:
        terms = _mujoco_terms(robot, path, states)
    errs: dict[str, list] = {k: [] for k in ("M", "C", "Cqd", "G", "passive", "bias")}
    for (q, qd), (M, C, G, bias, passive) in zip(states, terms):
        pairs = {"M": (am.M(q), S @ M @ S), "Cqd": (am.C(q, qd) @ qd, S @ (bias - G)), "G": (am.G(q), S @ G)}
        pairs |= {"bias": (am.bias(q, qd), S @ bias), "passive": (am.passive(q, qd), S @ passive)}
        if C is not None:
            pairs["C"] = (am.C(q, qd), S @ C @ S)
        for k, (a, b) in pairs.items():
            errs[k].append((float(np.linalg.norm(a - b)), float(np.linalg.norm(b))))
    out = {}
    for k, v in errs.items():
        if not v:
            continue
        if k in ("C", "Cqd"):  # relative to the largest norm: a state's own may be ~0
            top = max(r for _, r in v)
            v = [(e, top) for e, _ in v]
        out[k] = max(e / r if r > 0 else (0.0 if e == 0 else math.inf) for e, r in v)
    return out
