"""Reference trajectories: quintic joint moves (paper eqs. 41-43), multi-segment paths,
straight Cartesian tool moves and time scaling under joint limits (the pick-and-place plan
belongs to its world, :mod:`scara_mj.sim.pickplace`; the types a scenario names are in
:mod:`scara_mj.control.trajectory_types`).

Every trajectory answers ``sample(t) -> (q, qd, qdd)`` (each shape (3,)) at any time t;
before its start it holds the first point, after its end the last one (at rest unless the
end velocity is non-zero, in which case it holds position and reports zero velocity).
Plans are checked before anything runs: an unreachable target or a path that leaves the
joint ranges raises :class:`PlanError` naming the segment.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..model import dynamics as dyn
from ..model.kinematics import OutOfReachError, inverse_kinematics, joint_rates, tool_position
from ..model.params import ScaraParams

__all__ = [
    "PlanError",
    "Segment",
    "SampledReference",
    "as_trajectory",
    "Quintic",
    "Hold",
    "CartesianLine",
    "Trajectory",
    "quintic_coefficients",
    "via_path",
    "min_duration",
    "Event",
]


class PlanError(ValueError):
    """A trajectory that cannot be run (unreachable target, joint range, limits)."""


#: Longest segment, s: beyond it T^5 overflows long before the plan is useful.
MAX_SEGMENT = 1e5


def quintic_coefficients(q0, v0, a0, qf, vf, af, T: float) -> np.ndarray:
    """Coefficients ``a0..a5`` (rows) of q(t) = sum a_k t^k meeting the boundary conditions.

    Parameters
    ----------
    q0, v0, a0, qf, vf, af : array_like, shape (n,)
        Boundary position, velocity, acceleration at t = 0 and t = T.
    T : float
        Duration, s (> 0).

    Returns
    -------
    coeffs : ndarray, shape (6, n)
        ``coeffs[k]`` multiplies ``t**k`` (eq. 41 with a_{ik} = coeffs[k, i]).
    """
    if isinstance(T, bool) or not isinstance(T, (int, float, np.floating, np.integer)) or not 0 < T <= MAX_SEGMENT:
        raise PlanError(f"duration = {T!r}: must be a number in (0, {MAX_SEGMENT:g}] s")
    q0, v0, a0, qf, vf, af = (np.atleast_1d(np.asarray(x, float)) for x in (q0, v0, a0, qf, vf, af))
    h = qf - q0
    c3 = (20 * h - (8 * vf + 12 * v0) * T - (3 * a0 - af) * T**2) / (2 * T**3)
    c4 = (-30 * h + (14 * vf + 16 * v0) * T + (3 * a0 - 2 * af) * T**2) / (2 * T**4)
    c5 = (12 * h - 6 * (vf + v0) * T + (af - a0) * T**2) / (2 * T**5)
    return np.vstack([q0, v0, a0 / 2, c3, c4, c5])


class Segment:
    """Base of the pieces of a :class:`Trajectory` (local time 0..duration): the extension
    point of a new kind of motion.

    Required: ``sample(tau) -> (q, qd, qdd)`` (each (3,); rad, rad, m and their rates) at the
    local time ``tau`` in [0, duration], and ``duration`` (s). Optional, with defaults:
    ``sample_many(taus)`` (vectorised; default: one ``sample`` per time), ``limit_ratios(taus)``
    (the planned limits' use, (n, 9); default None: the segment is not limit-timed), ``label``.
    """

    label: str = ""
    duration: float = 0.0
    #: True for a segment timed against drive limits (it then implements :meth:`limit_ratios`).
    limit_timed: bool = False
    #: True for a segment whose samples can change while a run goes on (an environment's
    #: target, set by each action): the compiled engine then samples it at each chunk's
    #: start instead of once for the whole run.
    live: bool = False

    def sample(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at local time ``tau`` in [0, duration], each (3,)."""
        raise NotImplementedError

    def sample_many(self, taus) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``sample`` at many local times, (n, 3) each."""
        rows = [self.sample(float(tau)) for tau in np.asarray(taus, float).reshape(-1)]
        if not rows:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3))
        q, qd, qdd = (np.array(x, float) for x in zip(*rows))
        return q, qd, qdd

    def limit_ratios(self, taus) -> np.ndarray | None:
        """(n, 9) ratios of the planned velocity, acceleration and force to their limits
        (``scara_mj.control.time_optimal.LIMIT_NAMES``) for a ``limit_timed`` segment; None
        (default) for a segment timed otherwise."""
        return None


class SampledReference(Segment):
    """Any object with ``sample(t)`` and ``duration`` as a segment (a reference a user or
    an environment changes as the run goes)."""

    def __init__(self, ref, label: str = "reference"):
        self.ref, self.label = ref, label
        self.duration = float(ref.duration)

    def sample(self, tau):
        """The wrapped reference's (q, qd, qdd) at ``tau``, as float arrays."""
        q, qd, qdd = self.ref.sample(tau)
        return np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)


def as_trajectory(obj) -> Trajectory:
    """``obj`` as a :class:`Trajectory`: itself, a :class:`Segment` alone, or an object with
    ``sample(t)`` and ``duration``."""
    if isinstance(obj, Trajectory):
        return obj
    if isinstance(obj, Segment):
        return Trajectory([obj])
    if callable(getattr(obj, "sample", None)) and hasattr(obj, "duration"):
        return Trajectory([SampledReference(obj)])
    raise ValueError(f"trajectory {obj!r}: expected a Trajectory, a Segment or an object with sample(t) and duration")


class Quintic(Segment):
    """A quintic joint move from (q0, v0, a0) to (qf, vf, af) in ``duration`` seconds."""

    def __init__(self, q0, qf, duration: float, v0=None, vf=None, a0=None, af=None, label: str = "quintic"):
        self.label = label
        self.q0, self.qf = np.atleast_1d(np.asarray(q0, float)), np.atleast_1d(np.asarray(qf, float))
        if self.q0.shape != self.qf.shape or not np.all(np.isfinite(self.q0)) or not np.all(np.isfinite(self.qf)):
            raise PlanError(
                f"segment {label!r}: start {self.q0.tolist()} and end {self.qf.tolist()} "
                f"must be finite and of the same length"
            )
        z = np.zeros_like(self.q0)
        bc = [z if x is None else np.asarray(x, float) for x in (v0, vf, a0, af)]
        try:
            self.c = quintic_coefficients(self.q0, bc[0], bc[2], self.qf, bc[1], bc[3], duration)
        except PlanError as e:
            raise PlanError(f"segment {label!r}: {e}") from None
        self.duration = float(duration)
        self._cols = [tuple(float(x) for x in self.c[:, j]) for j in range(self.c.shape[1])]

    def sample(self, tau):
        """(q, qd, qdd) of the quintic at ``tau`` (clamped to [0, duration]): Horner on plain floats."""
        tau = min(max(tau, 0.0), self.duration)
        # Horner on plain floats per joint (eqs. 41-43): it runs every control step, and for
        # three joints Python floats beat a dozen tiny numpy temporaries.
        q, qd, qdd = [], [], []
        for c0, c1, c2, c3, c4, c5 in self._cols:
            q.append(c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5)))))
            qd.append(c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5))))
            qdd.append(2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5)))
        return np.array(q), np.array(qd), np.array(qdd)

    def sample_many(self, taus):
        """``sample`` at many local times, (n, 3) each: the same Horner expressions on
        arrays, so every entry equals the scalar result bit for bit."""
        tau = np.clip(np.asarray(taus, float), 0.0, self.duration)[:, None]
        c0, c1, c2, c3, c4, c5 = (self.c[i][None, :] for i in range(6))
        q = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
        qd = c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5)))
        qdd = 2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5))
        return q, qd, qdd


class Hold(Segment):
    """Stay at q for ``duration`` seconds (grasp, release, settle)."""

    def __init__(self, q, duration: float, label: str = "hold"):
        if isinstance(duration, bool) or not (0 <= duration <= MAX_SEGMENT):
            raise PlanError(f"{label}: duration = {duration!r}: must lie in [0, {MAX_SEGMENT:g}] s")
        self.q = np.asarray(q, float)
        self.duration = float(duration)
        self.label = label

    def sample(self, tau):
        """The held point, at rest."""
        z = np.zeros(3)
        return self.q.copy(), z, z.copy()

    def sample_many(self, taus):
        """The held point at every time (n, 3), zero rates (an environment's reset samples
        a 1 s hold 1000 times)."""
        n = np.asarray(taus, float).reshape(-1).shape[0]
        return np.tile(self.q, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))


class CartesianLine(Segment):
    """A straight move of the tool point from p0 to p1 with a quintic time law (rest to
    rest), mapped to joints by IK (the branch of ``q_start``) and the Jacobian.

    Yaw: this arm has 3 DOF, so the tool yaw theta1 + theta2 follows from the position;
    it is reported by :func:`scara_mj.model.kinematics.tool_yaw`, not commanded.
    """

    def __init__(self, params: ScaraParams, q_start, p1, duration: float, label: str = "line", min_det: float = 1e-4):
        self.params = params
        self.label = label
        self.duration = float(duration)
        self.q_start = np.asarray(q_start, float)
        self.p0 = tool_position(params, self.q_start)
        self.p1 = np.asarray(p1, float)
        self.law = Quintic([0.0], [1.0], duration)
        self.elbow = "up" if self.q_start[1] >= 0 else "down"
        self.min_det = min_det
        # Check the whole line now, not when it runs.
        for s in np.linspace(0.0, 1.0, 41):
            p = self.p0 + s * (self.p1 - self.p0)
            try:
                q = inverse_kinematics(params, p, elbow=self.elbow)
            except OutOfReachError as e:
                raise PlanError(f"segment {label!r}: {e}") from None
            detJ = params.link1_length * params.link2_length * math.sin(q[1])
            if abs(detJ) < min_det * params.link1_length * params.link2_length:
                raise PlanError(
                    f"segment {label!r}: passes through the elbow singularity "
                    f"(theta2 = {q[1]:.4f} rad at {p.round(4).tolist()})"
                )
        self.qf = inverse_kinematics(params, self.p1, elbow=self.elbow)

    def sample(self, tau):
        """(q, qd, qdd) of the tool's straight line at ``tau``: IK of the point, joint rates from the
        Jacobian."""
        s, sd, sdd = (float(x[0]) for x in self.law.sample(tau))
        dp = self.p1 - self.p0
        q = inverse_kinematics(self.params, self.p0 + s * dp, elbow=self.elbow)
        qd, qdd = joint_rates(self.params, q, dp * sd, dp * sdd)
        return q, qd, qdd


@dataclass(frozen=True)
class Event:
    """Something that happens at a time in a plan: ``kind`` in {"grasp", "release"}."""

    t: float
    kind: str
    target: str = ""


@dataclass
class Trajectory:
    """Segments played one after the other, from ``t0``; ``events`` (grasp, release)."""

    segments: list[Segment]
    t0: float = 0.0
    events: list[Event] = field(default_factory=list)

    def __post_init__(self):
        if not self.segments:
            raise PlanError("trajectory has no segments")
        self._starts = np.concatenate([[0.0], np.cumsum([s.duration for s in self.segments])]) + self.t0
        self._starts_list = [float(x) for x in self._starts]
        self._last = 0

    @property
    def duration(self) -> float:
        return float(self._starts[-1] - self.t0)

    @property
    def t_end(self) -> float:
        return float(self._starts[-1])

    @property
    def live(self) -> bool:
        """True when a segment's samples can change during a run (:attr:`Segment.live`)."""
        return any(seg.live for seg in self.segments)

    def segment_at(self, t: float) -> tuple[int, Segment]:
        """(index, segment) playing at time ``t`` (the last call's segment is tried first)."""
        s, i = self._starts_list, self._last
        # The loop samples forward in time: try the segment of the last call first.
        if not (s[i] <= t < s[i + 1]):
            i = int(np.searchsorted(self._starts, t, side="right") - 1)
            i = min(max(i, 0), len(self.segments) - 1)
            self._last = i
        return i, self.segments[i]

    def sample(self, t: float):
        """(q, qd, qdd) at time t, each shape (3,)."""
        if t >= self.t_end:
            q, qd, qdd = self.segments[-1].sample(self.segments[-1].duration)
            return q, np.zeros(3), np.zeros(3)
        i, seg = self.segment_at(t)
        return seg.sample(t - self._starts_list[i])

    def sample_many(self, ts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``sample`` at many times, (n, 3) each, equal to the scalar calls entry by entry
        (vectorised per segment where the segment can, one call per time otherwise)."""
        ts = np.asarray(ts, float).reshape(-1)
        out = [np.empty((len(ts), 3)) for _ in range(3)]
        after = ts >= self.t_end
        for seg, sel, taus in self._rows_by_segment(ts):
            parts = seg.sample_many(taus)
            for o, v in zip(out, parts):
                o[sel] = v
        if after.any():
            last = self.segments[-1]
            out[0][after] = last.sample(last.duration)[0]
            out[1][after] = 0.0
            out[2][after] = 0.0
        return out[0], out[1], out[2]

    def limit_activity(self, ts) -> tuple[np.ndarray, np.ndarray] | None:
        """For plans with limit-timed segments (:mod:`scara_mj.control.time_optimal`): at
        times ``ts``, the code of the limit nearest to active (1..9, ``LIMIT_NAMES[code - 1]``
        of that module; 0 where no segment carries limits: holds, quintics, after the end) and
        its ratio to the planned limit. None if no segment carries limits."""
        if not any(seg.limit_timed for seg in self.segments):
            return None
        ts = np.asarray(ts, float).reshape(-1)
        code, ratio = np.zeros(len(ts), np.int8), np.zeros(len(ts))
        for seg, sel, taus in self._rows_by_segment(ts):
            if seg.limit_timed:
                r = seg.limit_ratios(taus)
                code[sel] = np.argmax(r, axis=1) + 1
                ratio[sel] = np.max(r, axis=1)
        return code, ratio

    def _rows_by_segment(self, ts: np.ndarray):
        """(segment, indices of ``ts`` inside it, their local times) for each segment that
        has some, times at or after the end left out."""
        seg_of = np.clip(np.searchsorted(self._starts, ts, side="right") - 1, 0, len(self.segments) - 1)
        inside = ts < self.t_end
        for i, seg in enumerate(self.segments):
            sel = np.nonzero((seg_of == i) & inside)[0]
            if sel.size:
                yield seg, sel, ts[sel] - self._starts_list[i]

    def check_ranges(self, params: ScaraParams, n: int = 50, tol: float = 1e-9) -> None:
        """Raise PlanError naming the first segment whose samples leave the joint ranges."""
        lo, hi = params.lower - tol, params.upper + tol
        for seg in self.segments:
            for tau in np.linspace(0.0, seg.duration, n):
                q = seg.sample(tau)[0]
                bad = np.nonzero((q < lo) | (q > hi))[0]
                if bad.size:
                    j = int(bad[0])
                    name = ("theta1", "theta2", "d3")[j]
                    raise PlanError(
                        f"segment {seg.label!r} leaves the {name} range "
                        f"[{params.lower[j]:.4f}, {params.upper[j]:.4f}]: "
                        f"{name} = {q[j]:.4f} at t = {tau:.3f} s into the segment"
                    )


def via_path(points: Sequence[Sequence[float]], durations: Sequence[float], label: str = "via") -> list[Quintic]:
    """Quintic segments through via points with continuous velocity and acceleration.

    Velocities at the inner via points: the mean of the adjacent slopes, or zero where the
    motion reverses (the usual heuristic); accelerations there are zero; rest at both ends.
    Each boundary is shared by the two segments, so q, qd, qdd are continuous.
    """
    P = np.asarray(points, float)
    T = np.asarray(durations, float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2:
        raise PlanError(f"{label}: need >= 2 points of 3 joints, got shape {P.shape}")
    if len(T) != len(P) - 1 or np.any(~np.isfinite(T)) or np.any(T <= 0):
        raise PlanError(f"{label}: need {len(P) - 1} durations > 0, got {list(T)}")
    slopes = np.diff(P, axis=0) / T[:, None]
    V = np.zeros_like(P)
    for i in range(1, len(P) - 1):
        a, b = slopes[i - 1], slopes[i]
        V[i] = np.where(np.sign(a) == np.sign(b), 0.5 * (a + b), 0.0)
    return [Quintic(P[i], P[i + 1], T[i], v0=V[i], vf=V[i + 1], label=f"{label}[{i}]") for i in range(len(P) - 1)]


def min_duration(
    params: ScaraParams, q0, qf, *, v_max=None, a_max=None, torque_fraction: float = 0.8, t_min: float = 0.05
) -> float:
    """Shortest rest-to-rest quintic duration from q0 to qf that keeps ``|qd_i|`` <= v_max_i,
    ``|qdd_i|`` <= a_max_i and the inverse-dynamics torque within ``torque_fraction`` of the
    actuator limits (checked on 101 samples; gravity and springs included).

    A rest-to-rest quintic peaks at ``|qd|`` = 15 h / (8 T) and ``|qdd|`` = 10 h / (sqrt(3) T^2).
    """
    q0, qf = np.asarray(q0, float), np.asarray(qf, float)
    h = np.abs(qf - q0)
    T = t_min
    if v_max is not None:
        T = max(T, float(np.max(15 * h / (8 * np.asarray(v_max, float)))))
    if a_max is not None:
        T = max(T, float(np.max(np.sqrt(10 * h / (math.sqrt(3) * np.asarray(a_max, float))))))
    lim = torque_fraction * np.asarray(params.force_limits)

    def peak_ratio(T):
        seg = Quintic(q0, qf, T)
        r = 0.0
        for tau in np.linspace(0, T, 101):
            q, qd, qdd = seg.sample(tau)
            r = max(r, float(np.max(np.abs(dyn.inverse_dynamics(params, q, qd, qdd)) / lim)))
        return r

    if peak_ratio(MAX_SEGMENT) > 1.0:  # the slowest move a segment can be: at rest, nearly
        raise PlanError(
            f"holding the path needs more than {torque_fraction:.0%} of the force limits "
            f"{list(params.force_limits)} even at rest (gravity or springs)"
        )
    if peak_ratio(T) <= 1.0:
        return T
    lo, hi = T, T
    while peak_ratio(hi) > 1.0:
        lo, hi = hi, hi * 2
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if peak_ratio(mid) > 1.0 else (lo, mid)
    return hi
