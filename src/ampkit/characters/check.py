"""Checks of a :class:`CharacterSpec` against its own URDF, for a character a user brings.

Every name a spec gives (root link, clip joints, key and foot bodies, PD gains) must exist in the
URDF, and every per-joint list must line up with the clip joints, before a simulator or a clip
reader trips over it somewhere deeper. Errors name the URDF, the field and what to write instead.
"""

from __future__ import annotations

import numpy as np

from ampkit.characters.spec import CharacterSpec
from ampkit.errors import ConfigError, MotionDataError


def _unit(q: tuple[float, ...], field: str, where: str) -> None:
    if len(q) != 4 or not np.isfinite(q).all() or abs(float(np.linalg.norm(q)) - 1.0) > 1e-6:
        raise ConfigError(f"{where}: {field}={q} must be a unit quaternion (w, x, y, z); identity is (1, 0, 0, 0)")


def _known(names: tuple[str, ...], known: tuple[str, ...], field: str, what: str, where: str) -> None:
    bad = [n for n in names if n not in known]
    if bad:
        plural = "links" if what == "a link" else "joints with DoF"
        raise ConfigError(f"{where}: {field} names {bad}, not {what} of the URDF; its {plural} are {list(known)}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(f"{where}: {field} lists {twice} more than once")


def is_valid_name(name: str) -> bool:
    """Whether ``name`` can name a character: letters, digits, ``_`` or ``-`` (it names clips and run folders)."""
    return bool(name) and name.replace("_", "").replace("-", "").isalnum()


def check_character(spec: CharacterSpec) -> None:
    """Raise ConfigError (or MotionDataError for the URDF itself) unless ``spec`` fits its URDF.

    Checked: the scale, the quaternion order and the two rotations; the root link; ``clip_joints`` are
    the URDF's joints with DoF, each once, all of them, with one sign and offset each (1 and 0 for a
    ball joint); ``key_bodies`` and ``foot_bodies`` are links below the root; one ``pd_gains`` entry per
    joint with DoF.
    """
    where = f"character {spec.name!r} ({spec.urdf})"
    if not is_valid_name(spec.name):
        raise ConfigError(f"{where}: name must be letters, digits, '_' or '-' (it names clips and run folders)")
    if not (np.isfinite(spec.scale) and spec.scale > 0):
        raise ConfigError(f"{where}: scale={spec.scale} must be a positive length scale (1.0: the URDF's metres)")
    if spec.clip_quat_order not in ("wxyz", "xyzw"):
        raise ConfigError(f"{where}: clip_quat_order={spec.clip_quat_order!r}: 'wxyz' or 'xyzw'")
    _unit(spec.up_rotation, "up_rotation", where)
    _unit(spec.heading_offset, "heading_offset", where)
    if not spec.urdf_path.is_file():
        raise ConfigError(f"{where}: no URDF at {spec.urdf_path} (give an absolute path, or one inside pybullet_data)")
    try:
        skel = spec.skeleton()
    except MotionDataError as e:
        fix = f"; root_link={spec.root_link!r}: give the name of the URDF's base link" if "root link" in str(e) else ""
        raise ConfigError(f"{where}: {e}{fix}") from e
    dof = skel.dof_joint_names
    _known(spec.clip_joints, dof, "clip_joints", "a joint with DoF", where)
    missing = [n for n in dof if n not in spec.clip_joints]
    if missing:
        raise ConfigError(f"{where}: clip_joints leaves out {missing}; clip frames store every joint with DoF")
    for field in ("clip_hinge_sign", "clip_hinge_offset"):
        if len(getattr(spec, field)) != len(spec.clip_joints):
            raise ConfigError(
                f"{where}: {field} has {len(getattr(spec, field))} entries for {len(spec.clip_joints)} clip_joints; "
                "give one per clip joint, in the same order"
            )
    kinds = dict(zip(skel.joint_names, skel.joint_kinds, strict=True))
    for name, sign, offset in zip(spec.clip_joints, spec.clip_hinge_sign, spec.clip_hinge_offset, strict=True):
        if kinds[name] == "ball" and (sign, offset) != (1.0, 0.0):
            raise ConfigError(f"{where}: clip joint {name!r} is a ball joint: its sign must be 1 and offset 0")
        if not np.isfinite(offset):
            raise ConfigError(f"{where}: clip_hinge_offset of {name!r} is {offset}; give a finite angle (radians)")
        if kinds[name] == "hinge" and abs(sign) != 1.0:
            raise ConfigError(f"{where}: clip_hinge_sign of {name!r} is {sign}; a hinge's sign is 1 or -1")
    bodies = skel.body_names
    _known(spec.key_bodies, bodies, "key_bodies", "a link", where)
    _known(spec.foot_bodies, bodies, "foot_bodies", "a link", where)
    if not spec.key_bodies:
        raise ConfigError(f"{where}: key_bodies is empty; name the end effectors (feet, hands, head) AMP sees")
    if not spec.foot_bodies:
        raise ConfigError(f"{where}: foot_bodies is empty; name the links that stand on the floor (any other "
                          "link's floor contact counts as a fall)")  # fmt: skip
    links = skel.urdf.links
    bare = [n for n in spec.foot_bodies if not links[n].collisions]
    if bare:
        raise ConfigError(f"{where}: foot_bodies {bare} have no <collision> shape in the URDF; the simulator reads "
                          "foot contacts from them (add one, or leave them out of foot_bodies)")  # fmt: skip
    if not any(g.kind in ("box", "sphere") for n in spec.foot_bodies for g in links[n].collisions):
        raise ConfigError(
            f"{where}: no link of foot_bodies has a box or sphere <collision> shape; the evaluation's foot "
            "metrics (skate, clearance, strikes) read the first foot that has one: give a foot one"
        )
    gains = tuple(g.joint for g in spec.pd_gains)
    _known(gains, dof, "pd_gains", "a joint with DoF", where)
    missing = [n for n in dof if n not in gains]
    if missing:
        raise ConfigError(f"{where}: pd_gains has no JointPD for {missing}; the simulator drives every joint with DoF")
