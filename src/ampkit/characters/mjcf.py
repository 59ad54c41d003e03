"""MuJoCo models (MJCF) generated at run time from a character's URDF.

Body ``i`` of the MJCF sits exactly at the skeleton's link frame ``i``: its ``pos``/``quat`` are
the URDF joint origin (lengths times ``spec.scale``), ball joints become MuJoCo ball joints,
hinges keep their URDF axis, and fixed-joint links (wrists, toes) stay bodies of their own, so
``data.xpos`` equals :meth:`Skeleton.forward_kinematics` body for body. MuJoCo numbers bodies
depth first, which is not the skeleton's order; :mod:`ampkit.sim.state_map` holds the maps.

Masses and centres of mass come from the URDF. Inertia tensors come from the URDF unless the
character says they are placeholders (``inertia_from_shapes``, the humanoid's are all 0.1) or
they are degenerate (the Laikago's are all zero, which MuJoCo rejects): then they are computed
from the collision shapes at the link's mass, uniform density, as solids (the same tensors
MuJoCo's ``inertiafromgeom`` gives for primitives), and for a mesh as the box of its bounding
box (Bullet's rule for convex hulls). Masses and principal moments are bounded below by
:attr:`MJCFConfig.min_mass` / :attr:`MJCFConfig.min_inertia`.

Collision shapes collide with the floor only (DeepMimic disables self-collision). Each joint
with DoF gets a PD servo from ``spec.pd_gains``: a ``position`` actuator per hinge, and per
ball joint either MuJoCo's ``orientation`` actuator (3 controls: the exp-map target, error
measured on SO(3)) or three ``position`` actuators on the exp-map components.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ampkit import rotations as R
from ampkit.characters.spec import CharacterSpec
from ampkit.errors import ConfigError, MotionDataError
from ampkit.motion.urdf import Geometry, Link

BALL_ACTUATORS = ("orientation", "position3")
INTEGRATORS = ("implicitfast", "implicit", "Euler", "RK4")


@dataclass(frozen=True)
class MJCFConfig:
    """How a character's MJCF is generated."""

    timestep: float = 1.0 / 600.0
    """Physics step in seconds."""
    integrator: str = "implicitfast"
    """MuJoCo integrator; the implicit ones integrate the PD damping implicitly."""
    ball_actuator: str = "orientation"
    """PD servo of ball joints: ``orientation`` (SO(3) error, the torque's norm clamped to the limit) or
    ``position3`` (3 exp-map components, each clamped to the limit: the norm reaches sqrt(3) times it)."""
    friction: float = 1.0
    """Sliding friction of the floor and of every body."""
    min_mass: float = 1e-3
    """Lower bound on each body's mass in kg (MuJoCo rejects moving bodies with mass below mjMINVAL)."""
    min_inertia: float = 1e-6
    """Lower bound on each principal moment of inertia in kg m^2."""
    armature: float = 0.01
    """Rotor inertia added to every joint DoF, kg m^2. Without it the light bodies (feet, hands)
    chatter under MuJoCo's ``orientation`` servo: humanoid walk replayed through the PD targets gives
    ankle speeds of 15.5 rad/s rms against 1.4 in the clip (shoulders 5.0 against 1.0) at 1/600 s,
    which a discriminator spots at once; 0.01 brings them to 0.75 and 0.77, with the same 4.7 cm
    pose error (``tests/integration/test_tracking.py``). 0 turns it off."""
    contact_sensors: bool = True
    """Add one sensor per body that counts its contacts with the floor."""
    foot_force_sensors: bool = False
    """Add, after those, one sensor per ``spec.foot_bodies`` entry: the net contact force (3 numbers, world
    frame) between that body and the floor, computed in the acceleration stage (off by default: it costs)."""
    visual_geoms: bool = False
    """Also add each link's URDF visual shapes, for drawing only: no collisions, no mass (inertias are
    explicit), geom group 1; the collision shapes of a link that has visuals move to group 3, which
    MuJoCo's viewer and renderer hide by default. The renderer turns it on (the Laikago's chassis collision
    mesh is a convex decomposition that draws as a few scattered faces); physics leaves it off."""

    def __post_init__(self) -> None:
        if not self.timestep > 0:
            raise ConfigError(f"MJCFConfig.timestep must be > 0 seconds, got {self.timestep}")
        if self.integrator not in INTEGRATORS:
            raise ConfigError(f"MJCFConfig.integrator is {self.integrator!r}; use one of {INTEGRATORS}")
        if self.ball_actuator not in BALL_ACTUATORS:
            raise ConfigError(f"MJCFConfig.ball_actuator is {self.ball_actuator!r}; use one of {BALL_ACTUATORS}")
        if self.friction < 0 or self.min_mass <= 0 or self.min_inertia <= 0 or self.armature < 0:
            raise ConfigError("MJCFConfig: friction and armature must be >= 0, min_mass and min_inertia > 0")


# ----------------------------------------------------------------------------- inertia


def mesh_vertices(path: str | Path) -> np.ndarray:
    """``[V, 3]`` vertices of an OBJ or STL (binary or ASCII) mesh file."""
    path = Path(path)
    if not path.is_file():
        raise MotionDataError(f"{path}: mesh file not found")
    data = path.read_bytes()
    if path.suffix.lower() == ".obj":
        rows = [ln.split()[1:4] for ln in data.decode("utf-8", errors="replace").splitlines() if ln.startswith("v ")]
        return np.asarray(rows, dtype=np.float64).reshape(-1, 3)
    if path.suffix.lower() == ".stl":
        n = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
        if len(data) == 84 + 50 * n:  # binary: per triangle a normal, 3 vertices, 2 attribute bytes
            tri = np.frombuffer(data, dtype=np.uint8, offset=84).reshape(n, 50)[:, 12:48]
            return tri.copy().view("<f4").reshape(-1, 3).astype(np.float64)
        text = data.decode("utf-8", errors="replace").split()
        idx = [i for i, w in enumerate(text) if w == "vertex"]
        return np.asarray([text[i + 1 : i + 4] for i in idx], dtype=np.float64).reshape(-1, 3)
    raise MotionDataError(f"{path}: unsupported mesh type {path.suffix!r} (use .obj or .stl)")


def solid_inertia(kind: str, size: tuple[float, ...]) -> tuple[float, np.ndarray]:
    """Volume and principal inertia per unit mass of a solid of uniform density, about its centre.

    Args:
        kind: ``sphere`` ``(r,)``, ``box`` ``(sx, sy, sz)`` full sizes, ``capsule`` or
            ``cylinder`` ``(r, length)`` along z (capsule length between the sphere centres).
        size: the dimensions, in metres.

    Returns:
        ``(volume, diag [3])`` with ``diag`` in m^2 (multiply by the mass for kg m^2).
    """
    if kind == "sphere":
        (r,) = size
        return 4.0 / 3.0 * math.pi * r**3, np.full(3, 0.4 * r * r)
    if kind == "box":
        x, y, z = size
        return x * y * z, np.array([y * y + z * z, x * x + z * z, x * x + y * y]) / 12.0
    if kind == "cylinder":
        r, h = size
        return math.pi * r * r * h, np.array([(3 * r * r + h * h) / 12, (3 * r * r + h * h) / 12, r * r / 2])
    if kind == "capsule":
        r, h = size
        vc, vs = math.pi * r * r * h, 4.0 / 3.0 * math.pi * r**3
        mc, ms = vc / (vc + vs), vs / (vc + vs)
        # Two hemispheres at the ends: MuJoCo's formula, exact for the solid.
        perp = mc * (3 * r * r + h * h) / 12 + ms * (0.4 * r * r + h * h / 4 + 3 * r * h / 8)
        return vc + vs, np.array([perp, perp, mc * r * r / 2 + ms * 0.4 * r * r])
    raise ConfigError(f"solid_inertia: unknown shape {kind!r}")


def _shape_box(geom: Geometry, scale: float, mesh_dir: Path) -> tuple[str, tuple[float, ...], np.ndarray, np.ndarray]:
    """``(kind, size, centre, rotation)`` of a shape in the link frame; meshes become their bounding box."""
    centre = geom.origin.xyz * scale
    rot = R.quat_from_rpy(geom.origin.rpy)
    if geom.kind != "mesh":
        return geom.kind, tuple(float(s) * scale for s in geom.size), centre, rot
    v = mesh_vertices(mesh_dir / geom.filename) * scale
    lo, hi = v.min(axis=0), v.max(axis=0)
    return "box", tuple(hi - lo), centre + R.quat_rotate(rot, (lo + hi) / 2), rot


def shape_inertia(
    shapes: list[tuple[str, tuple[float, ...], np.ndarray, np.ndarray]], mass: float, com: np.ndarray
) -> np.ndarray:
    """Inertia tensor about ``com`` of solids that share ``mass`` by volume.

    Args:
        shapes: ``(kind, size, centre [3], rotation (w, x, y, z))`` per solid, in the link frame.
        mass: total mass in kg.
        com: ``[3]`` the point the tensor is taken about (the link's centre of mass).

    Returns:
        ``[3, 3]`` inertia in kg m^2, in link-frame axes (parallel-axis shifted).
    """
    vols = [solid_inertia(k, s) for k, s, _, _ in shapes]
    total = sum(v for v, _ in vols)
    out = np.zeros((3, 3))
    for (_, _, c, q), (v, diag) in zip(shapes, vols, strict=True):
        m = mass * v / total
        rot = R.quat_to_matrix(np.asarray(q, dtype=np.float64))
        d = np.asarray(c, dtype=np.float64) - com
        out += m * (rot @ np.diag(diag) @ rot.T) + m * (d @ d * np.eye(3) - np.outer(d, d))
    return out


def link_inertial(
    link: Link, scale: float, mesh_dir: Path, from_shapes: bool, config: MJCFConfig
) -> tuple[float, np.ndarray, np.ndarray]:
    """``(mass, com [3], inertia [3, 3] about com in link axes)`` of one body, bounded for MuJoCo."""
    mass = max(float(link.mass), config.min_mass)
    com = link.com.xyz * scale
    rot = R.quat_to_matrix(R.quat_from_rpy(link.com.rpy))
    inertia = rot @ link.inertia @ rot.T
    degenerate = np.linalg.eigvalsh(inertia).max() < config.min_inertia
    if (from_shapes or degenerate) and link.collisions:
        inertia = shape_inertia([_shape_box(g, scale, mesh_dir) for g in link.collisions], mass, com)
    w, v = np.linalg.eigh((inertia + inertia.T) / 2)
    return mass, com, (v * np.maximum(w, config.min_inertia)) @ v.T


# ----------------------------------------------------------------------------- MJCF text


def _g(v: float) -> str:
    """Shortest text that reads back as exactly ``v``."""
    return repr(float(v) + 0.0)  # + 0.0 turns -0.0 into 0.0


def _f(x: np.ndarray | tuple[float, ...] | list[float]) -> str:
    return " ".join(_g(v) for v in np.asarray(x, dtype=np.float64).ravel())


def upright_root_rot(spec: CharacterSpec) -> np.ndarray:
    """``[4]`` root rotation of the character standing upright and facing +x."""
    return R.quat_conj(np.asarray(spec.heading_offset, dtype=np.float64))


def _geom_xml(
    name: str, geom: Geometry, scale: float, mesh_dir: Path, friction: float, assets: dict[str, Path], group: int = 0
) -> str:
    """One ``<geom>``: a collision shape in ``group`` 0 or 3, or (``group`` 1) a visual one that never collides."""
    pos, quat = _f(geom.origin.xyz * scale), _f(R.quat_from_rpy(geom.origin.rpy))
    collides = f'contype="1" conaffinity="0" friction="{friction:g} 0.005 0.0001"'
    common = f'name="{name}" pos="{pos}" quat="{quat}" group="{group}" ' + (
        'contype="0" conaffinity="0"' if group == 1 else collides
    )
    if geom.kind == "sphere":
        return f'<geom type="sphere" size="{_f([geom.size[0] * scale])}" {common}/>'
    if geom.kind == "box":
        return f'<geom type="box" size="{_f(np.asarray(geom.size) * scale / 2)}" {common}/>'
    if geom.kind in ("capsule", "cylinder"):
        r, length = geom.size
        return f'<geom type="{geom.kind}" size="{_f([r * scale, length * scale / 2])}" {common}/>'
    base = mesh = f"{'visual' if group == 1 else 'mesh'}_{Path(geom.filename).stem}"
    path, k = mesh_dir / geom.filename, 1
    while mesh in assets and assets[mesh] != path:  # left/hip.stl and right/hip.stl: one asset each
        k += 1
        mesh = f"{base}_{k}"
    assets[mesh] = path
    return f'<geom type="mesh" mesh="{mesh}" {common}/>'


def build_mjcf(spec: CharacterSpec, config: MJCFConfig | None = None, root_height: float = 1.0) -> str:
    """The MJCF text of a character standing upright with its root link origin at ``root_height``.

    Raises:
        ConfigError: a joint with DoF has no ``pd_gains`` entry.
    """
    cfg = config or MJCFConfig()
    skel = spec.skeleton()
    mesh_dir = spec.urdf_path.parent
    assets: dict[str, Path] = {}
    children: dict[int, list[int]] = {i: [] for i in range(skel.num_bodies)}
    for i, p in enumerate(skel.parents):
        if p >= 0:
            children[p].append(i)
    acts: list[str] = []

    def body(i: int, indent: str) -> list[str]:
        name, kind = skel.body_names[i], skel.joint_kinds[i]
        if i == 0:
            pose = f'pos="0 0 {_g(root_height)}" quat="{_f(upright_root_rot(spec))}"'
        else:
            pose = f'pos="{_f(skel.local_pos[i])}" quat="{_f(skel.local_rot[i])}"'
        lines = [f'{indent}<body name="{name}" {pose}>']
        jn = skel.joint_names[i]
        arm = f' armature="{cfg.armature:g}"' if cfg.armature > 0 else ""
        if kind == "free":
            lines.append(f'{indent}  <freejoint name="{jn}"/>')
        elif kind == "ball":
            lines.append(f'{indent}  <joint name="{jn}" type="ball"{arm}/>')
        elif kind == "hinge":
            j = skel.dof_offsets[i]
            lim = skel.dof_lower[j], skel.dof_upper[j]
            rng = f' range="{_f(lim)}"' if np.isfinite(lim).all() else ""
            lines.append(f'{indent}  <joint name="{jn}" type="hinge" axis="{_f(skel.hinge_axis[i])}"{rng}{arm}/>')
        if kind in ("ball", "hinge"):
            acts.extend(_actuators(spec, jn, kind, cfg))
        link = skel.urdf.links[name]
        mass, com, inertia = link_inertial(link, skel.scale, mesh_dir, spec.inertia_from_shapes, cfg)
        full = _f([inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]])
        lines.append(f'{indent}  <inertial pos="{_f(com)}" mass="{_g(mass)}" fullinertia="{full}"/>')
        # A visual of size 0 (the Laikago's toes: spheres of radius 0) draws nothing: the collision shape stays.
        drawn = tuple(g for g in link.visuals if g.filename or min(g.size, default=0.0) > 0) if cfg.visual_geoms else ()
        for k, g in enumerate(link.collisions):
            xml = _geom_xml(f"{name}_geom{k}", g, skel.scale, mesh_dir, cfg.friction, assets, 3 if drawn else 0)
            lines.append(f"{indent}  " + xml)
        for k, g in enumerate(drawn):
            lines.append(f"{indent}  " + _geom_xml(f"{name}_visual{k}", g, skel.scale, mesh_dir, 0.0, assets, 1))
        for c in children[i]:
            lines.extend(body(c, indent + "  "))
        lines.append(f"{indent}</body>")
        return lines

    tree = body(0, "    ")
    friction = f'friction="{cfg.friction:g} 0.005 0.0001"'
    sensors = (
        [f'    <contact name="contact_{n}" body1="{n}" geom2="floor" num="1" data="found"/>' for n in skel.body_names]
        if cfg.contact_sensors
        else []
    )
    if cfg.foot_force_sensors:
        sensors += [
            f'    <contact name="foot_force_{n}" body1="{n}" geom2="floor" data="force" reduce="netforce"/>'
            for n in spec.foot_bodies
        ]
    mesh_assets = [
        f'    <mesh name="{k}" file="{p}" scale="{_f([skel.scale] * 3)}" inertia="convex"/>' for k, p in assets.items()
    ]
    return "\n".join(
        [
            f'<mujoco model="{spec.name}">',
            '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
            f'  <option timestep="{_g(cfg.timestep)}" integrator="{cfg.integrator}"/>',
            "  <asset>",
            *mesh_assets,
            "  </asset>",
            "  <worldbody>",
            f'    <geom name="floor" type="plane" size="0 0 1" contype="1" conaffinity="1" {friction}/>',
            *tree,
            "  </worldbody>",
            "  <actuator>",
            *acts,
            "  </actuator>",
            "  <sensor>",
            *sensors,
            "  </sensor>",
            "</mujoco>",
        ]
    )


def _actuators(spec: CharacterSpec, joint: str, kind: str, cfg: MJCFConfig) -> list[str]:
    pd = spec.pd_for(joint)
    gains = f'kp="{_g(pd.kp)}" kv="{_g(pd.kd)}"'
    if kind == "hinge":
        lim = f'forcerange="{_g(-pd.torque_limit)} {_g(pd.torque_limit)}"'
        return [f'    <position name="pd_{joint}" joint="{joint}" {gains} {lim}/>']
    if cfg.ball_actuator == "orientation":
        return [f'    <orientation name="pd_{joint}" joint="{joint}" {gains} forcerange="0 {_g(pd.torque_limit)}"/>']
    lim = f'forcerange="{_g(-pd.torque_limit)} {_g(pd.torque_limit)}"'
    gears = ("1 0 0 0 0 0", "0 1 0 0 0 0", "0 0 1 0 0 0")
    return [
        f'    <position name="pd_{joint}_{a}" joint="{joint}" gear="{g}" {gains} {lim}/>'
        for a, g in zip("xyz", gears, strict=True)
    ]


def load_model(spec: CharacterSpec, config: MJCFConfig | None = None) -> Any:
    """Compile a character's MJCF, standing with its lowest point on the floor.

    Returns:
        A ``mujoco.MjModel``; ``qpos0`` is the upright default pose.
    """
    import mujoco

    model = mujoco.MjModel.from_xml_string(build_mjcf(spec, config, root_height=0.0))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    gap = min(mujoco.mj_geomDistance(model, data, floor, g, 10.0, None) for g in range(model.ngeom) if g != floor)
    return mujoco.MjModel.from_xml_string(build_mjcf(spec, config, root_height=-gap))
