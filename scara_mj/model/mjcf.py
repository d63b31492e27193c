"""ScaraParams -> MJCF text -> ``mujoco.MjModel``.

The generated model has exactly the parameters' inertial values (explicit ``<inertial>``,
``inertiafromgeom="false"``), hinge-hinge-slide joints (the slide axis points down, so
d3 is positive downwards, as in the DH table), a ``tool`` site at the quill tip whose frame
is Rz(t1 + t2) Rx(pi), joint ranges, springs and dampers, ``motor`` actuators with force
limits, a table that does not collide with the arm, and cameras.

Only the vertical (zz) inertia of the links and the horizontal position of their COMs
enter the dynamics (every axis is vertical); the other two principal moments are chosen so
that MuJoCo's triangle inequality holds.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .kinematics import layout
from .params import JOINT_NAMES, ScaraParams

__all__ = [
    "BodyFrame",
    "body_frames",
    "mjcf_text",
    "build_model",
    "write_model",
    "SceneObject",
    "ScenePad",
    "JOINT_NAMES",
    "ACTUATOR_NAMES",
    "ARM_GEOMS",
    "check_colliding",
    "lookat_xyaxes",
    "posed_tree",
]

ACTUATOR_NAMES = ("tau1", "tau2", "f3")
#: The arm's bodies and their geoms: what ``mjcf_text(colliding=...)`` names and switches on.
#: (The payload's marker sphere is a picture of a mass, never a shape that touches.)
ARM_GEOMS = {
    "link1": ("link1_geom",),
    "link2": ("elbow_geom", "link2_geom", "wrist_geom", "sleeve_geom"),
    "quill": ("quill_geom", "gripper_geom"),
}
# contype / conaffinity of an arm geom: none by default (the arm passes through everything, as
# in the paper's scenarios); a colliding one has contype 2 and conaffinity 1, so it touches the
# table and the objects (contype 1, conaffinity 1) but never another arm geom (2 & 1 == 0): the
# folded arm's links overlap in space, and the real arm's links pass above one another.
_NO_CONTACT = 'contype="0" conaffinity="0"'
_ARM_CONTACT = 'contype="2" conaffinity="1"'


def check_colliding(bodies, label: str = "colliding") -> tuple[str, ...]:
    """``bodies`` as a tuple of arm body names (the keys of :data:`ARM_GEOMS`).

    Parameters
    ----------
    bodies : tuple or list of str
        Names among ``"link1"``, ``"link2"``, ``"quill"``.
    label : str
        What the message calls them (``"colliding"``, ``"world 'w': contacts"``).

    Raises
    ------
    ValueError
        Not a tuple or list of strings, or a name that is not an arm body.
    """
    if isinstance(bodies, str) or not isinstance(bodies, (tuple, list)) or not all(isinstance(b, str) for b in bodies):
        raise ValueError(f"{label} = {bodies!r}: expected a tuple of arm body names (link1, link2, quill)")
    unknown = [b for b in bodies if b not in ARM_GEOMS]
    if unknown:
        raise ValueError(
            f"{label} = {tuple(bodies)!r}: {unknown[0]!r} is not an arm body; choose from link1, link2, quill"
        )
    return tuple(bodies)


@dataclass(frozen=True)
class SceneObject:
    """A free box on the table (a free joint, its ``mass`` and the inertia of a uniform box):
    contacts move it (the table's, the other objects', and those of the arm's bodies a scene
    makes colliding: :func:`mjcf_text`'s ``colliding``), and a weld ``grasp_<name>`` to the
    quill (inactive) can carry it. Sizes are half-extents, m; ``friction`` is its sliding
    friction coefficient (MuJoCo takes the larger of two touching geoms')."""

    name: str
    pos: tuple[float, float, float]
    half_size: tuple[float, float, float] = (0.012, 0.012, 0.015)
    mass: float = 0.05
    friction: float = 1.0
    rgba: tuple[float, float, float, float] = (0.85, 0.35, 0.2, 1.0)


@dataclass(frozen=True)
class ScenePad:
    """A place station: a thin coloured pad on the table (visual only)."""

    name: str
    pos: tuple[float, float]
    radius: float = 0.02
    rgba: tuple[float, float, float, float] = (0.2, 0.7, 0.3, 0.6)


def _f(x: float) -> str:
    # repr gives the shortest string that round-trips: the MJCF holds the exact values.
    return repr(float(x))


def _v(xs) -> str:
    return " ".join(_f(x) for x in xs)


def lookat_xyaxes(pos, target, up=(0.0, 0.0, 1.0)) -> tuple[float, ...]:
    """MJCF ``xyaxes`` of a camera at ``pos`` looking at ``target``."""
    pos, target, up = (np.asarray(v, float) for v in (pos, target, up))
    fwd = target - pos
    fwd /= np.linalg.norm(fwd)
    x = np.cross(fwd, up)
    x /= np.linalg.norm(x)
    y = np.cross(x, fwd)
    return tuple(np.round(np.concatenate([x, y]), 6))


@dataclass(frozen=True)
class BodyFrame:
    """One body of the arm: its frame's position in its parent's (m), its joint's axis
    there, and its inertial: COM in its own frame (m), mass (kg), principal inertias about
    the COM along the frame's axes (kg m^2). The one convention the MJCF and the URDF share."""

    parent: str
    pos: tuple[float, float, float]
    axis: tuple[float, float, float]
    com: tuple[float, float, float]
    mass: float
    diaginertia: tuple[float, float, float]


def body_frames(p: ScaraParams) -> dict[str, BodyFrame]:
    """The arm's bodies (link1, link2, quill; the payload, if any, is fixed at the tool point)
    as :class:`BodyFrame`: link frames at their joint axes, x along the link, z up; the quill's
    frame at the tool point, its slide axis down (d3 > 0 lowers the tool)."""
    lay = layout(p)
    L1, L2, L3 = p.link1_length, p.link2_length, p.quill_length
    I1, I2 = p.link1_inertia, p.link2_inertia
    # Rod-like links: small inertia about their own long axis, zz about the vertical.
    iq_side = p.quill_mass * L3 * L3 / 12.0 + 0.5 * p.quill_inertia
    return {
        "link1": BodyFrame(
            "base", (0.0, 0.0, lay.link1_z), (0.0, 0.0, 1.0), (p.link1_com * L1, p.link1_com_lateral, 0.0),
            p.link1_mass, (0.05 * I1, I1, I1),
        ),
        "link2": BodyFrame(
            "link1", (L1, 0.0, lay.link2_z - lay.link1_z), (0.0, 0.0, 1.0), (p.link2_com * L2, p.link2_com_lateral, 0.0),
            p.link2_mass, (0.05 * I2, I2, I2),
        ),
        "quill": BodyFrame(
            "link2", (L2, 0.0, lay.tool_z0 - lay.link2_z), (0.0, 0.0, -1.0),
            (p.quill_com_x, p.quill_com_y, lay.quill_com_offset), p.quill_mass, (iq_side, iq_side, p.quill_inertia),
        ),
    }  # fmt: skip


def mjcf_text(
    p: ScaraParams,
    *,
    timestep: float = 0.0005,
    integrator: str = "RK4",
    objects: tuple[SceneObject, ...] = (),
    pads: tuple[ScenePad, ...] = (),
    weld_solref: tuple[float, float] = (0.002, 1.0),
    sleep: bool = False,
    sleep_tolerance: float = 1e-4,
    energy: bool = True,
    colliding: tuple[str, ...] = (),
) -> str:
    """MJCF of the arm (and an optional pick-and-place scene) for parameters ``p``.

    Parameters
    ----------
    timestep : float
        Physics step, s.
    integrator : {"RK4", "Euler", "implicit", "implicitfast"}
    objects, pads : scene contents for pick-and-place; each object gets a free joint and a
        weld equality ``grasp_<name>`` (inactive) to the quill.
    weld_solref : (timeconst, dampratio) of the grasp welds: stiff, so the carried object
        does not lag behind the tool.
    sleep : bool
        Enable MuJoCo's sleeping (``<flag sleep="enable"/>``): objects at rest (speed below
        ``sleep_tolerance`` for 10 steps) drop out of collision and the solver until
        something touches them. The arm never sleeps (it is actuated). MuJoCo does not
        sleep with RK4.
    sleep_tolerance : float
        m/s (MuJoCo's default is 1e-3). 1e-4 is below the speed at which a box dropped on
        the table creeps back out of its contact penetration, so the box does not fall
        asleep still too deep, as it did at MuJoCo's default (docs/guide/speed.md).
    energy : bool
        Compute kinetic and potential energy every step (``<flag energy>``; the energy
        checks use it, the fast loop does not need it).
    colliding : tuple of str
        The arm's bodies (of ``"link1"``, ``"link2"``, ``"quill"``; :data:`ARM_GEOMS`) whose
        geoms collide with the table and the objects (never with each other). Default none:
        the arm passes through everything, and the text is that of earlier versions byte
        for byte.

    Raises
    ------
    ValueError
        An option out of its range, or a name in ``colliding`` that is not an arm body.
    """
    if integrator not in ("RK4", "Euler", "implicit", "implicitfast"):
        raise ValueError(f"integrator = {integrator!r}: choose RK4, Euler, implicit or implicitfast")
    if sleep and integrator == "RK4":
        raise ValueError(
            "sleep = True: MuJoCo does not put bodies to sleep under RK4 (seen with 4.0.1); "
            "choose integrator 'implicitfast', 'implicit' or 'Euler'"
        )
    if not (0.0 < sleep_tolerance <= 0.1):
        raise ValueError(f"sleep_tolerance = {sleep_tolerance!r}: must lie in (0, 0.1] m/s")
    if not (1e-6 <= timestep <= 0.01):
        raise ValueError(f"timestep = {timestep!r}: must lie in [1e-6, 0.01] s")
    colliding = check_colliding(colliding)
    touching = {g for b in colliding for g in ARM_GEOMS[b]}
    col = lambda geom: _ARM_CONTACT if geom in touching else _NO_CONTACT
    sleep_opt = f' sleep_tolerance="{_f(sleep_tolerance)}"' if sleep else ""
    sleep_flag = ' sleep="enable"' if sleep else ""
    lay = layout(p)
    L1, L2, L3 = p.link1_length, p.link2_length, p.quill_length
    reach = L1 + L2
    bodies = body_frames(p)
    in1, in2, inq = (bodies[b].diaginertia for b in ("link1", "link2", "quill"))
    k, kref, damp, lim = p.stiffness, p.spring_ref, p.damping, p.force_limits
    arm, fric = p.armature, p.frictionloss
    ranges = (p.theta1_range, p.theta2_range, p.d3_range)

    # Looking from +x and above, so the column stands behind the work area, not in front.
    cam_target = (0.05 * reach, 0.25 * reach, 0.4 * lay.link2_z)
    cam_pos = (2.9 * reach + 0.1, -1.3 * reach, lay.link1_z + 0.9 * reach)
    top_pos = (0.0, 0.0, lay.link1_z + 3.0 * reach + 0.3)

    payload = ""
    if p.payload_mass > 0.0 or p.payload_inertia > 0.0:
        ip = p.payload_inertia
        side = max(ip, 1e-9)
        payload = (
            f'\n            <body name="payload" pos="0 0 0">'
            f'\n              <inertial pos="0 0 0" mass="{_f(p.payload_mass)}" '
            f'diaginertia="{_v((side, side, ip))}"/>'
            f'\n              <geom type="sphere" size="0.012" rgba="0.9 0.7 0.1 1" '
            f'contype="0" conaffinity="0" mass="0"/>'
            f"\n            </body>"
        )

    joint = lambda i, typ, axis: (
        f'<joint name="{JOINT_NAMES[i]}" type="{typ}" axis="{axis}" limited="true" '
        f'range="{_v(ranges[i])}" stiffness="{_f(k[i])}" springref="{_f(kref[i])}" '
        f'damping="{_f(damp[i])}"'
        + (f' armature="{_f(arm[i])}"' if arm[i] else "")
        + (f' frictionloss="{_f(fric[i])}"' if fric[i] else "")
        + "/>"
    )

    obj_xml = []
    weld_xml = []
    for o in objects:
        iz = o.mass * (o.half_size[0] ** 2 + o.half_size[1] ** 2) / 3.0
        ix = o.mass * (o.half_size[1] ** 2 + o.half_size[2] ** 2) / 3.0
        iy = o.mass * (o.half_size[0] ** 2 + o.half_size[2] ** 2) / 3.0
        obj_xml.append(
            f'    <body name="{o.name}" pos="{_v(o.pos)}">\n'
            f'      <freejoint name="{o.name}_free"/>\n'
            f'      <inertial pos="0 0 0" mass="{_f(o.mass)}" diaginertia="{_v((ix, iy, iz))}"/>\n'
            f'      <geom name="{o.name}_geom" type="box" size="{_v(o.half_size)}" rgba="{_v(o.rgba)}" '
            f'friction="{_f(o.friction)} 0.005 0.0001" contype="1" conaffinity="1" condim="4"/>\n'
            f'      <site name="{o.name}_top" pos="0 0 {_f(o.half_size[2])}" size="0.002"/>\n'
            f"    </body>"
        )
        weld_xml.append(
            f'    <weld name="grasp_{o.name}" body1="quill" body2="{o.name}" active="false" '
            f'solref="{_v(weld_solref)}" solimp="0.99 0.999 0.001 0.5 2"/>'
        )
    pad_xml = [
        f'    <geom name="{pd.name}" type="cylinder" size="{_f(pd.radius)} 0.0005" '
        f'pos="{_f(pd.pos[0])} {_f(pd.pos[1])} 0.0005" rgba="{_v(pd.rgba)}" contype="0" conaffinity="0"/>'
        for pd in pads
    ]
    motors = [
        f'    <motor name="{ACTUATOR_NAMES[i]}" joint="{JOINT_NAMES[i]}" gear="1" '
        f'ctrlrange="{_f(-lim[i])} {_f(lim[i])}" forcerange="{_f(-lim[i])} {_f(lim[i])}"/>'
        for i in range(3)
    ]
    equality = ("  <equality>\n" + "\n".join(weld_xml) + "\n  </equality>\n") if weld_xml else ""

    return f"""<mujoco model="scara_{p.name}">
  <!-- Generated by scara_mj.model.mjcf from ScaraParams (preset "{p.name}"). Do not edit by hand. -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{_f(timestep)}" integrator="{integrator}" gravity="{_v(p.gravity)}"{sleep_opt}>
    <flag energy="{"enable" if energy else "disable"}"{sleep_flag}/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="1024"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.78" rgb2="0.12 0.14 0.18" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.80" rgb2="0.74 0.74 0.72" width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="8 8" reflectance="0" specular="0.1" shininess="0.2"/>
    <material name="link" rgba="0.25 0.45 0.75 1"/>
    <material name="joint" rgba="0.32 0.33 0.36 1" specular="0.3"/>
    <material name="quill" rgba="0.75 0.75 0.78 1"/>
  </asset>
  <worldbody>
    <light name="key" pos="{_v((0.5 * reach, -reach, 2.0))}" dir="-0.2 0.4 -1" diffuse="0.8 0.8 0.8" cutoff="30" castshadow="true"/>
    <light name="fill" pos="{_v((-reach, reach, 1.5))}" dir="0.3 -0.3 -1" diffuse="0.35 0.35 0.35" castshadow="false"/>
    <camera name="overview" pos="{_v(cam_pos)}" xyaxes="{_v(lookat_xyaxes(cam_pos, cam_target))}" fovy="45"/>
    <camera name="top" pos="{_v(top_pos)}" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <geom name="table" type="box" size="{_v((1.6 * reach + 0.1, 1.6 * reach + 0.1, 0.02))}" pos="0 0 -0.02" material="table" contype="1" conaffinity="1" friction="1 0.005 0.0001"/>
    <geom name="column" type="cylinder" size="0.028 {_f(0.5 * lay.link1_z)}" pos="0 0 {_f(0.5 * lay.link1_z)}" material="joint" contype="0" conaffinity="0" mass="0"/>
{chr(10).join(pad_xml)}
    <body name="link1" pos="{_v(bodies["link1"].pos)}">
      {joint(0, "hinge", "0 0 1")}
      <inertial pos="{_v(bodies["link1"].com)}" mass="{_f(bodies["link1"].mass)}" diaginertia="{_v(in1)}"/>
      <geom name="link1_geom" type="capsule" fromto="0 0 0 {_f(L1)} 0 0" size="0.018" material="link" {col("link1_geom")} mass="0"/>
      <body name="link2" pos="{_v(bodies["link2"].pos)}">
        {joint(1, "hinge", "0 0 1")}
        <inertial pos="{_v(bodies["link2"].com)}" mass="{_f(bodies["link2"].mass)}" diaginertia="{_v(in2)}"/>
        <geom name="elbow_geom" type="cylinder" fromto="0 0 -0.012 0 0 {_f(lay.link1_z - lay.link2_z + 0.012)}" size="0.022" material="joint" {col("elbow_geom")} mass="0"/>
        <geom name="link2_geom" type="capsule" fromto="0 0 0 {_f(L2)} 0 0" size="0.016" material="link" {col("link2_geom")} mass="0"/>
        <geom name="wrist_geom" type="cylinder" fromto="{_f(L2)} 0 -0.02 {_f(L2)} 0 0.02" size="0.02" material="joint" {col("wrist_geom")} mass="0"/>
        <!-- Visual guide sleeve of the quill (massless): the shaft slides out of it. -->
        <geom name="sleeve_geom" type="cylinder" fromto="{_f(L2)} 0 {_f(-p.d3_range[1] + 0.005)} {_f(L2)} 0 0" size="0.011" material="joint" {col("sleeve_geom")} mass="0"/>
        <body name="quill" pos="{_v(bodies["quill"].pos)}">
          {joint(2, "slide", "0 0 -1")}
          <inertial pos="{_v(bodies["quill"].com)}" mass="{_f(bodies["quill"].mass)}" diaginertia="{_v(inq)}"/>
          <geom name="quill_geom" type="cylinder" fromto="0 0 0.004 0 0 {_f(L3)}" size="0.008" material="quill" {col("quill_geom")} mass="0"/>
          <geom name="gripper_geom" type="box" size="0.014 0.014 0.004" pos="0 0 0.004" material="joint" {col("gripper_geom")} mass="0"/>
          <site name="tool" pos="0 0 0" quat="0 1 0 0" size="0.004" rgba="1 0.2 0.2 1"/>{payload}
        </body>
      </body>
    </body>
{chr(10).join(obj_xml)}
  </worldbody>
{equality}  <actuator>
{chr(10).join(motors)}
  </actuator>
</mujoco>
"""


#: Parameter fields that enter the compiled model only as these arrays, written by
#: :func:`build_model` into a copy of a model compiled once for the other fields
#: (``payload_mass`` only while it stays positive: zero removes the payload body).
IN_PLACE_FIELDS = ("damping", "frictionloss", "armature", "payload_mass")
_TEMPLATES: dict[str, tuple] = {}  # MJCF text of the canonical parameters -> (MjModel, MjData)
_TEMPLATE_CAPACITY = 16
_TEMPLATE_LOCK = threading.Lock()


def _canonical(p: ScaraParams) -> ScaraParams:
    """``p`` with the fields of :data:`IN_PLACE_FIELDS` at fixed values of the same structure."""
    zero = (0.0, 0.0, 0.0)
    return p.replace(damping=zero, frictionloss=zero, armature=zero, payload_mass=1.0 if p.payload_mass > 0.0 else 0.0)


def build_model(p: ScaraParams, **kwargs):
    """``mujoco.MjModel`` for parameters ``p`` (keyword arguments as :func:`mjcf_text`).

    MuJoCo's compiler runs once per structure (the MJCF of ``p`` with the fields of
    :data:`IN_PLACE_FIELDS` at fixed values, kept for the last 16 structures of the
    process); each call returns a copy of that model with ``p``'s damping, Coulomb friction,
    armature and payload mass written into ``dof_damping``, ``dof_frictionloss``,
    ``dof_armature`` and ``body_mass`` and the derived constants recomputed
    (``mj_setConst``): the same model, array for array, as compiling ``p``'s own MJCF
    (tests compare every field), in about a tenth of the time. A sweep over those fields or
    a reset of an environment no longer pays for a compile."""
    import copy

    import mujoco

    base = _canonical(p)
    text = mjcf_text(base, **kwargs)
    with _TEMPLATE_LOCK:
        entry = _TEMPLATES.pop(text, None)
        if entry is None:
            tm = mujoco.MjModel.from_xml_string(text)
            entry = (tm, mujoco.MjData(tm))
        _TEMPLATES[text] = entry  # most recent last
        while len(_TEMPLATES) > _TEMPLATE_CAPACITY:
            del _TEMPLATES[next(iter(_TEMPLATES))]
        tm, td = entry
        m = copy.copy(tm)
        m.dof_damping[:3] = p.damping
        m.dof_frictionloss[:3] = p.frictionloss
        m.dof_armature[:3] = p.armature
        if p.payload_mass > 0.0:
            m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")] = p.payload_mass
        # the template's MjData is scratch of the right sizes (mj_setConst runs the model at
        # qpos0 in it); the lock keeps two threads from sharing it
        mujoco.mj_setConst(m, td)
    # the compiler's two statistics of the masses (the solver scales its tolerance by the
    # first), summed in its order: mean diagonal of M at qpos0, mean body mass
    total = 0.0
    for x in m.dof_M0:
        total += float(x)
    m.stat.meaninertia = total / m.nv
    total = 0.0
    for x in m.body_mass[1:]:
        total += float(x)
    m.stat.meanmass = total / (m.nbody - 1)
    return m


def write_model(p: ScaraParams, path: str | Path, **kwargs) -> Path:
    """Write the MJCF atomically (temporary file, then rename)."""
    from ..atomic import atomic_write_text

    return atomic_write_text(path, mjcf_text(p, **kwargs))


def posed_tree(path: str | Path) -> dict:
    """An MJCF's body tree compiled by MuJoCo and posed at ``qpos0``, as plain data (what
    :func:`scara_mj.model.importer.import_robot` reads).

    Returns
    -------
    dict
        ``model`` (its name), ``gravity`` (3,) m/s^2, ``equality`` ((name, kind) of the
        first equality constraint, or None), ``joints``: one dict a body (its joint, or a
        ``fixed`` weld to its parent: name, kind, parent, child, axis and anchor in the
        world frame, ref = qpos0, lower/upper (None: unlimited), effort (the joint's
        ``actuatorfrcrange`` or a motor's ``forcerange`` / gear x ``ctrlrange``; 0: none),
        damping, friction, stiffness, springref, armature, count = the body's joints),
        ``bodies``: name, parent_joint, mass, com (world), inertia (world axes, about the
        COM), origin (the body frame's), has_inertial.

    Raises
    ------
    ValueError
        MuJoCo cannot compile the file (its message, one line).
    """
    import mujoco

    try:
        m = mujoco.MjModel.from_xml_path(str(path))
    except Exception as e:  # MuJoCo's compiler: one error per file
        raise ValueError(f"MuJoCo cannot load it: {' '.join(str(e).split())}") from None
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    mujoco.mj_kinematics(m, d)
    name = lambda obj, i: mujoco.mj_id2name(m, obj, i) or f"#{i}"  # noqa: E731
    equality = None
    if m.neq:
        equality = (
            name(mujoco.mjtObj.mjOBJ_EQUALITY, 0),
            mujoco.mjtEq(int(m.eq_type[0])).name.removeprefix("mjEQ_").lower(),
        )
    kinds = {0: "floating", 1: "ball", 2: "prismatic", 3: "revolute"}  # mjtJoint: FREE, BALL, SLIDE, HINGE
    joints, bodies = [], []
    for b in range(1, m.nbody):
        body, parent = name(mujoco.mjtObj.mjOBJ_BODY, b), name(mujoco.mjtObj.mjOBJ_BODY, int(m.body_parentid[b]))
        if m.body_jntnum[b] == 0:
            jn = f"(weld of {body})"
            joints.append(
                dict(
                    name=jn, kind="fixed", parent=parent, child=body, axis=np.zeros(3), anchor=d.xpos[b].copy(), count=0
                )
            )
        else:
            jid = int(m.body_jntadr[b])
            jn = name(mujoco.mjtObj.mjOBJ_JOINT, jid)
            dof, adr = int(m.jnt_dofadr[jid]), int(m.jnt_qposadr[jid])
            effort = float(np.max(np.abs(m.jnt_actfrcrange[jid]))) if m.jnt_actfrclimited[jid] else 0.0
            for a in range(m.nu):
                if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT) and int(m.actuator_trnid[a, 0]) == jid:
                    if m.actuator_forcelimited[a]:
                        effort = effort or float(np.max(np.abs(m.actuator_forcerange[a])))
                    elif m.actuator_ctrllimited[a]:
                        gear = abs(float(m.actuator_gear[a, 0]))
                        effort = effort or gear * float(np.max(np.abs(m.actuator_ctrlrange[a])))
            limited = bool(m.jnt_limited[jid])
            joints.append(
                dict(
                    name=jn, kind=kinds[int(m.jnt_type[jid])], parent=parent, child=body, axis=d.xaxis[jid].copy(),
                    anchor=d.xanchor[jid].copy(), ref=float(m.qpos0[adr]),
                    lower=float(m.jnt_range[jid, 0]) if limited else None,
                    upper=float(m.jnt_range[jid, 1]) if limited else None, effort=effort,
                    damping=float(m.dof_damping[dof]), friction=float(m.dof_frictionloss[dof]),
                    stiffness=float(m.jnt_stiffness[jid]), springref=float(m.qpos_spring[adr]),
                    armature=float(m.dof_armature[dof]), count=int(m.body_jntnum[b]),
                )
            )  # fmt: skip
        R = d.ximat[b].reshape(3, 3)
        bodies.append(
            dict(
                name=body, parent_joint=jn, mass=float(m.body_mass[b]), com=d.xipos[b].copy(),
                inertia=R @ np.diag(m.body_inertia[b]) @ R.T, origin=d.xpos[b].copy(),
                has_inertial=bool(m.body_mass[b] > 0),
            )
        )  # fmt: skip
    model = m.names[: m.names.index(b"\0")].decode() or Path(path).stem  # the model's name comes first
    return {
        "model": model,
        "gravity": np.array(m.opt.gravity),
        "equality": equality,
        "joints": joints,
        "bodies": bodies,
    }
