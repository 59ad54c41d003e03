"""A robot of one's own from a TOML file: the ampkit commands take its path wherever they take a character name.

``ampkit sim mjcf my_robot.toml``, ``ampkit motion retarget dog_trot --character my_robot.toml --map map.toml``,
``ampkit train --env a1-imitate --set env_config.character=my_robot.toml --clip my_trot.npz``: each reads the
file (:func:`read_character_file`), checks it against its URDF and registers it under its ``name`` for the
rest of the process (:func:`ampkit.characters.register_character`). A run keeps the path in its config, so
``ampkit eval`` and a resume read the same file again, and a clip made for the robot (.npz) stores the file's
absolute path as its character, so that it opens in any process. The file's fields are
:class:`CharacterSpec`'s (but ``clip_glob``: its clips go by path)::

    name = "my_robot"               # default: the file's stem; names its clips (.npz) and run folders
    urdf = "my_robot.urdf"          # relative to this file's folder, or absolute
    root_link = "trunk"
    key_bodies = ["FR_toe", "FL_toe", "RR_toe", "RL_toe"]
    foot_bodies = ["FR_toe", "FL_toe", "RR_toe", "RL_toe"]
    # optional: scale (1.0), up_rotation and heading_offset ([1, 0, 0, 0], w x y z), clip_quat_order ("wxyz"),
    # clip_joints (the URDF's joints with DoF, in its order), clip_hinge_sign (1 each), clip_hinge_offset
    # (0 each), clip_root_is_inertial (false), inertia_from_shapes (false)

    [pd_gains]                      # N m / rad, N m s / rad, N m; "default" serves every joint not named
    default = { kp = 100.0, kd = 2.0, torque_limit = 55.0 }
    FR_hip_joint = { kp = 100.0, kd = 2.0, torque_limit = 20.0 }
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from pathlib import Path
from typing import Any

from ampkit.characters.check import is_valid_name
from ampkit.characters.spec import CharacterSpec, JointPD
from ampkit.errors import ConfigError

#: The suffix that makes a character name a file's path.
SUFFIX = ".toml"
_NAMES = ("root_link", "clip_quat_order")
_LISTS = ("clip_joints", "key_bodies", "foot_bodies")
_NUMBER_LISTS = ("up_rotation", "heading_offset", "clip_hinge_sign", "clip_hinge_offset")
_FLAGS = ("clip_root_is_inertial", "inertia_from_shapes")
_PD = ("kp", "kd", "torque_limit")
FIELDS = ("name", "urdf", "scale", *_NAMES, *_LISTS, *_NUMBER_LISTS, *_FLAGS, "pd_gains")


def is_character_file(name: str) -> bool:
    """Whether a character name is a spec file's path (it ends in ``.toml``, in any case)."""
    return name.lower().endswith(SUFFIX)


def file_path(name: str | Path) -> str:
    """A spec file's path as a run's config and a clip keep it: absolute, ``~`` expanded, its folder resolved.

    The folder as :func:`os.path.realpath` resolves it (``links/../x.toml`` is the file the system opens), the
    file itself not: a linked file's ``urdf`` is relative to the link's folder.
    """
    p = Path(name).expanduser().absolute()
    return str(Path(os.path.realpath(p.parent)) / p.name)


def read_character_file(path: str | Path) -> CharacterSpec:
    """The :class:`CharacterSpec` a TOML file describes (read anew at every call: the file or its URDF may change).

    Raises:
        ConfigError: no such file, not TOML, an unknown or missing field, or a value of the wrong kind; the
            message names the file and the field. (That the spec fits its URDF is
            :func:`ampkit.characters.check_character`'s to say.)
    """
    p = Path(file_path(path))
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))  # TOML is UTF-8 whatever the locale
    except OSError as e:
        hint = "" if Path(path).expanduser().is_absolute() else f" (relative paths start at {Path.cwd()})"
        raise ConfigError(f"character file {path}: {e.strerror or e}{hint}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"character file {p}: not a readable TOML file ({e})") from None
    where = f"character file {p}"
    unknown = [k for k in data if k not in FIELDS]
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}; the fields are {list(FIELDS)}")
    for key in ("urdf", "root_link", "key_bodies", "foot_bodies", "pd_gains"):
        if key not in data:
            raise ConfigError(f"{where}: needs {key!r} (see ampkit.characters.spec_file for an example)")
    kw: dict[str, Any] = {"name": _text(data["name"], "name", where, "my_robot") if "name" in data else p.stem}
    if not is_valid_name(kw["name"]):
        field = "name" if "name" in data else f"the file's stem {p.stem!r}, its name where it has no name field"
        raise ConfigError(f'{where}: {field}: a name is letters, digits, "_" or "-" (it names clips and run '
                          'folders); give one, e.g. name = "my_robot"')  # fmt: skip
    urdf = Path(_text(data["urdf"], "urdf", where, "my_robot.urdf")).expanduser()
    kw["urdf"] = str(urdf if urdf.is_absolute() else p.parent / urdf)
    if not Path(kw["urdf"]).is_file():
        raise ConfigError(f"{where}: urdf = {data['urdf']!r}: no file at {kw['urdf']} (a relative path starts at the "
                          "folder of this file)")  # fmt: skip
    kw["scale"] = _number(data.get("scale", 1.0), "scale", where)
    for key in _NAMES:
        if key in data:
            kw[key] = _text(data[key], key, where, "trunk" if key == "root_link" else "wxyz")
    kw.setdefault("clip_quat_order", "wxyz")
    for key in _LISTS:
        if key in data:
            kw[key] = tuple(_text(v, f"{key}[{i}]", where) for i, v in enumerate(_list(data[key], key, where)))
    for key in _NUMBER_LISTS:
        if key in data:
            kw[key] = tuple(_number(v, f"{key}[{i}]", where) for i, v in enumerate(_list(data[key], key, where)))
    for key in _FLAGS:
        if key in data:
            if not isinstance(data[key], bool):
                raise ConfigError(f"{where}: {key} = {data[key]!r}: true or false")
            kw[key] = data[key]
    kw.setdefault("up_rotation", (1.0, 0.0, 0.0, 0.0))
    kw.setdefault("heading_offset", (1.0, 0.0, 0.0, 0.0))
    spec = CharacterSpec(**{"clip_joints": (), "clip_hinge_sign": (), "clip_hinge_offset": (), **kw})
    dof: tuple[str, ...] = ()  # the URDF's joints with DoF, in its order: read once, if a default needs them
    if "clip_joints" not in kw or (isinstance(data["pd_gains"], dict) and "default" in data["pd_gains"]):
        try:
            dof = spec.skeleton().dof_joint_names
        except Exception as e:  # noqa: BLE001 - the URDF reader's own error, with this file's name in front
            raise ConfigError(f"{where}: urdf = {data['urdf']!r}: {e}") from None
    joints = spec.clip_joints if "clip_joints" in kw else dof
    n = len(joints)
    return dataclasses.replace(
        spec,
        clip_joints=joints,
        clip_hinge_sign=spec.clip_hinge_sign or (1.0,) * n,
        clip_hinge_offset=spec.clip_hinge_offset or (0.0,) * n,
        pd_gains=_gains(data["pd_gains"], dof, where),
    )


def _gains(table: Any, dof: tuple[str, ...], where: str) -> tuple[JointPD, ...]:
    """One JointPD per joint with DoF from a ``[pd_gains]`` table (``default`` for those of ``dof`` it leaves out)."""
    if not isinstance(table, dict) or not table:
        raise ConfigError(f"{where}: [pd_gains] is a table of joint = {{ kp = 100.0, kd = 2.0, torque_limit = 55.0 }}")
    gains: dict[str, JointPD] = {}
    for joint, v in table.items():
        if not isinstance(v, dict) or sorted(v) != sorted(_PD):
            raise ConfigError(f"{where}: pd_gains.{joint} = {v!r}: give {{ kp = ..., kd = ..., torque_limit = ... }}")
        kp, kd, limit = (_number(v[k], f"pd_gains.{joint}.{k}", where) for k in _PD)
        try:
            gains[joint] = JointPD(joint, kp, kd, limit)
        except ConfigError as e:
            raise ConfigError(f"{where}: pd_gains.{joint}: {e}") from None
    default = gains.pop("default", None)
    if default is not None:
        gains = {j: gains.get(j) or dataclasses.replace(default, joint=j) for j in (*dof, *gains)}
    return tuple(gains.values())


def _text(v: Any, field: str, where: str, example: str = "FR_toe") -> str:
    if not isinstance(v, str) or not v:
        raise ConfigError(f'{where}: {field} = {v!r}: give a name in quotes, e.g. {field} = "{example}"')
    return v


def _number(v: Any, field: str, where: str) -> float:
    try:  # an integer too large for a float raises OverflowError
        ok = not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(float(v))
    except OverflowError:
        ok = False
    if not ok:
        text = repr(v) if len(repr(v)) < 40 else f"{repr(v)[:20]}..."
        raise ConfigError(f"{where}: {field} = {text}: give a finite number")
    return float(v)


def _list(v: Any, field: str, where: str) -> list[Any]:
    if not isinstance(v, list):
        raise ConfigError(f"{where}: {field} = {v!r}: give a list in brackets, e.g. {field} = [...]")
    return v
