"""Bring your own SCARA: a URDF or MJCF of a hinge-hinge-slide arm -> :class:`ScaraParams`.

:func:`import_robot` reads the file (URDF: ``xml.etree``; MJCF: MuJoCo's own compiler),
poses every body at the file's reference configuration (URDF: all joints 0; MJCF:
``qpos0``), and recognises the pattern the package models:

* two revolute joints about axes parallel to gravity (vertical; within ``tol`` rad, so that
  CAD's rounded 1.5708 for pi/2 passes), then a prismatic joint along them (the quill);
* any fixed joints and link frames between (any origin xyz and rpy, a joint axis written in
  any local direction, frames flipped by pi), a base offset;
* optionally one more revolute joint about a vertical axis, a wrist before or after the
  prismatic one: it is **locked** at ``lock_at`` (default 0) and its links lumped into link 2
  (a wrist before the slide) or into the quill (after it), which the notes say.

Each group of links that moves together (link 1, link 2, the quill) is lumped into one body:
its mass, the horizontal position of its COM and its moment of inertia about the vertical
through the COM (what acts on a vertical-axis arm; :mod:`scara_mj.model.closed_form`).
URDF ``<limit>`` and ``<dynamics damping friction>`` give the joint ranges, the force limits
(``effort``; 0 means "not given", not a cap), the speed limits, the viscous damping and the
Coulomb friction; MJCF's joint ``range``, ``actuatorfrcrange`` (or a motor's ``forcerange``),
``damping``, ``frictionloss``, ``stiffness``/``springref`` and ``armature`` likewise.

The package's joint coordinates relate to the file's by ``q = sign * q_file + offset``
(:attr:`ImportedRobot.source`, written as the ``[source]`` table of the parameter file). A
file the package cannot model is refused in one line naming the joint or link and what was
expected (:class:`RobotImportError`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .params import ScaraParams

__all__ = ["ImportedRobot", "RobotImportError", "import_robot", "snapped_urdf_text", "BODIES"]

#: The package's moving bodies, base to tool (the keys of ``masses``).
BODIES = ("link1", "link2", "quill")

#: Lengths above this look like millimetres written where URDF and MJCF want metres.
MAX_LENGTH = 20.0

#: Where a file gives no effort, the force limit made up allows this acceleration at the
#: joint's largest inertia, plus its largest gravity load (rad/s^2, rad/s^2, m/s^2).
DEFAULT_ACCELERATION = (20.0, 20.0, 20.0)


class RobotImportError(ValueError):
    """A robot description the package cannot model; the message names the joint or link.
    ``cli``: the same refusal naming the command line's option (``--mass``, ``--lock-at``)
    where the message names an argument of :func:`import_robot`, else None."""

    def __init__(self, message: str, cli: str | None = None):
        super().__init__(message)
        self.cli = cli


@dataclass(frozen=True)
class ImportedRobot:
    """A robot description read into the package's parameters.

    Attributes
    ----------
    params : ScaraParams
        The arm, in the package's conventions (:mod:`scara_mj.model.params`).
    source : dict
        How it maps to the file (the ``[source]`` table, :data:`scara_mj.model.params.SOURCE_SCHEMA`):
        ``file``, ``format``, ``joints`` (the file's joint names in the order theta1, theta2,
        d3), ``sign`` and ``offset`` (q = sign * q_file + offset), ``locked`` and
        ``locked_at`` (a wrist held fixed), ``velocity_limits`` (0: not given), ``base_xyz``
        and ``base_yaw`` (the package's base frame in the file's root frame), ``notes``.
    given_masses : tuple of str
        The package's bodies whose mass came from ``masses`` (the file has no inertial for
        them): :func:`scara_mj.model.validate.compare_with_source` has nothing to compare
        them with.
    """

    params: ScaraParams
    source: dict[str, Any] = field(default_factory=dict)
    given_masses: tuple[str, ...] = ()

    @property
    def notes(self) -> list[str]:
        """What the import decided for you (rounded angles, a locked wrist, made-up limits)."""
        return list(self.source.get("notes", []))

    def to_package(self, q_file) -> np.ndarray:
        """The package's (theta1, theta2, d3) of the file's readings of the three joints (3,)."""
        s, o = np.asarray(self.source["sign"], float), np.asarray(self.source["offset"], float)
        return s * np.asarray(q_file, float) + o

    def to_file(self, q) -> np.ndarray:
        """The file's three joint positions (3,) of the package's ``q``."""
        s, o = np.asarray(self.source["sign"], float), np.asarray(self.source["offset"], float)
        return s * (np.asarray(q, float) - o)


# ---- the common form: joints and bodies posed in the root frame ------------------------------
@dataclass
class _Joint:
    name: str
    kind: str  # revolute, prismatic, fixed, or what the package refuses (floating, ball, ...)
    parent: str
    child: str
    axis: np.ndarray  # unit, root frame, at the reference configuration
    anchor: np.ndarray  # a point of the axis, root frame
    ref: float = 0.0  # the file's coordinate at the reference configuration
    lower: float | None = None
    upper: float | None = None
    effort: float = 0.0  # 0: not given
    velocity: float = 0.0
    damping: float = 0.0
    friction: float = 0.0
    stiffness: float = 0.0
    springref: float = 0.0
    armature: float = 0.0


@dataclass
class _Body:
    name: str
    parent_joint: str | None  # None: the root
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # root frame
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # about the COM, root axes
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))  # the body frame's origin
    has_inertial: bool = False
    written: bool = False  # the file gives it an <inertial> (perhaps of mass 0)


def _floats(text: str | None, n: int, default, where: str) -> np.ndarray:
    if text is None:
        return np.array(default, float)
    try:
        v = np.array([float(x) for x in text.split()], float)
    except ValueError:
        raise RobotImportError(f"{where} = {text!r}: expected {n} numbers") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise RobotImportError(f"{where} = {text!r}: expected {n} finite numbers")
    return v


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    """URDF's rotation of ``rpy``: about the fixed x, then y, then z axis (R = Rz Ry Rx)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", [r, p, y]).as_matrix()


def _quarter_turns(k: int) -> str:
    names = {0: "0", 1: "pi/2", 2: "pi", 3: "3*pi/2", 4: "2*pi"}
    return ("-" if k < 0 else "") + names.get(abs(k), f"{abs(k)}*pi/2")


def _snap(angles: np.ndarray, tol: float, where: str, notes: list[str] | None) -> np.ndarray:
    """Angles within ``tol`` of a multiple of pi/2 taken as it (CAD writes 1.5708, 3.1416)."""
    out = angles.copy()
    for i, a in enumerate(angles):
        k = round(float(a) / (0.5 * math.pi))
        exact = k * 0.5 * math.pi
        off = abs(float(a) - exact)
        if 0.0 < off <= tol:
            out[i] = exact
            if off > 1e-12 and notes is not None:
                notes.append(f"{where} {'rpy'[i]} = {float(a)!r} taken as {_quarter_turns(k)} ({off:.2g} rad off)")
    return out


def _name(el, path: Path, what: str) -> str:
    name = el.get("name")
    if not name:
        raise RobotImportError(f"{path}: a <{what}> without a name")
    return str(name)


def _child_text(el, tag: str, attr: str, default=None):
    sub = el.find(tag)
    return default if sub is None else sub.get(attr, default)


def _num(text: str | None, where: str, default: float = 0.0) -> float:
    return float(_floats(text, 1, (default,), where)[0])


def _urdf_elements(path: Path):
    """(robot element, links by name, joints by name, child link -> joint, the root link),
    with the tree's refusals: duplicates, undeclared links, closed chains, mimic joints,
    floating bases, several roots."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise RobotImportError(f"{path}: not valid XML ({e})") from None
    links: dict[str, Any] = {}
    for el in root.findall("link"):
        name = _name(el, path, "link")
        if name in links:
            raise RobotImportError(f"{path}: link {name!r} is declared twice")
        links[name] = el
    parent_of: dict[str, str] = {}  # child link -> joint name
    joints: dict[str, Any] = {}
    for el in root.findall("joint"):
        name, kind = _name(el, path, "joint"), el.get("type")
        if name in joints:
            raise RobotImportError(f"{path}: joint {name!r} is declared twice")
        parent, child = str(_child_text(el, "parent", "link")), str(_child_text(el, "child", "link"))
        for role, ln in (("parent", parent), ("child", child)):
            if ln not in links:
                raise RobotImportError(f"{path}: joint {name!r}: its {role} link {ln!r} is not declared")
        if child in parent_of:
            raise RobotImportError(
                f"{path}: link {child!r} is the child of joints {parent_of[child]!r} and {name!r}: "
                "a closed chain; expected a tree (an open chain of joints)"
            )
        if el.find("mimic") is not None:
            raise RobotImportError(
                f"{path}: joint {name!r} has <mimic>: a mimic joint (coupled to another); expected independent joints"
            )
        if kind in ("floating", "planar"):
            raise RobotImportError(
                f"{path}: joint {name!r} is {kind!r}: a floating base; expected the arm fixed to its base"
            )
        parent_of[child] = name
        joints[name] = el
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        raise RobotImportError(
            f"{path}: {len(roots)} root links ({', '.join(roots) or 'none: a closed chain'}); expected one"
        )
    return root, links, joints, parent_of, roots[0]


def _urdf_joint(el, name: str, parent: str, parent_pose: np.ndarray, tol: float | None, notes: list[str], path: Path):
    """The joint ``el`` posed in the root frame at zero, and its child link's pose (4, 4)."""
    where = f"{path}: joint {name!r}"
    kind = str(el.get("type"))
    origin = el.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), 3, (0, 0, 0), f"{where} origin xyz")
    rpy = _floats(None if origin is None else origin.get("rpy"), 3, (0, 0, 0), f"{where} origin rpy")
    T = np.eye(4)
    if tol is not None:  # None: the angles as written
        rpy = _snap(rpy, tol, f"joint {name!r} origin", notes)
    T[:3, :3], T[:3, 3] = _rpy(*rpy), xyz
    pose = parent_pose @ T
    axis = _floats(_child_text(el, "axis", "xyz"), 3, (1, 0, 0), f"{where} axis xyz")
    if kind in ("revolute", "continuous", "prismatic") and not np.linalg.norm(axis) > 0:
        raise RobotImportError(f"{where}: axis xyz = 0 0 0; expected a direction")
    axis = axis / (np.linalg.norm(axis) or 1.0)
    child = str(_child_text(el, "child", "link"))
    j = _Joint(
        name, "revolute" if kind == "continuous" else kind, parent, child, pose[:3, :3] @ axis, pose[:3, 3].copy()
    )
    lim = el.find("limit")
    if lim is not None:
        if kind != "continuous":
            for attr in ("lower", "upper"):
                if lim.get(attr) is not None:
                    setattr(j, attr, _num(lim.get(attr), f"{where} limit {attr}"))
        j.effort = _num(lim.get("effort"), f"{where} limit effort")
        j.velocity = _num(lim.get("velocity"), f"{where} limit velocity")
    dyn = el.find("dynamics")
    if dyn is not None:
        j.damping = _num(dyn.get("damping"), f"{where} dynamics damping")
        j.friction = _num(dyn.get("friction"), f"{where} dynamics friction")
    return j, pose


def _urdf_body(name: str, el, pose: np.ndarray, parent_joint: str | None, path: Path) -> _Body:
    """Link ``el``'s inertial in the root frame (mass, COM, inertia tensor about the COM)."""
    b = _Body(name, parent_joint, origin=pose[:3, 3].copy(), com=pose[:3, 3].copy())
    inertial = el.find("inertial")
    if inertial is None:
        return b
    where = f"{path}: link {name!r} inertial"
    o = inertial.find("origin")
    xyz = _floats(None if o is None else o.get("xyz"), 3, (0, 0, 0), f"{where} origin xyz")
    rpy = _floats(None if o is None else o.get("rpy"), 3, (0, 0, 0), f"{where} origin rpy")
    mass = _num(_child_text(inertial, "mass", "value"), f"{where} mass")
    if mass < 0:
        raise RobotImportError(f"{where} mass = {mass!r}: must be >= 0")
    iel = inertial.find("inertia")
    ixx, ixy, ixz, iyy, iyz, izz = (
        0.0 if iel is None else _num(iel.get(k), f"{where} {k}") for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    )
    for k, moment in (("ixx", ixx), ("iyy", iyy), ("izz", izz)):
        if moment < 0:  # a moment about an axis through the COM is a sum of m r^2
            raise RobotImportError(f"{path}: link {name!r}: inertia {k} = {moment!r} about its COM must be >= 0")
    b.written = True
    R = pose[:3, :3] @ _rpy(*rpy)  # the inertial frame's orientation (not snapped: CAD's own)
    b.mass, b.com = mass, pose[:3, :3] @ xyz + pose[:3, 3]
    b.inertia = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
    b.has_inertial = mass > 0
    return b


def _read_urdf(path: Path, tol: float | None, notes: list[str]):
    """The URDF's links and joints posed in its root frame with every joint at 0."""
    root, links, joint_els, parent_of, root_link = _urdf_elements(path)
    children: dict[str, list[str]] = {n: [] for n in links}
    for name, el in joint_els.items():
        children[str(_child_text(el, "parent", "link"))].append(name)
    pose = {root_link: np.eye(4)}
    joints: dict[str, _Joint] = {}
    stack = [root_link]
    while stack:
        ln = stack.pop()
        for jn in children[ln]:
            j, pose[joint_els[jn].find("child").get("link")] = _urdf_joint(
                joint_els[jn], jn, ln, pose[ln], tol, notes, path
            )
            joints[jn] = j
            stack.append(j.child)
    bodies = {ln: _urdf_body(ln, links[ln], pose[ln], parent_of.get(ln), path) for ln in pose}
    return joints, bodies, np.array([0.0, 0.0, -9.81]), root.get("name") or path.stem


def _read_mjcf(path: Path):
    """The MJCF's bodies and joints posed at ``qpos0`` (MuJoCo compiles it:
    :func:`scara_mj.model.mjcf.posed_tree`), in the common form."""
    from .mjcf import posed_tree

    try:
        tree = posed_tree(path)
    except ValueError as e:
        raise RobotImportError(f"{path}: {e}") from None
    if tree["equality"]:
        name, kind = tree["equality"]
        raise RobotImportError(
            f"{path}: equality {name!r} ({kind}): a closed chain or coupled (mimic) joints; "
            "expected an open chain of independent joints"
        )
    joints, bodies = {}, {}
    for jd in tree["joints"]:
        if jd["kind"] == "floating":
            raise RobotImportError(
                f"{path}: joint {jd['name']!r} of body {jd['child']!r} is a free joint: a floating base; "
                "expected the arm fixed to the world"
            )
        if jd["count"] > 1:
            raise RobotImportError(
                f"{path}: body {jd['child']!r} has {jd['count']} joints; expected at most one joint per body"
            )
        fields = {k: v for k, v in jd.items() if k != "count"}
        joints[jd["name"]] = _Joint(**fields)
    for bd in tree["bodies"]:
        bodies[bd["name"]] = _Body(**bd)
    return joints, bodies, tree["gravity"], tree["model"]


# ---- the pattern ---------------------------------------------------------------------------
def _moving_parent(joints: dict[str, _Joint], bodies: dict[str, _Body], j: _Joint) -> str | None:
    """The nearest moving joint above joint ``j`` (None: none, it hangs from the base)."""
    by_child = {jj.child: jj for jj in joints.values()}
    link = j.parent
    while link in by_child:
        jj = by_child[link]
        if jj.kind != "fixed":
            return jj.name
        link = jj.parent
    return None


def _group_of(joints, body: _Body, by_child) -> str | None:
    """The moving joint that carries ``body`` (None: the base)."""
    jn = body.parent_joint
    while jn is not None:
        j = joints[jn]
        if j.kind != "fixed":
            return jn
        parent = j.parent
        jn = by_child[parent].name if parent in by_child else None
    return None


def _lump(items: list[_Body]) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, COM, inertia about the COM) of rigidly joined bodies (root frame)."""
    m = float(sum(b.mass for b in items))
    if m <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = np.sum([b.mass * b.com for b in items], axis=0) / m
    inertia = np.zeros((3, 3))
    for b in items:
        r = b.com - c
        inertia += b.inertia + b.mass * (float(r @ r) * np.eye(3) - np.outer(r, r))
    return m, c, inertia


def _wrap(a: float) -> float:
    return math.remainder(a, 2.0 * math.pi)


@dataclass
class _Vertical:
    """The package's base axes in the root frame: up (the hinges' axis), ex, ey horizontal;
    and gravity in them."""

    up: np.ndarray
    ex: np.ndarray
    ey: np.ndarray
    gravity: tuple[float, float, float]

    def h(self, v) -> np.ndarray:
        """Horizontal coordinates of a root-frame vector, (2,)."""
        return np.array([float(v @ self.ex), float(v @ self.ey)])


def _chain(joints: dict[str, _Joint], bodies: dict[str, _Body], where: str):
    """The moving joints base to tip, (pattern, j1, j2, j3, wrist or None); refused when
    they branch or do not follow revolute, revolute, prismatic (with one optional wrist)."""
    for j in joints.values():
        if j.kind not in ("revolute", "prismatic", "fixed"):
            raise RobotImportError(
                f"{where}: joint {j.name!r} is {j.kind!r}; expected revolute, prismatic or fixed joints"
            )
    chain: list[_Joint] = []
    parent_name: str | None = None
    remaining = {j.name: j for j in joints.values() if j.kind != "fixed"}
    while remaining:
        nxt = [j for j in remaining.values() if _moving_parent(joints, bodies, j) == parent_name]
        if len(nxt) != 1:
            if not nxt:
                raise RobotImportError(f"{where}: joint(s) {', '.join(sorted(remaining))} are not on one chain")
            raise RobotImportError(
                f"{where}: joints {', '.join(repr(j.name) for j in nxt)} branch from the same link; "
                "expected one chain of joints (hinge, hinge, slide)"
            )
        chain.append(nxt[0])
        parent_name = nxt[0].name
        del remaining[parent_name]
    pattern = "".join("R" if j.kind == "revolute" else "P" for j in chain)
    if pattern not in ("RRP", "RRPR", "RRRP"):
        expected = ("revolute", "revolute", "prismatic")
        bad = f"{len(chain)} moving joints"
        for i, j in enumerate(chain[:2] if pattern.startswith("RRR") else chain[:3]):
            if j.kind != expected[i]:
                bad = f"joint {j.name!r} is {j.kind} where the pattern has a {expected[i]} joint"
                break
        listing = ", ".join(f"{j.name!r} ({j.kind})" for j in chain) or "none"
        raise RobotImportError(
            f"{where}: {bad}; expected revolute, revolute, prismatic (and at most one wrist revolute "
            f"about the quill, before or after it); the file's moving joints: {listing}"
        )
    if pattern == "RRRP":
        return pattern, chain[0], chain[1], chain[3], chain[2]
    return pattern, chain[0], chain[1], chain[2], (chain[3] if len(chain) == 4 else None)


def _lock_wrist(joints, bodies, owner: dict, wrist: _Joint | None, j3, lock_at, pattern: str, where, notes) -> float:
    """The wrist (if any) locked at ``lock_at`` (None: 0), its owner set; returns where. A
    ``lock_at`` given for a file without a wrist is refused (it would be ignored)."""
    if wrist is None:
        if lock_at is not None:
            raise RobotImportError(
                f"{where}: lock_at = {lock_at!r}: the file has no wrist joint to lock",
                f"--lock-at: the file {where} has no wrist joint to lock",
            )
        return 0.0
    lock = 0.0 if lock_at is None else float(lock_at)
    owner[wrist.name] = _lock(joints, bodies, wrist, j3, lock, pattern, notes)
    return lock


def _lock(joints, bodies, wrist: _Joint, j3: _Joint, lock_at: float, pattern: str, notes: list[str]) -> str:
    """Lock the wrist at ``lock_at``: what hangs from it turned about its axis from its
    reference; returns the body its links are lumped into (link2 before the slide, else quill)."""
    from scipy.spatial.transform import Rotation

    into = "link2" if pattern == "RRRP" else "quill"
    outside = wrist.lower is not None and wrist.upper is not None and not wrist.lower <= lock_at <= wrist.upper
    notes.append(
        f"wrist joint {wrist.name!r} locked at {lock_at:g} rad{' (outside its limits)' if outside else ''}, "
        f"its links lumped into {into}"
    )
    if lock_at == wrist.ref:
        return into
    u = wrist.axis / np.linalg.norm(wrist.axis)
    R = Rotation.from_rotvec((lock_at - wrist.ref) * u).as_matrix()
    below = _below(joints, bodies, wrist)
    for b in below:
        b.com = R @ (b.com - wrist.anchor) + wrist.anchor
        b.origin = R @ (b.origin - wrist.anchor) + wrist.anchor
        b.inertia = R @ b.inertia @ R.T
    if any(b.name == j3.child for b in below):
        j3.anchor, j3.axis = R @ (j3.anchor - wrist.anchor) + wrist.anchor, R @ j3.axis
    return into


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """The angle between the lines along ``a`` and ``b``, rad in [0, pi/2] (well conditioned
    near 0, where acos of the dot product is not)."""
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), abs(float(a @ b)))


def _vertical(chain: list[_Joint], gravity: np.ndarray, tol: float, snap: bool, where: str, notes: list[str]):
    """The package's base axes: up against gravity (joint 1's axis without gravity), or, with
    ``snap=False``, along joint 1's axis with gravity expressed in them (a tilt up to
    ``tol`` becomes a horizontal part of gravity). A joint axis more than ``tol`` off the
    vertical, or off joint 1's, is refused."""
    gnorm = float(np.linalg.norm(gravity))
    a1 = chain[0].axis / np.linalg.norm(chain[0].axis)
    vertical = -gravity / gnorm if gnorm > 0 else a1
    up = vertical if snap else a1 * (1.0 if a1 @ vertical >= 0 else -1.0)
    for j in chain:
        for ref, what in ((vertical, "the vertical (gravity)"), (up, f"the axis of joint {chain[0].name!r}")):
            tilt = _angle(j.axis, ref)
            if tilt > tol:
                ax = " ".join(f"{x:.4g}" for x in j.axis)
                raise RobotImportError(
                    f"{where}: joint {j.name!r}: its axis ({ax} in the root frame) is {math.degrees(tilt):.3g} deg off "
                    f"{what}; expected every joint axis parallel to gravity within {tol:g} rad"
                )
        tilt = _angle(j.axis, up)
        if tilt > 1e-12:
            off = "the vertical" if snap else f"the axis of joint {chain[0].name!r}"
            notes.append(f"joint {j.name!r}: axis {tilt:.2g} rad off {off}, neglected")
    ex = np.array([1.0, 0.0, 0.0]) - up[0] * up
    if np.linalg.norm(ex) < 1e-6:
        ex = np.array([0.0, 1.0, 0.0]) - up[1] * up
    ex /= np.linalg.norm(ex)
    ey = np.cross(up, ex)
    g = (0.0, 0.0, -gnorm) if snap else (float(gravity @ ex), float(gravity @ ey), float(gravity @ up))
    if not snap and math.hypot(g[0], g[1]) > 0:
        tilt = math.atan2(math.hypot(g[0], g[1]), -g[2])
        notes.append(
            f"joint {chain[0].name!r}: axis {tilt:.2g} rad off the vertical: gravity {list(g)} in the base frame"
        )
    return _Vertical(up, ex, ey, g)


def _geometry(j1: _Joint, j2: _Joint, j3: _Joint, v: _Vertical, where: str):
    """(L1, L2, stroke, unit vectors along link 1 and link 2 (2,)); refused: coaxial joints,
    a quill without limits, lengths that look like millimetres."""
    d12, d23 = v.h(j2.anchor - j1.anchor), v.h(j3.anchor - j2.anchor)
    L1, L2 = float(np.hypot(*d12)), float(np.hypot(*d23))
    for nm, L, ja, jb in (("L1", L1, j1, j2), ("L2", L2, j2, j3)):
        if L < 1e-6:
            raise RobotImportError(
                f"{where}: joints {ja.name!r} and {jb.name!r} are coaxial ({nm} = {L:.3g} m); expected a link "
                "between each hinge and the next axis"
            )
    if j3.lower is None or j3.upper is None:
        raise RobotImportError(f"{where}: joint {j3.name!r} (the quill) has no limits; expected its stroke")
    stroke = float(j3.upper - j3.lower)
    if not stroke > 0:
        raise RobotImportError(
            f"{where}: joint {j3.name!r}: limits [{j3.lower}, {j3.upper}] are empty; expected lower < upper"
        )
    if max(L1, L2, stroke) > MAX_LENGTH:
        raise RobotImportError(
            f"{where}: link lengths L1 = {L1:.4g}, L2 = {L2:.4g}, stroke {stroke:.4g}: longer than "
            f"{MAX_LENGTH:g} m, they look like millimetres; URDF and MJCF lengths are metres (scale by 0.001)"
        )
    return L1, L2, stroke, d12 / L1, d23 / L2


def _fit_range(j: _Joint, s: int, off: float, label: str, where: str, notes: list[str]) -> tuple[float, float]:
    """The package's range of hinge ``j`` (q = s q_file + off) inside [-pi, pi]: shifted by a
    turn if that fits, else clipped (said in the notes)."""
    if j.lower is None or j.upper is None:
        notes.append(f"joint {j.name!r} has no limits: {label} range [-pi, pi]")
        return (-math.pi, math.pi)
    lo, hi = sorted((s * j.lower + off, s * j.upper + off))
    if not hi > lo:
        raise RobotImportError(
            f"{where}: joint {j.name!r}: limits [{j.lower}, {j.upper}] are empty; expected lower < upper"
        )
    for shift in (0.0, 2 * math.pi, -2 * math.pi):
        if lo + shift >= -math.pi and hi + shift <= math.pi:
            return lo + shift, hi + shift
    c_lo, c_hi = max(lo, -math.pi), min(hi, math.pi)
    notes.append(
        f"joint {j.name!r}: {label} range [{lo:.6g}, {hi:.6g}] rad reaches past +-pi; "
        f"clipped to [{c_lo:.6g}, {c_hi:.6g}]"
    )
    return c_lo, c_hi


def _coordinates(j1, j2, j3, v: _Vertical, u1, u12, where: str, notes: list[str]):
    """(signs, offsets, theta1 range, theta2 range, the base frame's yaw): q = sign q_file
    + offset, theta1 from the base x axis (turned by the yaw when the range would reach past
    +-pi), theta2 from link 1, d3 from the top of the stroke, positive down."""
    phi1, phi12 = math.atan2(u1[1], u1[0]), math.atan2(u12[1], u12[0])
    s1 = 1 if j1.axis @ v.up > 0 else -1
    s2 = 1 if j2.axis @ v.up > 0 else -1
    s3 = -1 if j3.axis @ v.up > 0 else 1  # d3 > 0 lowers the quill
    yaw = 0.0
    if j1.lower is not None and j1.upper is not None:
        lo, hi = sorted((s1 * (j1.lower - j1.ref) + phi1, s1 * (j1.upper - j1.ref) + phi1))
        if lo < -math.pi or hi > math.pi:
            yaw = 0.5 * (lo + hi)  # the base frame turned so that theta1's range is centred
            notes.append(f"the base x axis turned by {yaw:.6g} rad about the vertical: theta1's range centred on 0")
    off = (-s1 * j1.ref + phi1 - yaw, -s2 * j2.ref + _wrap(phi12 - phi1), -min(s3 * j3.lower, s3 * j3.upper))
    r1 = _fit_range(j1, s1, off[0], "theta1", where, notes)
    r2 = _fit_range(j2, s2, off[1], "theta2", where, notes)
    return (s1, s2, s3), tuple(float(x) for x in off), r1, r2, yaw


def _lumped(joints, bodies, owner: dict[str, str], frames: dict, masses: dict, v: _Vertical, where, notes):
    """Per package body (link1, link2, quill): (mass, x, y in its link frame, Izz about the
    COM, COM height above its joint's anchor); a body without mass takes ``masses``."""
    by_child = {j.child: j for j in joints.values()}
    groups: dict[str, list[_Body]] = {g: [] for g in BODIES}
    for b in bodies.values():
        g = _group_of(joints, b, by_child)
        if g is not None:  # None: the base, fixed
            groups[owner[g]].append(b)
    out = {}
    for g in BODIES:
        m, com, inertia = _lump(groups[g])
        anchor, u, far = frames[g]
        if m <= 0:
            if g not in masses:
                links = ", ".join(repr(b.name) for b in groups[g]) or "none"
                carrier = [k for k, o in owner.items() if o == g][0]
                zero = [b.name for b in groups[g] if b.written]
                what = (
                    f"<inertial> of mass 0 ({', '.join(map(repr, zero))}); give it a mass"
                    if zero
                    else "a link without <inertial>; add one"
                )
                raise RobotImportError(
                    f"{where}: no mass moves as {g} (link(s) {links}, carried by joint {carrier!r}): {what} "
                    f"or give the mass (masses={{'{g}': KG}}, scara-mj model --from ... --mass {g}=KG)"
                )
            m = float(masses[g])
            if far is None:
                com, izz = anchor.copy(), 0.5 * m * 0.01**2
                notes.append(f"{g}: no inertial in the file; {m:g} kg as a solid 20 mm shaft on the slide axis")
            else:
                L = float(np.hypot(*v.h(far - anchor)))
                com, izz = 0.5 * (anchor + far), m * L * L / 12.0
                notes.append(f"{g}: no inertial in the file; {m:g} kg as a uniform rod between its joint axes")
        elif g in masses:
            why = f"the file gives {g} an inertial ({m:.6g} kg); give masses only for bodies without one"
            raise RobotImportError(f"masses: {g} = {masses[g]!r}: {why}", f"--mass {g}={masses[g]!r}: {why}")
        else:
            izz = float(v.up @ inertia @ v.up)
        rel = v.h(com - anchor)
        x, y = float(rel @ u), float(-rel[0] * u[1] + rel[1] * u[0])
        if far is not None:
            L = float(np.hypot(*v.h(far - anchor)))
            if not -1e-9 * L <= x <= L * (1 + 1e-9):
                raise RobotImportError(
                    f"{where}: {g}'s centre of mass lies {x:.4g} m along the link of length {L:.4g} m, "
                    "beyond its joints; the package models a COM between them (fraction in [0, 1])"
                )
        out[g] = (m, x, y, izz, float((com - anchor) @ v.up))
    return out


def _heights(tool: _Body, j1: _Joint, j3: _Joint, v: _Vertical, d3_ref: float, stroke: float, com_z, notes):
    """(the table's height above joint 1's anchor, base_height, the quill's COM above the
    tool): the tool point on the slide axis at the last link's origin, the table at the root
    frame's origin unless the tool sits below it."""
    tool_z0 = float((tool.origin - j1.anchor) @ v.up) + d3_ref  # at d3 = 0
    root_z = float(-j1.anchor @ v.up)
    base_z = root_z if tool_z0 - root_z > 1e-6 else tool_z0 - stroke - 0.05
    if base_z != root_z:
        notes.append("the tool sits below the root frame at d3 = 0: the table put 5 cm below full stroke")
    return base_z, tool_z0 - base_z, com_z - float((tool.origin - j3.anchor) @ v.up)


def _force_limits(p: ScaraParams, efforts: list[float], names: list[str], notes: list[str]) -> tuple:
    """The files' efforts; where one is not given (0), a made-up limit (said in the notes)."""
    if all(e > 0 for e in efforts):
        return tuple(efforts)
    from . import closed_form as cf

    kc = cf.pack(p)
    gnorm = float(np.linalg.norm(p.gravity))
    peak = [kc[cf.M11C] + 2.0 * math.hypot(kc[cf.B], kc[cf.BY]), kc[cf.M22], kc[cf.M33]]
    grav = [math.hypot(kc[cf.S1], kc[cf.S1Y]) + math.hypot(kc[cf.S2], kc[cf.S2Y]), math.hypot(kc[cf.S2], kc[cf.S2Y])]
    grav.append(kc[cf.M3])
    made = []
    out = list(efforts)
    for i in range(3):
        if out[i] <= 0:
            out[i] = float(peak[i] * DEFAULT_ACCELERATION[i] + grav[i] * gnorm)
            made.append(f"{names[i]!r} {out[i]:.4g}")
    notes.append(
        "effort not given for joint(s) " + ", ".join(made) + f": force limits made up ({DEFAULT_ACCELERATION[0]:g} "
        "rad/s^2 or m/s^2 at the largest inertia, plus gravity); set force_limits to the drives' figures"
    )
    return tuple(out)


def _read(path: Path, tol: float | None, notes: list[str]):
    """(format, joints, bodies, gravity, the robot's name) of a URDF or an MJCF."""
    if path.is_dir():
        raise RobotImportError(f"{path}: a folder, not a file (expected a URDF or an MJCF)")
    if not path.is_file():
        raise RobotImportError(f"{path}: no such file (expected a URDF or an MJCF)")
    try:
        tag = ET.parse(path).getroot().tag
    except ET.ParseError as e:
        raise RobotImportError(f"{path}: not valid XML ({e})") from None
    except OSError as e:
        raise RobotImportError(f"{path}: cannot be read ({e.strerror})") from None
    if tag == "robot":
        return ("urdf", *_read_urdf(path, tol, notes))
    if tag == "mujoco":
        return ("mjcf", *_read_mjcf(path))
    raise RobotImportError(f"{path}: the root element is <{tag}>: neither a URDF (<robot>) nor an MJCF (<mujoco>)")


def _check_options(masses, lock_at, tol) -> dict[str, float]:
    if not (isinstance(tol, (int, float)) and 0.0 < tol <= 0.1):
        raise RobotImportError(f"tol = {tol!r}: must lie in (0, 0.1] rad")
    if lock_at is not None and (
        isinstance(lock_at, bool) or not isinstance(lock_at, (int, float)) or not math.isfinite(lock_at)
    ):
        why = "expected a finite number (rad)"
        raise RobotImportError(f"lock_at = {lock_at!r}: {why}", f"--lock-at = {lock_at!r}: {why}")
    masses = dict(masses or {})
    for k, v in masses.items():
        if k not in BODIES:
            why = f"unknown body {k!r}; choose among {', '.join(BODIES)}"
            raise RobotImportError(f"masses: {why}", f"--mass {k}={v!r}: {why}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            why = "must be a number > 0 (kg)"
            raise RobotImportError(f"masses: {k} = {v!r}: {why}", f"--mass {k}={v!r}: {why}")
    return masses


def import_robot(
    path: str | Path,
    *,
    masses: Mapping[str, float] | None = None,
    lock_at: float | None = None,
    tol: float = 1e-4,
    snap: bool = True,
    name: str | None = None,
) -> ImportedRobot:
    """Read a URDF or MJCF of a hinge-hinge-slide arm into the package's parameters.

    Parameters
    ----------
    path : str or Path
        A URDF (``.urdf``, or any file whose root element is ``<robot>``) or an MJCF
        (``.xml`` / ``.mjcf`` with a ``<mujoco>`` root).
    masses : mapping of str to float, optional
        Masses (kg) of the package's bodies (:data:`BODIES`: ``link1``, ``link2``, ``quill``)
        whose links carry no inertial in the file (a kinematics-only description). Such a
        body becomes a uniform rod between its joint axes (link 1, link 2; moment m L^2/12
        about its middle) or a solid 20 mm shaft on the slide axis (the quill); the notes say
        so.
    lock_at : float, optional
        The file's coordinate (rad) at which a wrist joint about the quill is held fixed
        (default 0); refused for a file without a wrist.
    tol : float
        Largest angle (rad) between a joint axis and the vertical (gravity), and largest
        departure of a URDF origin angle from a multiple of pi/2 that is taken as rounding
        (``1.5708`` for pi/2).
    snap : bool
        True (default): URDF origin angles within ``tol`` of a multiple of pi/2 are taken as
        it, and the hinges' axis as the vertical (gravity (0, 0, -g)); the notes name each.
        False: the angles as written, the base frame's z along joint 1's axis, and gravity
        expressed in it (a small tilt of the whole arm becomes a horizontal part of gravity,
        exact; the other joints' departures from joint 1's axis are neglected).
    name : str, optional
        The parameters' name (default: the robot's name in the file).

    Returns
    -------
    ImportedRobot
        The parameters and the ``[source]`` mapping to the file's joints.

    Raises
    ------
    RobotImportError
        (a ``ValueError``) when the file is not such an arm, in one line naming the joint or
        link: a tilted or non-parallel axis, a floating base, a closed chain or a mimic
        joint, a moving link without inertial (and no ``masses``), a joint type or count
        outside the pattern, lengths that look like millimetres, a missing file.
    """
    path = Path(path)
    masses = _check_options(masses, lock_at, tol)
    notes: list[str] = []
    fmt, joints, bodies, gravity, robot_name = _read(path, tol if snap else None, notes)
    where = str(path)
    pattern, j1, j2, j3, wrist = _chain(joints, bodies, where)
    owner = {j1.name: "link1", j2.name: "link2", j3.name: "quill"}
    lock = _lock_wrist(joints, bodies, owner, wrist, j3, lock_at, pattern, where, notes)
    v = _vertical([j for j in (j1, j2, wrist, j3) if j is not None], gravity, tol, snap, where, notes)
    L1, L2, stroke, u1, u12 = _geometry(j1, j2, j3, v, where)
    sign, off, t1_range, t2_range, yaw = _coordinates(j1, j2, j3, v, u1, u12, where, notes)
    frames = {
        "link1": (j1.anchor, u1, j2.anchor),
        "link2": (j2.anchor, u12, j3.anchor),
        "quill": (j3.anchor, u12, None),
    }
    lumped = _lumped(joints, bodies, owner, frames, masses, v, where, notes)
    (m1, x1, y1, i1, _), (m2, x2, y2, i2, _), (m3, x3, y3, i3, z3) = (lumped[g] for g in BODIES)
    tool = bodies[wrist.child if wrist is not None and pattern == "RRPR" else j3.child]
    base_z, base_height, quill_com_above_tool = _heights(tool, j1, j3, v, sign[2] * j3.ref + off[2], stroke, z3, notes)
    trio = (j1, j2, j3)
    fields: dict[str, Any] = dict(
        link1_length=L1,
        link2_length=L2,
        quill_length=max(stroke, 2.0 * quill_com_above_tool),  # its COM at mid-length
        link1_mass=m1,
        link2_mass=m2,
        quill_mass=m3,
        link1_com=min(max(x1 / L1, 0.0), 1.0),
        link2_com=min(max(x2 / L2, 0.0), 1.0),
        link1_inertia=i1,
        link2_inertia=i2,
        quill_inertia=i3,
        link1_com_lateral=y1,
        link2_com_lateral=y2,
        quill_com_x=x3,
        quill_com_y=y3,
        base_height=base_height,
        stiffness=tuple(j.stiffness for j in trio),
        spring_ref=tuple(float(s * j.springref + o) if j.stiffness else 0.0 for s, j, o in zip(sign, trio, off)),
        damping=tuple(j.damping for j in trio),
        frictionloss=tuple(j.friction for j in trio),
        armature=tuple(j.armature for j in trio),
        theta1_range=t1_range,
        theta2_range=t2_range,
        d3_range=(0.0, stroke),
        gravity=v.gravity,
        name=name or robot_name,
    )
    try:
        p = ScaraParams(**fields)
    except ValueError as e:
        raise RobotImportError(f"{where}: the imported parameters are not valid: {e}") from None
    p = p.replace(force_limits=_force_limits(p, [j.effort for j in trio], [j.name for j in trio], notes))
    source = {
        "file": str(path),
        "format": fmt,
        "joints": [j.name for j in trio],
        "sign": list(sign),
        "offset": list(off),
        "locked": [wrist.name] if wrist is not None else [],
        "locked_at": [lock] if wrist is not None else [],
        "velocity_limits": [max(j.velocity, 0.0) for j in trio],
        "base_xyz": [float(x) for x in j1.anchor + base_z * v.up],
        "base_yaw": float(yaw + math.atan2(float(v.ex[1]), float(v.ex[0]))),
        "notes": notes,
    }
    return ImportedRobot(p, source, tuple(g for g in BODIES if g in masses))


def _below(joints, bodies, j: _Joint) -> list[_Body]:
    """The bodies at or below joint ``j``'s child."""
    by_child = {jj.child: jj for jj in joints.values()}
    out = []
    for b in bodies.values():
        link = b.name
        while link is not None:
            if link == j.child:
                out.append(b)
                break
            link = by_child[link].parent if link in by_child else None
    return out


# ---- the imported parameters against the original file ----------------------------------------
def snapped_urdf_text(path: str | Path, tol: float = 1e-4) -> str:
    """The URDF at ``path`` with its joint origins' angles snapped as :func:`import_robot`
    takes them (within ``tol`` of a multiple of pi/2), nothing else changed: the robot the
    imported parameters describe exactly."""
    tree = ET.parse(path)
    for el in tree.getroot().findall("joint"):
        o = el.find("origin")
        if o is not None and o.get("rpy") is not None:
            rpy = _snap(_floats(o.get("rpy"), 3, (0, 0, 0), "rpy"), tol, "", None)
            o.set("rpy", " ".join(repr(float(x)) for x in rpy))
    return ET.tostring(tree.getroot(), encoding="unicode")
