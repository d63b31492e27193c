"""Physical parameters of the 3-DOF SCARA (hinge, hinge, slide) and their presets.

Conventions (see ``docs/design.md`` (Conventions) and ``docs/errata.md``):

* ``q = (theta1, theta2, d3)``; ``d3`` is the quill extension, **positive downwards**.
* Link COM positions are given as a *fraction* of the link length (the paper's
  "Lc = 0.5" read as half-way) along the line between the link's joints, plus a lateral
  offset from that line in metres (0 for the paper's arm; a CAD export's COM is anywhere).
  The quill's COM may sit off its slide axis (in link 2's frame).
* Link inertias are about the link's own COM, vertical axis: with every joint axis vertical,
  only that moment (Izz) and the COM's horizontal position act on the hinges; the other
  moments and products of inertia are carried by the joint bearings.
* Gravity is a vector; the default ``(0, 0, -9.81)`` loads only the slide.
* Passive forces are a joint spring ``-k (q - q_ref)`` and viscous damping ``-b qd`` on
  every joint, as MuJoCo's ``qfrc_passive`` has them.

Every field is validated on construction: a bad value raises ``ValueError`` naming the
field, the value and the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..schema import Field, SchemaError, check_table

__all__ = [
    "ScaraParams",
    "PRESETS",
    "JOINT_NAMES",
    "JOINT_UNITS",
    "preset",
    "as_params",
    "joint_position",
    "load_params",
    "load_source",
    "check_source",
    "SOURCE_SCHEMA",
    "params_toml",
]

#: The joints in the order of every (3,) array: hinge, hinge, the quill's extension (positive down).
JOINT_NAMES = ("theta1", "theta2", "d3")
JOINT_UNITS = ("rad", "rad", "m")

#: The fields of centres of mass off the links' axes (0: on the axes, the paper's arm).
OFF_AXIS_FIELDS = ("link1_com_lateral", "link2_com_lateral", "quill_com_x", "quill_com_y")

Vec3 = tuple[float, float, float]
Range = tuple[float, float]


def _finite(name: str, value: Any, bound: str = "") -> float:
    # Numbers only: float("0.25") and float(True) would make a string or a boolean a mass.
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} = {value!r}: expected a number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} = {value!r}: must be finite (not NaN or inf)" + (f" and {bound}" if bound else ""))
    return x


def _positive(name: str, value: Any) -> float:
    x = _finite(name, value, "> 0")
    if x <= 0.0:
        raise ValueError(f"{name} = {x!r}: must be > 0")
    return x


def _nonneg(name: str, value: Any) -> float:
    x = _finite(name, value, ">= 0")
    if x < 0.0:
        raise ValueError(f"{name} = {x!r}: must be >= 0")
    return x


def _items(name: str, value: Any, expected: str) -> list:
    """``value`` as a list; a string or a table is refused (list("0 0 -9.81") is 9 characters)."""
    if isinstance(value, (str, bytes, Mapping)):
        raise ValueError(f"{name} = {value!r}: expected {expected}, got {type(value).__name__}")
    try:
        return list(value)
    except TypeError:
        raise ValueError(f"{name} = {value!r}: expected {expected}") from None


def _vec3(name: str, value: Any, check=_finite) -> Vec3:
    items = _items(name, value, "a list of 3 numbers")
    if len(items) != 3:
        raise ValueError(f"{name} = {value!r}: expected 3 numbers, got {len(items)}")
    return tuple(check(f"{name}[{i}]", v) for i, v in enumerate(items))


def _range(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf) -> Range:
    items = _items(name, value, "[min, max]")
    if len(items) != 2:
        raise ValueError(f"{name} = {value!r}: expected [min, max]")
    a, b = (_finite(f"{name}[{i}]", v) for i, v in enumerate(items))
    if not a < b:
        raise ValueError(f"{name} = [{a}, {b}]: empty range, need min < max")
    if a < lo or b > hi:
        raise ValueError(f"{name} = [{a}, {b}]: must lie within [{lo:.6g}, {hi:.6g}]")
    return (a, b)


@dataclass(frozen=True)
class ScaraParams:
    """Parameters of the SCARA. SI units throughout (m, kg, kg m^2, N, N m, s).

    Attributes
    ----------
    link1_length, link2_length : float
        L1, L2: joint axis to joint axis, m.
    quill_length : float
        L3: length of the slide link (quill), m. Its COM is at mid-length.
    link1_mass, link2_mass, quill_mass : float
        m1, m2, m3, kg.
    link1_com, link2_com : float
        c1, c2: COM position as a fraction of the link length, in [0, 1].
    link1_inertia, link2_inertia : float
        I1, I2: inertia about the link's own COM, vertical axis, kg m^2.
    quill_inertia : float
        Izz3: inertia of the quill about the vertical axis through its COM, kg m^2.
    link1_com_lateral, link2_com_lateral : float
        The COM's offset from the line through the link's joints, m, to the left of the link
        (the +y of a link frame whose x axis points along the link, z up). 0: on the line.
    quill_com_x, quill_com_y : float
        The quill's COM off its slide axis, m, in link 2's frame (x along link 2, z up).
        0: on the axis. (Its height does not act on the dynamics: the COM sits at mid-length.)
    base_height : float
        d1: height of the tool point above the table when d3 = 0, m.
    stiffness : (3,) float
        Joint spring constants (N m/rad, N m/rad, N/m). The paper's k3 (eq. 23).
    spring_ref : (3,) float
        Spring rest positions (rad, rad, m).
    damping : (3,) float
        Viscous damping per joint (N m s/rad, N m s/rad, N s/m).
    theta1_range, theta2_range : (2,) float
        Hinge ranges, rad, within [-pi, pi].
    d3_range : (2,) float
        Quill stroke, m, d3 >= 0 (positive downwards).
    force_limits : (3,) float
        Actuator limits ``|tau_i|`` (N m, N m, N).
    gravity : (3,) float
        Gravity vector in the base frame, m/s^2.
    payload_mass : float
        Mass gripped at the tool point, kg (0: none). Adds to m3 in the model.
    payload_inertia : float
        Payload inertia about the tool axis, kg m^2 (adds to Izz3).
    armature : (3,) float
        Reflected rotor inertia per joint, N^2 J (kg m^2, kg m^2, kg): adds to M's diagonal
        (MJCF ``armature``). Zero unless DC motors are modelled (:mod:`scara_mj.model.drives`).
    frictionloss : (3,) float
        Coulomb friction per joint (N m, N m, N), MJCF ``frictionloss``. MuJoCo treats it as
        a constraint force (``qfrc_constraint``), so it is not part of the analytic passive
        forces; the MuJoCo plant has it, the controllers' model does not.
    """

    link1_length: float = 0.15
    link2_length: float = 0.15
    quill_length: float = 0.25
    link1_mass: float = 0.25
    link2_mass: float = 0.25
    quill_mass: float = 0.15
    link1_com: float = 0.5
    link2_com: float = 0.5
    link1_inertia: float = (1.0 / 3.0) * 0.25 * 0.15**2
    link2_inertia: float = (1.0 / 3.0) * 0.25 * 0.15**2
    quill_inertia: float = 0.5 * 0.15 * 0.01**2
    base_height: float = 0.26
    stiffness: Vec3 = (0.0, 0.0, 0.15)
    spring_ref: Vec3 = (0.0, 0.0, 0.0)
    damping: Vec3 = (0.0, 0.0, 0.0)
    theta1_range: Range = (-math.radians(170.0), math.radians(170.0))
    theta2_range: Range = (-math.radians(150.0), math.radians(150.0))
    d3_range: Range = (0.0, 0.25)
    force_limits: Vec3 = (5.0, 3.0, 30.0)
    gravity: Vec3 = (0.0, 0.0, -9.81)
    payload_mass: float = 0.0
    payload_inertia: float = 0.0
    armature: Vec3 = (0.0, 0.0, 0.0)
    frictionloss: Vec3 = (0.0, 0.0, 0.0)
    link1_com_lateral: float = 0.0
    link2_com_lateral: float = 0.0
    quill_com_x: float = 0.0
    quill_com_y: float = 0.0
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        s = object.__setattr__
        for f in (
            "link1_length",
            "link2_length",
            "quill_length",
            "link1_mass",
            "link2_mass",
            "quill_mass",
            "link1_inertia",
            "link2_inertia",
            "quill_inertia",
            "base_height",
        ):
            s(self, f, _positive(f, getattr(self, f)))
        for f in ("link1_com", "link2_com"):
            x = _finite(f, getattr(self, f), "in [0, 1]")
            if not 0.0 <= x <= 1.0:
                raise ValueError(f"{f} = {x!r}: COM fraction must lie in [0, 1]")
            s(self, f, x)
        for f in ("payload_mass", "payload_inertia"):
            s(self, f, _nonneg(f, getattr(self, f)))
        for f in OFF_AXIS_FIELDS:
            s(self, f, _finite(f, getattr(self, f)))
        s(self, "stiffness", _vec3("stiffness", self.stiffness, _nonneg))
        s(self, "spring_ref", _vec3("spring_ref", self.spring_ref))
        s(self, "damping", _vec3("damping", self.damping, _nonneg))
        s(self, "armature", _vec3("armature", self.armature, _nonneg))
        s(self, "frictionloss", _vec3("frictionloss", self.frictionloss, _nonneg))
        s(self, "force_limits", _vec3("force_limits", self.force_limits, _positive))
        s(self, "gravity", _vec3("gravity", self.gravity))
        s(self, "theta1_range", _range("theta1_range", self.theta1_range, -math.pi, math.pi))
        s(self, "theta2_range", _range("theta2_range", self.theta2_range, -math.pi, math.pi))
        s(self, "d3_range", _range("d3_range", self.d3_range, 0.0, self.quill_length))
        if not isinstance(self.name, str):
            raise ValueError(f"name = {self.name!r}: expected a string")

    # -- convenient views -------------------------------------------------------------
    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits, shape (3,)."""
        return np.array([self.theta1_range[0], self.theta2_range[0], self.d3_range[0]])

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits, shape (3,)."""
        return np.array([self.theta1_range[1], self.theta2_range[1], self.d3_range[1]])

    def replace(self, **changes: Any) -> ScaraParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_payload(self, mass: float, inertia: float = 0.0) -> ScaraParams:
        """A copy carrying a payload of ``mass`` kg at the tool point."""
        return dataclasses.replace(self, payload_mass=mass, payload_inertia=inertia)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a dict of plain values (tuples as lists), the form parameter files hold."""
        # the fields are numbers, tuples of numbers and a name: no deep copy needed (asdict's
        # recursion cost more than the rest of a sweep sample's set-up)
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "parameters") -> ScaraParams:
        """Build from a mapping. Key ``preset`` (optional) names the base preset; other
        keys override its fields. An unknown key is an error that names it."""
        data = dict(data)
        at = f"{source} " if source.endswith("]") else f"{source}: "  # "file.toml: [params] key"
        base_name = data.pop("preset", None)
        if base_name is not None and not isinstance(base_name, str):
            raise ValueError(f"{at}preset = {base_name!r}: expected a string, one of {', '.join(sorted(PRESETS))}")
        base = preset(base_name) if base_name is not None else cls()
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"{at}unknown key(s) {', '.join(map(repr, unknown))}; allowed: preset, {', '.join(sorted(known))}"
            )
        return dataclasses.replace(base, **data)


def paper() -> ScaraParams:
    """Table 3 of the paper, read as docs/design.md (Conventions) reads it.

    k3 = 0.15 enters as a *spring* on d3 (eq. 23), not as friction (erratum 5);
    Lc = 0.5 is the COM fraction (erratum 6); I = (1/3) m L^2 about the COM (erratum 7).
    The paper gives no stroke, base height or actuator limits: 0.25 m stroke (the quill
    length), tool at 0.26 m above the table (1 cm above it at full stroke), limits 5 N m, 3 N m,
    30 N are this project's.
    """
    return ScaraParams(name="paper")


def thin_rod() -> ScaraParams:
    """As ``paper()`` but with thin-rod link inertias (1/12) m L^2 about the COM."""
    return ScaraParams(link1_inertia=0.25 * 0.15**2 / 12.0, link2_inertia=0.25 * 0.15**2 / 12.0, name="thin_rod")


def realistic() -> ScaraParams:
    """The paper's arm with viscous damping on every joint instead of the k3 spring."""
    return ScaraParams(stiffness=(0.0, 0.0, 0.0), damping=(0.02, 0.02, 0.5), name="realistic")


def industrial() -> ScaraParams:
    """A table-top industrial SCARA of the Epson GX4-251S / G3-251S class.

    Datasheet figures (Epson manipulator manuals, public): arm #1 120 mm, arm #2 130 mm,
    joint #1 motion +-140 deg, joint #2 +-141 deg, joint #3 stroke 150 mm, payload 1 kg
    rated (3 kg max, G3 series). Masses, COM fractions and inertias are ESTIMATES of this
    project (the manuals give only the total arm weight), as are the actuator limits and
    the damping.
    """
    m1, m2, m3 = 2.0, 1.5, 0.5  # estimate: aluminium castings with J2/J3/J4 motors
    L1, L2 = 0.120, 0.130
    return ScaraParams(
        link1_length=L1,
        link2_length=L2,
        quill_length=0.25,
        link1_mass=m1,
        link2_mass=m2,
        quill_mass=m3,
        link1_com=0.5,
        link2_com=0.4,  # estimate: J3/J4 drive sits near joint 2
        link1_inertia=m1 * (L1**2 + 0.08**2) / 12.0,  # estimate: 80 mm wide box
        link2_inertia=m2 * (L2**2 + 0.07**2) / 12.0,
        quill_inertia=0.5 * m3 * 0.008**2,  # 16 mm ball-screw spline shaft
        base_height=0.20,
        stiffness=(0.0, 0.0, 0.0),
        damping=(0.5, 0.2, 5.0),  # estimate
        theta1_range=(-math.radians(140.0), math.radians(140.0)),
        theta2_range=(-math.radians(141.0), math.radians(141.0)),
        d3_range=(0.0, 0.150),
        force_limits=(40.0, 15.0, 150.0),  # estimate
        name="industrial",
    )


PRESETS = {"paper": paper, "thin_rod": thin_rod, "realistic": realistic, "industrial": industrial}


def preset(name: str) -> ScaraParams:
    """A preset by name: one of ``PRESETS``."""
    try:
        return PRESETS[name]()
    except (KeyError, TypeError):
        raise ValueError(f"preset = {name!r}: unknown; choose one of {', '.join(PRESETS)}") from None


def as_params(params, where: str = "params") -> ScaraParams:
    """``params`` as :class:`ScaraParams`: a ScaraParams is returned as is, a preset name
    (``"paper"``) is looked up; anything else is refused by name."""
    if isinstance(params, ScaraParams):
        return params
    if isinstance(params, str):
        try:
            return preset(params)
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
    raise ValueError(
        f"{where}: expected ScaraParams or a preset name ({', '.join(PRESETS)}), got {type(params).__name__}"
    )


def joint_position(params: ScaraParams, q, name: str = "q") -> np.ndarray:
    """``q`` as a (3,) float array inside the joint ranges of ``params``; refused, naming the
    joint and its range, when it is not 3 finite numbers or lies outside them."""
    v = np.asarray(q, dtype=float) if not isinstance(q, str) else np.full(1, np.nan)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} = {q!r}: expected 3 finite numbers (theta1 rad, theta2 rad, d3 m)")
    lo, hi = params.lower, params.upper
    for j, joint in enumerate(JOINT_NAMES):
        if not lo[j] - 1e-12 <= v[j] <= hi[j] + 1e-12:
            unit = JOINT_UNITS[j]
            raise ValueError(
                f"{name}: {joint} = {v[j]:g} {unit} lies outside its range [{lo[j]:g}, {hi[j]:g}] {unit} "
                f"(preset {params.name!r})"
            )
    return v


def read_toml(path: str | Path, what: str = "file") -> dict:
    """Parse a TOML file; a missing file or bad TOML is a one-line ValueError."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{what} {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"{what} {str(path)!r} is a folder, not a TOML file") from None
    except PermissionError:
        raise ValueError(f"{what} {str(path)!r} cannot be read (permission denied)") from None
    except UnicodeDecodeError:
        raise ValueError(f"{what} {str(path)!r} is not a text (UTF-8) file") from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {' '.join(str(e).split())}") from None


#: The ``[source]`` table of a parameter file imported from a robot description
#: (:func:`scara_mj.model.importer.import_robot`): how the package's joints map to the file's.
SOURCE_SCHEMA = {
    "file": Field("str", required=True, doc="the robot description the parameters were imported from"),
    "format": Field("str", required=True, choices=("urdf", "mjcf"), doc="its format"),
    "joints": Field("any", required=True, doc="the file's joint names in the package's order (theta1, theta2, d3)"),
    "sign": Field("any", required=True, doc="q = sign * q_file + offset: 3 signs, 1 or -1"),
    "offset": Field("vec3", required=True, unit="rad, rad, m", doc="q = sign * q_file + offset"),
    "locked": Field("any", default=[], doc="the file's joints held fixed (a wrist about the quill), by name"),
    "locked_at": Field("any", default=[], unit="rad or m", doc="their fixed positions, in the file's coordinates"),
    "velocity_limits": Field(
        "vec3nonneg", unit="rad/s, rad/s, m/s", doc="the file's joint speed limits (0: not given), for [trajectory]"
    ),
    "base_xyz": Field("vec3", unit="m", doc="the package's base origin in the file's root frame"),
    "base_yaw": Field("real", unit="rad", doc="the package's base x axis: this angle about z from the file's"),
    "notes": Field("any", default=[], doc="what the import said (rounded angles snapped, defaults taken, ...)"),
}


def _strings(where: str, key: str, value: Any, n: int | None = None) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value) or (n is not None and len(value) != n):
        what = f"a list of {n} strings" if n is not None else "a list of strings"
        raise SchemaError(f"{where} {key} = {value!r}: expected {what}")
    return list(value)


def check_source(table: Mapping[str, Any], where: str = "[source]") -> dict[str, Any]:
    """The ``[source]`` table checked (:data:`SOURCE_SCHEMA`), with its defaults; a bad key or
    value is a :class:`~scara_mj.schema.SchemaError` naming it."""
    out = check_table(where, table, SOURCE_SCHEMA, defaults=True)
    out["joints"] = _strings(where, "joints", out["joints"], 3)
    sign = out["sign"]
    if not isinstance(sign, list) or len(sign) != 3 or any(isinstance(v, bool) or v not in (1, -1) for v in sign):
        raise SchemaError(f"{where} sign = {sign!r}: expected 3 signs, each 1 or -1")
    out["sign"] = [int(v) for v in sign]
    out["locked"] = _strings(where, "locked", out["locked"])
    names = out["joints"] + out["locked"]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:  # one file joint cannot be two of the package's (or driven and locked)
        key = "joints" if len(set(out["joints"])) < 3 else "joints and locked"
        raise SchemaError(
            f"{where} {key} name {', '.join(map(repr, twice))} more than once: each of the file's joints maps to one"
        )
    at = out["locked_at"]
    if (
        not isinstance(at, list)
        or len(at) != len(out["locked"])
        or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in at)
    ):
        raise SchemaError(f"{where} locked_at = {at!r}: expected one finite number per locked joint")
    out["locked_at"] = [float(v) for v in at]
    out["notes"] = _strings(where, "notes", out["notes"])
    return out


def _split(path: str | Path) -> tuple[dict, dict | None]:
    data = read_toml(path, "parameter file")
    source = data.pop("source", None)
    if source is not None:
        source = check_source(source, f"{path}: [source]")
    return data, source


def load_params(path: str | Path) -> ScaraParams:
    """Load parameters from a TOML file (flat keys; optional ``preset = "..."`` base; an
    optional ``[source]`` table, :data:`SOURCE_SCHEMA`, checked and read by :func:`load_source`)."""
    data, _ = _split(path)
    return ScaraParams.from_dict(data, source=str(path))


def load_source(path: str | Path) -> dict[str, Any] | None:
    """The checked ``[source]`` table of a parameter file (None when it has none)."""
    return _split(path)[1]


def random_params(rng: np.random.Generator, *, random_gravity: bool = True, off_axis: bool = False) -> ScaraParams:
    """A random valid parameter set, for cross-validation (wide but physical ranges).
    ``off_axis``: also random lateral COM offsets of the links and a quill COM off its axis
    (drawn after the rest, so the sets without them are the same for a seed)."""
    L1, L2 = rng.uniform(0.05, 0.6, 2)
    L3 = rng.uniform(0.1, 0.5)
    m = rng.uniform(0.05, 5.0, 3)
    g = rng.normal(size=3) if random_gravity else np.array([0.0, 0.0, -1.0])
    g = 9.81 * g / np.linalg.norm(g)
    payload = float(rng.choice([0.0, rng.uniform(0.01, 3.0)]))
    p = ScaraParams(
        link1_length=L1,
        link2_length=L2,
        quill_length=L3,
        link1_mass=m[0],
        link2_mass=m[1],
        quill_mass=m[2],
        link1_com=rng.uniform(0, 1),
        link2_com=rng.uniform(0, 1),
        link1_inertia=m[0] * L1**2 * rng.uniform(0.01, 0.4),
        link2_inertia=m[1] * L2**2 * rng.uniform(0.01, 0.4),
        quill_inertia=m[2] * rng.uniform(1e-5, 1e-3),
        base_height=rng.uniform(0.1, 1.0),
        stiffness=tuple(rng.uniform(0, 5.0, 3)),
        spring_ref=tuple(rng.uniform(-0.5, 0.5, 2)) + (rng.uniform(0, 0.1),),
        damping=tuple(rng.uniform(0, 2.0, 3)),
        d3_range=(0.0, 0.9 * L3),
        gravity=tuple(g),
        payload_mass=payload,
        payload_inertia=payload * rng.uniform(0, 1e-3),
        armature=tuple(rng.choice([0.0, 1.0]) * rng.uniform(0, 0.05, 3)),
        name="random",
    )
    if not off_axis:
        return p
    lateral = rng.uniform(-0.3, 0.3, 2) * np.array([L1, L2])
    quill = rng.uniform(-0.05, 0.05, 2)
    return p.replace(
        link1_com_lateral=lateral[0], link2_com_lateral=lateral[1], quill_com_x=quill[0], quill_com_y=quill[1]
    )


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return repr(float(v))


def params_toml(p: ScaraParams, header: str = "", source: Mapping[str, Any] | None = None) -> str:
    """``p`` as a parameter file (every field, flat keys: :func:`load_params` reads it back
    equal to ``p``, floats written with repr, so exactly; the off-axis COM fields only when
    not 0, so that the file of an on-axis arm is what it always was). ``header``: comment
    lines. ``source``: a ``[source]`` table (:data:`SOURCE_SCHEMA`), written after the fields."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    for k, v in p.to_dict().items():
        if k in OFF_AXIS_FIELDS and v == 0.0:
            continue
        if isinstance(v, str):
            lines.append(f"{k} = {v!r}".replace("'", '"'))
        elif isinstance(v, list):
            lines.append(f"{k} = [{', '.join(repr(float(x)) for x in v)}]")
        else:
            lines.append(f"{k} = {float(v)!r}")
    if source is not None:
        src = check_source(source)
        lines += ["", "[source]"]
        for k in SOURCE_SCHEMA:
            if k in src:
                v = src[k]
                vec = k in ("offset", "base_xyz", "velocity_limits")
                lines.append(f"{k} = {_toml_value([float(x) for x in v] if vec else v)}")
    return "\n".join(lines) + "\n"
