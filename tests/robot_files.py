"""Random hinge-hinge-slide robots written as URDF or MJCF files with the quirks of real CAD
exports, for the importer's tests (issue 35): the files the tests read are made here, none
is copied from elsewhere.

A robot is designed in the world frame at the file's zero configuration (joint anchors, link
frames, COMs and inertia tensors), then written with every frame expressed in its parent's:
origins with any rpy (frames turned about the vertical by any angle and by quarter turns
about x and y, so that an axis comes out as local x, y or z, either sign), inertias in
rotated inertial frames, COMs off the links' axes, fixed links lumped onto moving ones, an
optional wrist revolute before or after the prismatic joint, a world link, shuffled element
order and tags an importer must ignore (transmission, gazebo, ros2_control).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

_CUBE = [
    np.array(m, float)
    for m in itertools.product(*[[(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]] * 3)
]
CUBE = [m for m in _CUBE if abs(np.linalg.det(m) - 1) < 1e-12]  # the 24 quarter-turn rotations


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """URDF rpy of R = Rz(y) Ry(p) Rx(r), well conditioned at p = +-pi/2."""
    p = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) > 1e-12:
        return math.atan2(R[2, 1], R[2, 2]), p, math.atan2(R[1, 0], R[0, 0])
    return 0.0, p, math.atan2(-R[0, 1], R[1, 1])


def quat_of(R: np.ndarray) -> tuple[float, float, float, float]:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(-1))
    return tuple(q)


@dataclass
class Link:
    name: str
    R: np.ndarray  # world rotation at q = 0
    o: np.ndarray  # world origin
    mass: float = 0.0
    com: np.ndarray | None = None  # world
    inertia: np.ndarray | None = None  # world axes, about the COM
    inertial_R: np.ndarray | None = None  # the inertial frame's world rotation


@dataclass
class Joint:
    name: str
    kind: str
    parent: str
    child: str
    axis_sign: float = 1.0  # world axis = axis_sign * z
    lower: float = 0.0
    upper: float = 0.0
    effort: float = 0.0
    velocity: float = 0.0
    damping: float = 0.0
    friction: float = 0.0
    extra: str = ""  # raw XML inside the joint (a mimic, ...)
    axis_world: np.ndarray | None = None  # default axis_sign * z

    def axis(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.axis_sign]) if self.axis_world is None else self.axis_world


@dataclass
class Robot:
    links: dict[str, Link] = field(default_factory=dict)
    joints: list[Joint] = field(default_factory=list)
    names: tuple[str, str, str] = ("j1", "j2", "j3")
    wrist: str | None = None
    signs: tuple[int, int, int] = (1, 1, 1)  # the package's q = sign q_file + offset


def _spd(rng, m: float, size: float) -> np.ndarray:
    """A physical inertia tensor about the COM (a box of random sides, randomly turned)."""
    a, b, c = rng.uniform(0.3, 1.0, 3) * size
    d = m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q @ np.diag(d) @ Q.T


def design(
    rng: np.random.Generator,
    *,
    wrist: str | None = None,
    rounded: bool = False,
    extra_links: bool = True,
    scale: float = 1.0,
    bend: float | None = None,
) -> Robot:
    """A random robot. ``wrist``: None, "before" or "after" the prismatic joint; ``rounded``:
    frames turned by quarter turns only (so that a writer may round them as CAD does);
    ``bend``: link 2's angle to link 1 at zero (default random)."""
    turn = (lambda: 0.5 * math.pi * int(rng.integers(0, 4))) if rounded else (lambda: rng.uniform(-math.pi, math.pi))

    def frame() -> np.ndarray:
        return rz(turn()) @ CUBE[int(rng.integers(0, len(CUBE)))]

    r = Robot()
    L1, L2 = rng.uniform(0.1, 0.5) * scale, rng.uniform(0.1, 0.5) * scale
    phi1, phi12 = rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)
    if bend is not None:
        phi12 = phi1 + bend
    base = np.array([*rng.uniform(-0.3, 0.3, 2), rng.uniform(0.0, 0.2)]) * scale
    a1 = base + np.array([0.0, 0.0, rng.uniform(0.2, 0.5) * scale])
    a2 = a1 + np.array([L1 * math.cos(phi1), L1 * math.sin(phi1), rng.uniform(-0.1, 0.1) * scale])
    a3 = a2 + np.array([L2 * math.cos(phi12), L2 * math.sin(phi12), rng.uniform(-0.1, 0.1) * scale])
    u1 = np.array([math.cos(phi1), math.sin(phi1), 0.0])
    u2 = np.array([math.cos(phi12), math.sin(phi12), 0.0])
    n1, n2 = np.array([-u1[1], u1[0], 0.0]), np.array([-u2[1], u2[0], 0.0])
    stroke = rng.uniform(0.05, 0.3) * scale

    def body(name, R, o, mass, com, size):
        inertia = _spd(rng, mass, size)
        return Link(name, R, o, mass, com, inertia, frame() @ rz(rng.uniform(-1, 1)))

    r.links["world"] = Link("world", np.eye(3), np.zeros(3))
    r.links["base_link"] = Link("base_link", frame(), base.copy(), 3.0, base + 0.01, np.eye(3) * 0.1, np.eye(3))
    r.joints.append(Joint("world_fixed", "fixed", "world", "base_link"))
    s = [1 if rng.random() < 0.5 else -1 for _ in range(4)]
    m1, m2, m3 = rng.uniform(0.5, 10.0), rng.uniform(0.3, 6.0), rng.uniform(0.05, 1.0)
    c1 = a1 + rng.uniform(0.2, 0.8) * L1 * u1 + rng.uniform(-0.05, 0.05) * n1 + [0, 0, rng.uniform(-0.05, 0.05)]
    r.links["link1"] = body("link1", frame(), a1, m1, c1, 0.3 * L1)
    r.joints.append(
        Joint("j1", "revolute", "base_link", "link1", s[0], *sorted(rng.uniform(-2.5, 2.5, 2)), 50.0, 3.0, 0.3, 0.1)
    )
    if extra_links:  # a motor cover fixed to link 1
        o = a1 + 0.5 * L1 * u1 + [0, 0, 0.02]
        cm = a1 + rng.uniform(0.3, 0.7) * L1 * u1 + rng.uniform(-0.03, 0.03) * n1
        r.links["link1_cover"] = body("link1_cover", frame(), o, rng.uniform(0.1, 1.0), cm, 0.1 * L1)
        r.joints.append(Joint("link1_cover_fixed", "fixed", "link1", "link1_cover"))
    c2 = a2 + rng.uniform(0.2, 0.8) * L2 * u2 + rng.uniform(-0.05, 0.05) * n2 + [0, 0, rng.uniform(-0.05, 0.05)]
    r.links["link2"] = body("link2", frame(), a2, m2, c2, 0.3 * L2)
    r.joints.append(
        Joint("j2", "revolute", "link1", "link2", s[1], *sorted(rng.uniform(-2.5, 2.5, 2)), 30.0, 3.0, 0.2, 0.05)
    )
    parent = "link2"
    if wrist == "before":
        cw = a3 - rng.uniform(0.0, 0.3) * L2 * u2 + rng.uniform(-0.02, 0.02, 3) * [1, 1, 0]
        r.links["wrist"] = body("wrist", frame(), a3 + [0, 0, 0.01], rng.uniform(0.05, 0.5), cw, 0.05)
        r.joints.append(Joint("jw", "revolute", "link2", "wrist", s[3], -3.0, 3.0, 5.0, 5.0))
        parent, r.wrist = "wrist", "jw"
    top = a3 - np.array([0.0, 0.0, rng.uniform(0.0, 0.05)])
    cq = top + np.array([*rng.uniform(-0.01, 0.01, 2), rng.uniform(0.0, 0.1)])
    r.links["quill"] = body("quill", frame(), top, m3, cq, 0.05)
    lo3 = rng.uniform(-0.1, 0.1)
    r.joints.append(Joint("j3", "prismatic", parent, "quill", s[2], lo3, lo3 + stroke, 100.0, 0.5, 2.0, 1.0))
    last = "quill"
    if wrist == "after":
        o = top - np.array([0.0, 0.0, 0.05])
        cf = o + np.array([*rng.uniform(-0.02, 0.02, 2), -0.01])
        r.links["flange"] = body("flange", frame(), o, rng.uniform(0.02, 0.3), cf, 0.04)
        r.joints.append(Joint("jw", "revolute", "quill", "flange", s[3], -3.0, 3.0, 5.0, 5.0))
        last, r.wrist = "flange", "jw"
    tool = r.links[last].o - np.array([0.0, 0.0, 0.02])
    r.links["tool0"] = Link("tool0", frame(), tool)
    r.joints.append(Joint("tool_fixed", "fixed", last, "tool0"))
    # d3 > 0 lowers the quill: positive q_file moves it along axis_sign * z
    r.signs = (s[0], s[1], -s[2])
    return r


def _num(x: float, rounded: bool) -> str:
    if rounded:
        k = round(x / (0.5 * math.pi))
        if abs(x - k * 0.5 * math.pi) < 1e-9:
            return f"{x:.4f}"  # what CAD writes for pi/2: 1.5708
    return repr(float(x))


def _v(xs, rounded: bool = False) -> str:
    return " ".join(_num(x, rounded) for x in xs)


def urdf(r: Robot, rng: np.random.Generator | None = None, *, rounded: bool = False, junk: bool = True) -> str:
    """The URDF of ``r`` (element order shuffled with ``rng``)."""
    links, joints = [], []
    for lk in r.links.values():
        inner = ""
        if lk.mass > 0:
            Rl = lk.R.T @ lk.inertial_R  # the inertial frame in the link's
            I = lk.inertial_R.T @ lk.inertia @ lk.inertial_R  # noqa: E741
            xyz = lk.R.T @ (lk.com - lk.o)
            inner = (
                f'    <inertial>\n      <origin xyz="{_v(xyz)}" rpy="{_v(rpy_of(Rl))}"/>\n'
                f'      <mass value="{float(lk.mass)!r}"/>\n'
                f'      <inertia ixx="{float(I[0, 0])!r}" ixy="{float(I[0, 1])!r}" ixz="{float(I[0, 2])!r}" '
                f'iyy="{float(I[1, 1])!r}" iyz="{float(I[1, 2])!r}" izz="{float(I[2, 2])!r}"/>\n    </inertial>\n'
            )
        vis = '    <visual><geometry><mesh filename="package://cad/meshes/part.STL"/></geometry></visual>\n'
        links.append(f'  <link name="{lk.name}">\n{inner}{vis if junk else ""}  </link>\n')
    for j in r.joints:
        P, C = r.links[j.parent], r.links[j.child]
        Rrel = P.R.T @ C.R
        xyz = P.R.T @ (C.o - P.o)
        axis = C.R.T @ j.axis()
        body = (
            f'    <parent link="{j.parent}"/>\n    <child link="{j.child}"/>\n'
            f'    <origin xyz="{_v(xyz)}" rpy="{_v(rpy_of(Rrel), rounded)}"/>\n'
        )
        if j.kind != "fixed":
            body += (
                f'    <axis xyz="{_v(np.round(axis, 12) + 0.0)}"/>\n'
                f'    <limit lower="{float(j.lower)!r}" upper="{float(j.upper)!r}" effort="{float(j.effort)!r}" '
                f'velocity="{j.velocity!r}"/>\n'
                f'    <dynamics damping="{j.damping!r}" friction="{j.friction!r}"/>\n'
            )
        joints.append(f'  <joint name="{j.name}" type="{j.kind}">\n{body}{j.extra}  </joint>\n')
    parts = links + joints
    if junk:
        parts += [
            '  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type>'
            '<joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint></transmission>\n',
            '  <gazebo><plugin name="gazebo_ros_control" filename="libgazebo_ros_control.so">'
            "<jointName>j1, j2, j9</jointName></plugin></gazebo>\n",
            '  <ros2_control name="sys" type="system"><hardware><plugin>mock</plugin></hardware>'
            '<joint name="j2"><command_interface name="position"/></joint></ros2_control>\n',
            '  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>\n',
        ]
    if rng is not None:
        order = rng.permutation(len(parts))
        parts = [parts[i] for i in order]
    return (
        '<?xml version="1.0"?>\n<!-- made by tests/robot_files.py -->\n<robot name="cad_scara">\n'
        + "".join(parts)
        + "</robot>\n"
    )


def mjcf(r: Robot) -> str:
    """The MJCF of ``r``: nested bodies with pos/quat in their parent's frame, full inertias
    in rotated inertial frames, hinge/slide joints with local axes."""
    kids: dict[str, list[Joint]] = {}
    for j in r.joints:
        kids.setdefault(j.parent, []).append(j)

    def emit(name: str, depth: int) -> str:
        out = ""
        P = r.links[name]
        for j in kids.get(name, []):
            C = r.links[j.child]
            pad = "  " * depth
            pos, quat = P.R.T @ (C.o - P.o), quat_of(P.R.T @ C.R)
            out += f'{pad}<body name="{C.name}" pos="{_v(pos)}" quat="{_v(quat)}">\n'
            if j.kind != "fixed":
                axis = C.R.T @ j.axis()
                typ = "hinge" if j.kind == "revolute" else "slide"
                out += (
                    f'{pad}  <joint name="{j.name}" type="{typ}" axis="{_v(np.round(axis, 12) + 0.0)}" '
                    f'range="{float(j.lower)!r} {float(j.upper)!r}" limited="true" damping="{j.damping!r}" '
                    f'actuatorfrcrange="{-float(j.effort)!r} {float(j.effort)!r}" actuatorfrclimited="true"/>\n'
                )
            if C.mass > 0:
                Rl = C.R.T @ C.inertial_R
                I = Rl @ (C.inertial_R.T @ C.inertia @ C.inertial_R) @ Rl.T  # noqa: E741 - the body's axes
                full = (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
                out += (
                    f'{pad}  <inertial pos="{_v(C.R.T @ (C.com - C.o))}" mass="{float(C.mass)!r}" '
                    f'fullinertia="{_v(full)}"/>\n'
                )
            out += emit(C.name, depth + 1)
            out += f"{pad}</body>\n"
        return out

    return (
        '<mujoco model="cad_scara">\n  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>\n'
        "  <worldbody>\n" + emit("world", 2) + "  </worldbody>\n</mujoco>\n"
    )
