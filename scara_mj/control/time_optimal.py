"""Time-optimal timing of a geometric path under joint velocity, acceleration and force
limits (TOPP-RA, through the ``toppra`` package), and the limit-scaled quintic on the same
path to compare it with.

A *geometric path* is q(s), s in [0, length], with its derivatives q'(s), q''(s): a
polyline through joint via points, or through tool points (straight tool lines mapped by
inverse kinematics), its corners rounded by a C2 blend (:class:`BlendedPath`). Timing it
means choosing s(t). Along the path::

    qd  = q'(s) sd,        qdd = q'(s) sdd + q''(s) sd^2,
    tau = M(q) qdd + C(q, qd) qd + G(q) + K (q - q_ref) + D qd + Fc sign(qd)
        = a(s) sdd + b(s) sd^2 + c(s) + D q'(s) sd,

with a = M q', b = M q'' + C(q, q') q', c = G + K (q - q_ref) + Fc sign(q') from the
project's inverse dynamics (the regressor form, :func:`scara_mj.model.regressor.inverse_dynamics_many`),
the payload of the segment included. TOPP-RA takes constraints linear in (sdd, sd^2); the
viscous term D q' sd is not, so it is put into c with the previous solution's sd and the
problem solved again until sd changes by less than 1e-6 of its peak (two to four solves on
the presets). The result is then checked densely (ten samples per grid interval) against the
limits left after the margin; a sample over them (discretisation between grid points) makes
the planner tighten the limits by the excess and plan again, so the plan returned never exceeds them.

``margin`` is the fraction of every limit left for feedback: the plan uses (1 - margin) of
each velocity, acceleration and force limit.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..model.kinematics import OutOfReachError, inverse_kinematics, joint_rates
from ..model.params import JOINT_NAMES, JOINT_UNITS, ScaraParams
from ..model.regressor import inverse_dynamics_many
from ..schema import Field
from .trajectory import PlanError, Quintic, Segment

__all__ = [
    "DriveLimits",
    "LIMIT_FIELDS",
    "BlendedPath",
    "TimeOptimal",
    "PathQuintic",
    "min_path_quintic",
    "LIMIT_NAMES",
    "ACTIVE_TOL",
    "limit_ratios",
    "JOINTS",
    "timed_legs",
    "time_optimal_move",
]

JOINTS = JOINT_NAMES
_UNITS = {
    "velocity": ("rad/s", "rad/s", "m/s"),
    "acceleration": ("rad/s^2", "rad/s^2", "m/s^2"),
    "force": ("N m", "N m", "N"),
}
#: Column names of :func:`limit_ratios` (and codes 1..9 of ``active_limit``; 0 = none).
LIMIT_NAMES = tuple(f"{kind} {j}" for kind in ("velocity", "acceleration", "force") for j in JOINTS)
#: A limit counts as active where its ratio to the planned limit is >= 1 - ACTIVE_TOL.
ACTIVE_TOL = 0.02


@contextlib.contextmanager
def _toppra_quiet():
    """toppra warns through logging on every retry it makes; the failures we report
    ourselves. Quieted while a plan is made, unless the host set toppra's level itself; the
    level is put back after."""
    log = logging.getLogger("toppra")
    before = log.level
    if before == logging.NOTSET:
        log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(before)


_GRID = 400  # grid intervals of one segment
_CHECK = 10  # dense-check samples per grid interval


def _vec3_positive(name: str, value) -> tuple[float, float, float] | None:
    if value is None:
        return None
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise PlanError(f"{name} = {value!r}: expected 3 numbers (theta1, theta2, d3)")
    out = []
    for j, v in enumerate(value):
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float, np.integer, np.floating))
            or not math.isfinite(v)
            or v <= 0
        ):
            raise PlanError(
                f"{name}[{j}] ({JOINTS[j]}) = {v!r}: must be a finite number > 0 ({_UNITS[name.split('_')[0]][j]})"
            )
        out.append(float(v))
    return tuple(out)  # type: ignore[return-value]


@dataclass(frozen=True)
class DriveLimits:
    """Joint limits a plan must respect besides the force limits of the parameters.

    Attributes
    ----------
    velocity : (3,) float or None
        ``|qd_i|`` limits (rad/s, rad/s, m/s); None: no velocity limit.
    acceleration : (3,) float or None
        ``|qdd_i|`` limits (rad/s^2, rad/s^2, m/s^2); None: none (the force limits bound it).
    margin : float
        Fraction of every limit left for feedback, in (0, 1): the plan uses (1 - margin).
    """

    velocity: tuple[float, float, float] | None = None
    acceleration: tuple[float, float, float] | None = None
    margin: float = 0.2

    def __post_init__(self):
        object.__setattr__(self, "velocity", _vec3_positive("velocity_limits", self.velocity))
        object.__setattr__(self, "acceleration", _vec3_positive("acceleration_limits", self.acceleration))
        m = self.margin
        if isinstance(m, bool) or not isinstance(m, (int, float, np.floating)) or not 0.0 < m < 1.0:
            raise PlanError(f"margin = {m!r}: must lie in (0, 1) (the fraction of each limit left for feedback)")
        object.__setattr__(self, "margin", float(m))

    #: The keys of a scenario table that hold drive limits (:data:`LIMIT_FIELDS`).
    KEYS = ("velocity_limits", "acceleration_limits", "margin")

    @classmethod
    def from_table(cls, table, *, velocity=None, acceleration=None) -> DriveLimits:
        """The limits a scenario's ``[trajectory]`` table gives (:data:`KEYS`; ``velocity`` and
        ``acceleration`` where it gives none, the default margin where it gives none)."""
        kw = {
            "velocity": table.get("velocity_limits", velocity),
            "acceleration": table.get("acceleration_limits", acceleration),
        }
        if "margin" in table:
            kw["margin"] = table["margin"]
        return cls(**kw)

    def planned(self, params: ScaraParams) -> np.ndarray:
        """(9,) limits the plan uses: (1 - margin) x (velocity, acceleration, force), inf where
        a limit is absent, in the order of :data:`LIMIT_NAMES`."""
        inf = (math.inf,) * 3
        full = np.array([*(self.velocity or inf), *(self.acceleration or inf), *params.force_limits])
        return (1.0 - self.margin) * full


#: The drive-limit keys of a scenario table (time_optimal trajectories, the pick-and-place world).
LIMIT_FIELDS = {
    "velocity_limits": Field("vec3pos", unit="rad/s, rad/s, m/s", doc="joint speed limits (default: none)"),
    "acceleration_limits": Field(
        "vec3pos",
        unit="rad/s^2, rad/s^2, m/s^2",
        doc="joint acceleration limits (default: none: the force limits bound it)",
    ),
    "margin": Field(
        "pos",
        default=DriveLimits.__dataclass_fields__["margin"].default,
        doc="fraction of every limit left for feedback, in (0, 1)",
    ),
}
assert tuple(LIMIT_FIELDS) == DriveLimits.KEYS


def limit_ratios(params: ScaraParams, q, qd, qdd, planned) -> np.ndarray:
    """``|qd|``, ``|qdd|`` and ``|tau|`` (inverse dynamics of ``params``) over the ``planned`` limits (9,),
    shape (n, 9) for n samples (columns :data:`LIMIT_NAMES`; 0 where a limit is absent)."""
    q, qd, qdd = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd))
    tau = inverse_dynamics_many(params, q, qd, qdd)
    return np.abs(np.hstack([qd, qdd, tau])) / np.asarray(planned, float)[None, :]


# ---- geometric paths ------------------------------------------------------------------------
def _blend(sigma, delta):
    """phi, phi', phi'' of the corner blend: phi = 0 before -delta, = sigma after +delta,
    phi' the quintic smoothstep between (so the path is C2 and its corners C-infinity off
    the blend ends). phi(delta) = delta by the smoothstep's symmetry."""
    x = np.clip((sigma + delta) / (2 * delta), 0.0, 1.0)
    phi = 2 * delta * (x**6 - 3 * x**5 + 2.5 * x**4)
    phi = np.where(sigma >= delta, sigma, phi)
    d1 = 6 * x**5 - 15 * x**4 + 10 * x**3
    d2 = (30 * x**4 - 60 * x**3 + 30 * x**2) / (2 * delta)
    return phi, d1, d2


class BlendedPath:
    """A polyline through ``points`` with its inner corners rounded, as a geometric path q(s).

    The parameter s runs over [0, length]; :meth:`__call__` follows toppra's geometric-path
    interface (``path(s, order)``, ``dof``, ``path_interval``).

    Parameters
    ----------
    points : (n, 3) array_like, n >= 2
        Joint via points (``space="joint"``: rad, rad, m) or tool points (``space="tool"``:
        x, y, z in m, straight tool lines between them, mapped to joints by inverse kinematics
        on the branch of ``q_start``).
    blend : float in [0, 1]
        Rounding at each inner corner: the blend spans ``blend`` x half the shorter adjacent
        leg on each side of the corner (0: sharp corners; :class:`TimeOptimal` then stops at
        each, as a path cannot turn a sharp corner at speed).
    params : ScaraParams
        Required for ``space="tool"`` (and checks the joint ranges).
    q_start : (3,)
        For ``space="tool"``: the inverse-kinematics branch.
    scale : (3,)
        Metric of the path parameter: s is the length of diag(scale) (point differences);
        joint space default (1, 1, 10) (1 cm of quill ~ 0.1 rad).
    """

    def __init__(
        self,
        points,
        blend: float = 0.0,
        *,
        space: str = "joint",
        params: ScaraParams | None = None,
        q_start=None,
        scale=None,
        label: str = "path",
        names: Sequence[str] | None = None,
    ):
        P = np.asarray(points, float)
        self.label = label
        # How errors name the points (a scenario's "q0", "points[0]", ...): the user's words, not s.
        self.names = list(names) if names is not None else [f"point {i}" for i in range(len(P))]
        if len(self.names) != len(P):
            raise PlanError(f"segment {label!r}: {len(self.names)} names for {len(P)} points")
        if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2 or not np.all(np.isfinite(P)):
            raise PlanError(f"segment {label!r}: need >= 2 finite points of 3 coordinates, got shape {P.shape}")
        if isinstance(blend, bool) or not isinstance(blend, (int, float)) or not 0.0 <= blend <= 1.0:
            raise PlanError(f"segment {label!r}: blend = {blend!r}: must lie in [0, 1]")
        if space not in ("joint", "tool"):
            raise PlanError(f"segment {label!r}: space = {space!r}: choose 'joint' or 'tool'")
        if space == "tool" and (params is None or q_start is None):
            raise PlanError(f"segment {label!r}: a tool-space path needs params and q_start")
        self.space, self.params, self.blend = space, params, float(blend)
        self.scale = np.asarray(
            scale if scale is not None else ((1.0, 1.0, 10.0) if space == "joint" else (1.0, 1.0, 1.0)), float
        )
        legs = np.diff(P, axis=0)
        lengths = np.linalg.norm(legs * self.scale, axis=1)
        if np.any(lengths <= 1e-12):
            i = int(np.argmin(lengths))
            raise PlanError(
                f"segment {label!r}: {self.names[i]} and {self.names[i + 1]} coincide (a leg of zero length)"
            )
        self.points, self.lengths = P, lengths
        self.dirs = legs / lengths[:, None]  # dP/ds on each leg
        self.corners = np.cumsum(lengths)[:-1]
        self.deltas = 0.5 * self.blend * np.minimum(lengths[:-1], lengths[1:])
        self.length = float(lengths.sum())
        self._elbow = None
        if space == "tool":
            q0 = np.asarray(q_start, float)
            self._elbow = "up" if q0[1] >= 0 else "down"
        # Check reach and joint ranges densely now, not when the plan runs.
        s = np.linspace(0.0, self.length, 401)
        q = self.derivatives(s)[0]
        if params is not None:
            lo, hi = params.lower - 1e-9, params.upper + 1e-9
            bad = np.nonzero(np.any((q < lo) | (q > hi), axis=1))[0]
            if bad.size:
                k = int(bad[0])
                j = int(np.nonzero((q[k] < lo) | (q[k] > hi))[0][0])
                unit = JOINT_UNITS[j]
                raise PlanError(
                    f"segment {label!r}: the path {self._where(s[k])} leaves the {JOINTS[j]} range "
                    f"[{params.lower[j]:.4f}, {params.upper[j]:.4f}] {unit}: {JOINTS[j]} = "
                    f"{q[k, j]:.4f} {unit} there"
                )
        self.q0, self.qf = q[0].copy(), q[-1].copy()

    def _where(self, s: float) -> str:
        """Where the path parameter ``s`` lies, in the points' names: at a point, or between two."""
        ends = np.concatenate([[0.0], np.cumsum(self.lengths)])
        near = int(np.argmin(np.abs(ends - s)))
        if abs(ends[near] - s) <= 1e-9 * max(self.length, 1.0):
            return f"at {self.names[near]}"
        k = int(np.clip(np.searchsorted(ends, s) - 1, 0, len(self.lengths) - 1))
        share = 100 * (s - ends[k]) / self.lengths[k]
        return f"between {self.names[k]} and {self.names[k + 1]} ({share:.0f} % of the way)"

    # toppra's AbstractGeometricPath interface
    @property
    def dof(self) -> int:
        return 3

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self.length])

    @property
    def waypoints(self):
        return None

    def __call__(self, s, order: int = 0) -> np.ndarray:
        out = self.derivatives(np.atleast_1d(np.asarray(s, float)))[order]
        return out[0] if np.ndim(s) == 0 else out

    def eval(self, s) -> np.ndarray:
        """q(s), toppra's geometric-path interface."""
        return self(s, 0)

    def evald(self, s) -> np.ndarray:
        """q'(s) = dq/ds, toppra's geometric-path interface."""
        return self(s, 1)

    def evaldd(self, s) -> np.ndarray:
        """q''(s), toppra's geometric-path interface."""
        return self(s, 2)

    def _point(self, s):
        """The polyline point and its first two derivatives in the points' space, (n, 3) each."""
        s = np.clip(s, 0.0, self.length)[:, None]
        p = self.points[0][None, :] + self.dirs[0][None, :] * s
        d1 = np.broadcast_to(self.dirs[0], p.shape).copy()
        d2 = np.zeros_like(p)
        for k, (sk, dk) in enumerate(zip(self.corners, self.deltas)):
            du = (self.dirs[k + 1] - self.dirs[k])[None, :]
            sig = s - sk
            if dk > 0:
                phi, f1, f2 = _blend(sig, dk)
            else:
                phi, f1, f2 = np.maximum(sig, 0.0), (sig >= 0).astype(float), np.zeros_like(sig)
            p = p + du * phi
            d1 = d1 + du * f1
            d2 = d2 + du * f2
        return p, d1, d2

    def derivatives(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q(s), q'(s), q''(s), each (n, 3), for path parameters s (n,)."""
        p, d1, d2 = self._point(np.asarray(s, float).reshape(-1))
        if self.space == "joint":
            return p, d1, d2
        q, dq, ddq = np.empty_like(p), np.empty_like(p), np.empty_like(p)
        params = self.params
        assert params is not None  # a tool-space path is made with params (checked in __init__)
        for i in range(len(p)):
            try:
                q[i] = inverse_kinematics(params, p[i], elbow=self._elbow)
            except OutOfReachError as e:
                si = float(np.clip(np.asarray(s, float).reshape(-1)[i], 0.0, self.length))
                raise PlanError(
                    f"segment {self.label!r}: the tool line {self._where(si)} leaves the reach: {e}"
                ) from None
            try:
                dq[i], ddq[i] = joint_rates(params, q[i], d1[i], d2[i])
            except np.linalg.LinAlgError:
                si = float(np.clip(np.asarray(s, float).reshape(-1)[i], 0.0, self.length))
                raise PlanError(
                    f"segment {self.label!r}: the tool line {self._where(si)} passes through the elbow "
                    f"singularity at {p[i].round(4).tolist()}"
                ) from None
        return q, dq, ddq


# ---- timing laws on a path ---------------------------------------------------------------------
class _PathSegment(Segment):
    """A path timed by s(t): shared sampling and the limit bookkeeping."""

    limit_timed = True

    def __init__(self, params: ScaraParams, path: BlendedPath, limits: DriveLimits, label: str):
        self.params, self.path, self.limits, self.label = params, path, limits, label
        self.planned = limits.planned(params)
        self.q0, self.qf = path.q0, path.qf

    def _s_of(self, taus) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def sample_many(self, taus):
        s, sd, sdd = self._s_of(np.clip(np.asarray(taus, float).reshape(-1), 0.0, self.duration))
        q, d1, d2 = self.path.derivatives(s)
        return q, d1 * sd[:, None], d1 * sdd[:, None] + d2 * (sd * sd)[:, None]

    def sample(self, tau):
        q, qd, qdd = self.sample_many([tau])
        return q[0], qd[0], qdd[0]

    def limit_ratios(self, taus) -> np.ndarray:
        """(n, 9) ratios to the planned limits at local times ``taus`` (:data:`LIMIT_NAMES`)."""
        q, qd, qdd = self.sample_many(taus)
        return limit_ratios(self.params, q, qd, qdd, self.planned)

    def check_samples(self) -> np.ndarray:
        """Local times of the dense check (4001 evenly spaced here; per grid interval in
        :class:`TimeOptimal`)."""
        return np.linspace(0.0, self.duration, 4001)


class TimeOptimal(_PathSegment):
    """The fastest rest-to-rest motion along ``path`` under ``limits`` and the force limits
    of ``params`` (its payload included), planned by TOPP-RA (toppra).

    Attributes: ``duration`` (s), ``grid`` (s_i), ``sd`` (sd at s_i), ``u`` (sdd on each
    interval), ``times`` (t at s_i), ``solves`` (TOPP-RA runs), ``tightened`` (the factor the
    dense check took off the limits, 1 if none), ``active_fraction`` (share of the dense
    check's samples with a limit within :data:`ACTIVE_TOL` of its planned value).
    """

    def __init__(
        self,
        params: ScaraParams,
        path: BlendedPath,
        limits: DriveLimits | None = None,
        *,
        label: str = "time_optimal",
        grid: int = _GRID,
    ):
        super().__init__(params, path, limits or DriveLimits(), label)
        if isinstance(grid, bool) or not isinstance(grid, (int, np.integer)) or not 20 <= grid <= 100_000:
            raise PlanError(f"segment {label!r}: grid = {grid!r}: must be an integer in [20, 100000] (intervals)")
        if path.blend == 0 and len(path.points) > 2:
            raise PlanError(
                f"segment {label!r}: a path with sharp corners (blend = 0) cannot be timed in one piece; "
                "split it at the corners (rest at each) or give blend > 0"
            )
        self.grid = np.linspace(0.0, path.length, grid + 1)
        self._rigid_coefficients()
        self._check_static()
        factor, self.solves = 1.0, 0
        for _ in range(6):
            self._plan(factor)
            ratios = np.max(self.limit_ratios(self.check_samples()), axis=1)
            r = float(ratios.max())
            if r <= 1.0 + 1e-9:
                break
            factor /= r * (1 + 1e-4)
        else:
            raise PlanError(
                f"segment {label!r}: the dense check still exceeds the limits by {r - 1:.2e} "
                "after 6 tightenings (path too curved for the grid: raise grid)"
            )
        self.tightened = factor
        self.active_fraction = float(np.mean(ratios >= 1.0 - ACTIVE_TOL))

    # -- set-up and the TOPP-RA solves --
    def _rigid_coefficients(self):
        """a(s), b(s) and the static force c(s) at the grid points (they do not depend on the
        timing; the damping term, which does, is added per solve): the inverse dynamics without
        damping or friction, plus Coulomb friction signed by q'."""
        p = self.params
        q, d1, d2 = self.path.derivatives(self.grid)
        rigid = p.replace(damping=(0.0, 0.0, 0.0), frictionloss=(0.0, 0.0, 0.0))
        z = np.zeros_like(q)
        c0 = inverse_dynamics_many(rigid, q, z, z)
        self._a = inverse_dynamics_many(rigid, q, z, d1) - c0
        self._b = inverse_dynamics_many(rigid, q, d1, d2) - c0
        self._c = c0 + np.asarray(p.frictionloss)[None, :] * np.sign(d1)
        self._damping = np.asarray(p.damping)[None, :] * d1  # times sd: the viscous force

    def _check_static(self):
        c = self._c
        lim = self.planned[6:]
        ratio = np.abs(c) / lim[None, :]
        i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if ratio[i, j] > 1.0:
            raise PlanError(
                f"segment {self.label!r}: holding the path needs {JOINTS[j]} force {abs(c[i, j]):.4g} "
                f"{_UNITS['force'][j]} "
                f"at s = {self.grid[i]:.4f} of {self.path.length:.4f}, over the {lim[j]:.4g} {_UNITS['force'][j]} that "
                f"its force limit {self.params.force_limits[j]:g} {_UNITS['force'][j]} leaves with margin "
                f"{self.limits.margin:g} "
                f"(payload {self.params.payload_mass:g} kg)"
            )

    def _plan(self, factor: float):
        import toppra.algorithm as algo
        import toppra.constraint as constraint

        lim = self.planned * factor
        sd = np.zeros(len(self.grid))
        for _ in range(8):
            c = self._c + self._damping * sd[:, None]
            cons = [_force_constraint(self._a, self._b, c, lim[6:])]
            if np.all(np.isfinite(lim[:3])):
                cons.append(constraint.JointVelocityConstraint(np.vstack([-lim[:3], lim[:3]]).T))
            if np.all(np.isfinite(lim[3:6])):
                cons.append(
                    constraint.JointAccelerationConstraint(
                        np.vstack([-lim[3:6], lim[3:6]]).T,
                        discretization_scheme=constraint.DiscretizationType.Interpolation,
                    )
                )
            inst = algo.TOPPRA(cons, self.path, gridpoints=self.grid, solver_wrapper="seidel")
            with _toppra_quiet():
                _, sd_vec, _ = inst.compute_parameterization(0.0, 0.0)
            self.solves += 1
            if sd_vec is None or np.any(~np.isfinite(sd_vec)):
                raise PlanError(
                    f"segment {self.label!r}: no motion along the path meets the limits "
                    f"({self._limit_text(lim)}); raise the limits or lower the margin"
                )
            sd_new = np.maximum(sd_vec, 0.0)
            change = float(np.max(np.abs(sd_new - sd))) / max(float(np.max(sd_new)), 1e-12)
            sd = sd_new
            if not np.any(self.params.damping) or change < 1e-6:
                break
        self.sd = sd
        ds = np.diff(self.grid)
        # Constant sdd on each interval: the one that joins sd_i to sd_{i+1} over ds.
        self.u = (sd[1:] ** 2 - sd[:-1] ** 2) / (2 * ds)
        dt = 2 * ds / np.maximum(sd[1:] + sd[:-1], 1e-300)
        self.times = np.concatenate([[0.0], np.cumsum(dt)])
        self.duration = float(self.times[-1])

    def _limit_text(self, lim) -> str:
        parts = []
        for kind, k in (("velocity", 0), ("acceleration", 3), ("force", 6)):
            if np.all(np.isfinite(lim[k : k + 3])):
                parts.append(
                    f"{kind} " + ", ".join(f"{JOINTS[j]} {lim[k + j]:.4g} {_UNITS[kind][j]}" for j in range(3))
                )
        return "; ".join(parts) + f" after margin {self.limits.margin:g}"

    def _s_of(self, taus):
        i = np.clip(np.searchsorted(self.times, taus, side="right") - 1, 0, len(self.u) - 1)
        dt = taus - self.times[i]
        sd0, u = self.sd[i], self.u[i]
        s = np.minimum(self.grid[i] + sd0 * dt + 0.5 * u * dt * dt, self.grid[i + 1])
        return s, np.maximum(sd0 + u * dt, 0.0), u

    def check_samples(self) -> np.ndarray:
        """Path parameters of the dense check: ``_CHECK`` samples per grid interval."""
        frac = np.linspace(0.0, 1.0, _CHECK, endpoint=False)
        t = (self.times[:-1, None] + np.diff(self.times)[:, None] * frac[None, :]).reshape(-1)
        return np.concatenate([t, [self.duration]])


def _force_constraint(a, b, c, lim):
    """``|a u + b x + c|`` <= lim per joint at every grid point: toppra's canonical linear
    constraint with our own coefficients (the inverse dynamics with damping folded into c).
    toppra is imported here, when a plan is made, not when this module is."""
    from toppra.constraint import DiscretizationType, LinearConstraint
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    class Force(LinearConstraint):
        def __init__(self):
            super().__init__()
            # Interpolation: each interval's (sdd, sd^2) also meets the limits at the
            # interval's far end (collocation checks the grid points only, and a plan
            # that meets them can exceed a limit in between: docs/guide/time_optimal.md).
            self.set_discretization_type(DiscretizationType.Interpolation)
            self.identical = True
            self.dof = 3

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            F = np.vstack([np.eye(3), -np.eye(3)])
            g = np.concatenate([lim, lim])
            return canlinear_colloc_to_interpolate(a, b, c, F, g, None, None, gridpoints, identical=True)

    return Force()


class PathQuintic(_PathSegment):
    """``path`` timed by a rest-to-rest quintic s(t) over ``duration`` s (the paper's time law
    on the time-optimal planner's path, for comparison)."""

    def __init__(
        self,
        params: ScaraParams,
        path: BlendedPath,
        duration: float,
        limits: DriveLimits | None = None,
        *,
        label: str = "quintic",
    ):
        super().__init__(params, path, limits or DriveLimits(), label)
        self.law = Quintic([0.0], [path.length], duration, label=label)
        self.duration = self.law.duration

    def _s_of(self, taus):
        s, sd, sdd = self.law.sample_many(taus)
        return s[:, 0], sd[:, 0], sdd[:, 0]


def min_path_quintic(
    params: ScaraParams,
    path: BlendedPath,
    limits: DriveLimits | None = None,
    *,
    label: str = "quintic",
    rtol: float = 1e-6,
) -> PathQuintic:
    """The shortest :class:`PathQuintic` on ``path`` whose velocity, acceleration and force stay
    within the planned limits at 4001 samples (bisection on the duration to ``rtol``)."""
    limits = limits or DriveLimits()

    def probe(T):
        seg = PathQuintic(params, path, T, limits, label=label)
        return float(np.max(seg.limit_ratios(seg.check_samples())))

    hi = 1.0
    for _ in range(60):
        if probe(hi) <= 1.0:
            break
        hi *= 2.0
    else:
        raise PlanError(f"segment {label!r}: no quintic duration up to {hi:g} s meets the limits")
    lo = hi / 2
    while probe(lo) <= 1.0 and lo > 1e-4:
        hi, lo = lo, lo / 2
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if probe(mid) > 1.0 else (lo, mid)
    return PathQuintic(params, path, hi, limits, label=label)


def _pieces(P: np.ndarray, blend: float, scale) -> list[tuple[int, int]]:
    """Split the points where the path must stop: at every corner with blend = 0, and at
    reversals (the path comes back the way it went: rounding them would never reach the
    point) otherwise. Returns the (first, last) point index of each piece."""
    if len(P) == 2:
        return [(0, 1)]
    d = np.diff(P, axis=0) * np.asarray(scale, float)[None, :]
    d /= np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    cut = [0]
    for k in range(1, len(P) - 1):
        if blend == 0 or float(d[k - 1] @ d[k]) < -1 + 1e-9:
            cut.append(k)
    cut.append(len(P) - 1)
    return list(zip(cut[:-1], cut[1:]))


def timed_legs(
    params: ScaraParams,
    points: Sequence,
    limits: DriveLimits | None = None,
    *,
    blend: float = 0.0,
    space: str = "joint",
    q_start=None,
    timing: str = "time_optimal",
    label: str = "time_optimal",
    names: Sequence[str] | None = None,
) -> list:
    """``points`` timed fastest (``timing = "time_optimal"``) or by the limit-scaled quintic on
    the same path (``"quintic"``): one segment per piece between stops (every corner if
    blend = 0, else only where the path reverses), at rest at each stop. ``names``: how
    errors name the points (default "point 0", "point 1", ...)."""
    if timing not in ("time_optimal", "quintic"):
        raise PlanError(f"timing = {timing!r}: choose time_optimal or quintic")
    P = np.asarray(points, float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2:
        raise PlanError(f"segment {label!r}: need >= 2 points of 3 coordinates, got shape {P.shape}")
    scale = (1.0, 1.0, 10.0) if space == "joint" else (1.0, 1.0, 1.0)
    names = list(names) if names is not None else [f"point {i}" for i in range(len(P))]
    pieces = _pieces(P, blend, scale)
    segs, q = [], q_start
    for i, (a, b) in enumerate(pieces):
        name = label if len(pieces) == 1 else f"{label}[{i}]"
        path = BlendedPath(
            P[a : b + 1], blend, space=space, params=params, q_start=q, label=name, names=names[a : b + 1]
        )
        segs.append(
            TimeOptimal(params, path, limits, label=name)
            if timing == "time_optimal"
            else min_path_quintic(params, path, limits, label=name)
        )
        q = path.qf
    return segs


def time_optimal_move(limits: DriveLimits | None = None):
    """A ``timing`` for :func:`~scara_mj.control.trajectory.pick_and_place_plan`: each move a
    time-optimal joint-space straight line under ``limits`` and the segment's force limits."""
    limits = limits or DriveLimits()

    def move(params: ScaraParams, q_from, q_to, label: str) -> TimeOptimal:
        return TimeOptimal(params, BlendedPath([q_from, q_to], params=params, label=label), limits, label=label)

    return move
