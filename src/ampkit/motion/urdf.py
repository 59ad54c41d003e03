"""A small URDF reader: links (inertial, collision and visual shapes) and joints (type, origin, axis, limits).

Only what ampkit needs to build kinematic trees and MuJoCo models. It tolerates the quirks
of the shipped pybullet files (CRLF line endings, a trailing NUL byte, pybullet's
``spherical`` joint type and ``capsule`` geometry).
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ampkit.errors import MotionDataError

JOINT_TYPES = ("fixed", "revolute", "continuous", "prismatic", "spherical", "floating", "planar")


@dataclass(frozen=True)
class Origin:
    """A pose in the parent frame."""

    xyz: np.ndarray
    """Translation, shape ``[3]``, in URDF units."""
    rpy: np.ndarray
    """Roll, pitch, yaw in radians (``R = Rz(yaw) Ry(pitch) Rx(roll)``), shape ``[3]``."""


@dataclass(frozen=True)
class Geometry:
    """One collision or visual shape of a link."""

    kind: str
    """``sphere``, ``box``, ``capsule``, ``cylinder`` or ``mesh``."""
    origin: Origin
    """Pose of the shape in the link frame."""
    size: tuple[float, ...]
    """``(r,)`` sphere, ``(sx, sy, sz)`` full box sizes, ``(r, length)`` capsule/cylinder, ``()`` mesh."""
    filename: str = ""
    """Mesh file, for ``mesh`` shapes."""


@dataclass(frozen=True)
class Link:
    """A rigid body."""

    name: str
    """The URDF link name."""
    mass: float
    """Mass in URDF units (kg)."""
    com: Origin
    """Pose of the inertial frame in the link frame."""
    inertia: np.ndarray
    """Inertia tensor ``[3, 3]`` about the COM in the inertial frame."""
    collisions: tuple[Geometry, ...] = ()
    """Collision shapes."""
    visuals: tuple[Geometry, ...] = ()
    """Visual shapes (what a viewer draws; may differ from the collision shapes, e.g. a detailed mesh)."""


@dataclass(frozen=True)
class Joint:
    """A joint between a parent and a child link."""

    name: str
    """The URDF joint name."""
    type: str
    """One of :data:`JOINT_TYPES`."""
    parent: str
    """Parent link name."""
    child: str
    """Child link name."""
    origin: Origin
    """Pose of the child frame in the parent frame at zero joint position."""
    axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    """Unit axis in the child frame (revolute, continuous, prismatic)."""
    lower: float = -np.inf
    """Lower position limit (rad or m); ``-inf`` if none."""
    upper: float = np.inf
    """Upper position limit; ``inf`` if none."""
    effort: float = np.inf
    """Effort limit (N m or N)."""


@dataclass(frozen=True)
class URDFModel:
    """A parsed URDF."""

    name: str
    """The robot name."""
    path: Path
    """Where it was read from."""
    links: dict[str, Link]
    """Links by name, in file order."""
    joints: tuple[Joint, ...]
    """Joints in file order."""

    def children(self, link: str) -> list[Joint]:
        """Joints whose parent is ``link``, in file order."""
        return [j for j in self.joints if j.parent == link]

    def parent_joint(self, link: str) -> Joint | None:
        """The joint whose child is ``link``, or None for the tree root."""
        return next((j for j in self.joints if j.child == link), None)


def _floats(text: str | None, n: int, default: float, where: str) -> np.ndarray:
    if text is None:
        return np.full(n, default, dtype=np.float64)
    try:
        vals = np.array([float(v) for v in text.split()], dtype=np.float64)
    except ValueError as e:
        raise MotionDataError(f"{where}: cannot parse numbers from {text!r}") from e
    if vals.shape != (n,):
        raise MotionDataError(f"{where}: expected {n} numbers, got {text!r}")
    return vals


def _number(el: ET.Element, attr: str, default: float, where: str, least: float | None = None) -> float:
    """Attribute ``attr`` of ``el`` as a float, ``default`` when absent.

    Raises MotionDataError naming the element and attribute when it is not a number, not finite, or below ``least``.
    """
    text = el.get(attr)
    if text is None:
        return default
    v = float(_floats(text, 1, default, f"{where} {el.tag} {attr}")[0])
    if not np.isfinite(v) or (least is not None and v < least):
        bound = f" >= {least:g}" if least is not None else ""
        raise MotionDataError(f"{where}: <{el.tag} {attr}={text!r}>: must be a finite number{bound}")
    return v


def _origin(el: ET.Element | None, where: str) -> Origin:
    if el is None:
        return Origin(np.zeros(3), np.zeros(3))
    return Origin(_floats(el.get("xyz"), 3, 0.0, where + " origin xyz"), _floats(el.get("rpy"), 3, 0.0, where + " rpy"))


def _geometry(el: ET.Element, where: str) -> Geometry | None:
    geom = el.find("geometry")
    if geom is None or len(geom) == 0:
        return None
    shape = geom[0]
    origin = _origin(el.find("origin"), where)
    if shape.tag == "sphere":
        return Geometry("sphere", origin, (_number(shape, "radius", 0.0, where, 0.0),))
    if shape.tag == "box":
        return Geometry("box", origin, tuple(_floats(shape.get("size"), 3, 0.0, where + " box size")))
    if shape.tag in ("capsule", "cylinder"):
        size = (_number(shape, "radius", 0.0, where, 0.0), _number(shape, "length", 0.0, where, 0.0))
        return Geometry(shape.tag, origin, size)
    if shape.tag == "mesh":
        scale = _floats(shape.get("scale"), 3, 1.0, where + " mesh scale")
        if not np.allclose(scale, 1.0):
            raise MotionDataError(
                f"{where}: <mesh scale={shape.get('scale')!r}>: scaled meshes are not supported; scale the mesh "
                "file itself (e.g. millimetres to metres) and drop the attribute"
            )
        return Geometry("mesh", origin, (), shape.get("filename", ""))
    return None


def load_urdf(path: str | Path) -> URDFModel:
    """Parse a URDF file.

    Raises:
        MotionDataError: the file is missing, is not XML, or has a malformed element; the
            message names the file and the element.
    """
    path = Path(path)
    if not path.is_file():
        raise MotionDataError(f"{path}: URDF file not found")
    text = path.read_bytes().replace(b"\r", b"").rstrip(b"\x00 \n\t").decode("utf-8", errors="replace")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise MotionDataError(f"{path}: not valid XML ({e})") from e
    links: dict[str, Link] = {}
    for el in root.findall("link"):
        name = el.get("name", "")
        where = f"{path}: link {name!r}"
        inertial = el.find("inertial")
        mass, com, inertia = 0.0, Origin(np.zeros(3), np.zeros(3)), np.zeros((3, 3))
        if inertial is not None:
            m = inertial.find("mass")
            mass = _number(m, "value", 0.0, where, 0.0) if m is not None else 0.0
            com = _origin(inertial.find("origin"), where)
            i = inertial.find("inertia")
            if i is not None:
                g = {k: _number(i, k, 0.0, where) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
                inertia = np.array(
                    [[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]]
                )
        cols = tuple(geom for c in el.findall("collision") if (geom := _geometry(c, where)) is not None)
        vis = tuple(geom for v in el.findall("visual") if (geom := _geometry(v, where)) is not None)
        links[name] = Link(name, mass, com, inertia, cols, vis)
    joints = []
    for el in root.findall("joint"):
        name = el.get("name", "")
        where = f"{path}: joint {name!r}"
        jtype = el.get("type", "")
        if jtype not in JOINT_TYPES:
            raise MotionDataError(f"{where}: unknown joint type {jtype!r} (expected one of {JOINT_TYPES})")
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None:
            raise MotionDataError(f"{where}: needs <parent link=...> and <child link=...>")
        axis_el = el.find("axis")
        xyz = axis_el.get("xyz") if axis_el is not None else None
        axis = _floats(xyz, 3, 0.0, where + " axis") if xyz is not None else np.array([1.0, 0.0, 0.0])  # default x
        norm = float(np.linalg.norm(axis))
        if np.isfinite(norm) and norm > 0:
            axis = axis / norm
        elif jtype in ("revolute", "continuous", "prismatic"):
            raise MotionDataError(
                f"{where}: <axis xyz={xyz!r}> has no direction; give the {jtype} joint's axis in its child frame "
                '(for example xyz="0 0 1"), or leave <axis> out for URDF\'s default x'
            )
        else:  # a joint that does not move along it
            axis = np.array([1.0, 0.0, 0.0])
        lim = el.find("limit")
        lower, upper, effort = -np.inf, np.inf, np.inf
        if lim is not None and jtype in ("revolute", "prismatic"):
            # both bounds or neither: pybullet reads a joint without them as unlimited, and so do we
            if (lim.get("lower") is None) != (lim.get("upper") is None):
                raise MotionDataError(
                    f"{where}: <limit> gives only one of lower and upper; give both (or neither for no limit)"
                )
            lower, upper = _number(lim, "lower", -np.inf, where), _number(lim, "upper", np.inf, where)
            if lower > upper:
                raise MotionDataError(f"{where}: <limit lower={lower:g} upper={upper:g}>: lower is above upper")
        if lim is not None:
            effort = _number(lim, "effort", np.inf, where, 0.0)
        if el.find("mimic") is not None:
            warnings.warn(
                f"{where}: <mimic> is not followed; the joint moves on its own (a DoF of its own)", stacklevel=2
            )
        joints.append(
            Joint(
                name=name,
                type=jtype,
                parent=parent.get("link", ""),
                child=child.get("link", ""),
                origin=_origin(el.find("origin"), where),
                axis=axis,
                lower=lower,
                upper=upper,
                effort=effort,
            )
        )
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise MotionDataError(f"{path}: joint {j.name!r} refers to missing link {end!r}")
    return URDFModel(root.get("name", path.stem), path, links, tuple(joints))
