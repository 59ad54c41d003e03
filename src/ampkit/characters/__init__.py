"""Characters: per-character facts (URDF, clip conventions, key bodies) and, later, MJCF builders."""

from __future__ import annotations

import os

from ampkit.characters.check import check_character
from ampkit.characters.humanoid import HUMANOID
from ampkit.characters.quadruped import A1, LAIKAGO
from ampkit.characters.spec import CharacterSpec, pybullet_data_path
from ampkit.characters.spec_file import file_path, is_character_file, read_character_file
from ampkit.errors import ConfigError

#: The shipped characters; :func:`register_character` adds a user's own.
BUILT_IN: tuple[CharacterSpec, ...] = (HUMANOID, LAIKAGO, A1)
CHARACTERS: dict[str, CharacterSpec] = {c.name: c for c in BUILT_IN}
#: Characters read from a TOML file (:mod:`ampkit.characters.spec_file`): name -> the file's absolute path.
FILES: dict[str, str] = {}


def get_character(name: str) -> CharacterSpec:
    """Look a character up by name, or read and register the TOML file it names (``my_robot.toml``).

    The error lists the known names. A file is :func:`ampkit.characters.spec_file.read_character_file`'s.
    """
    if is_character_file(name):
        return _from_file(name)
    try:
        return CHARACTERS[name]
    except KeyError:
        raise ConfigError(
            f"unknown character {name!r}; known: {sorted(CHARACTERS)}. A robot of your own: give the path of its "
            "TOML file (ampkit.characters.spec_file), or call register_character(spec) in the same Python process"
        ) from None


def registered_name(name: str) -> str:
    """``name`` itself, or for a TOML file's path the ``name`` of the robot in it (read and registered here)."""
    return _from_file(name).name if is_character_file(name) else name


def character_ref(name: str) -> str:
    """What a clip file stores as its character: the name, or for a robot read from a TOML file that file's path."""
    return FILES.get(name, name)


def _from_file(path: str) -> CharacterSpec:
    """Read, check and register the robot of a TOML file (again where the file or its URDF changed)."""
    spec = read_character_file(path)
    where, full = f"character file {path}", file_path(path)
    owner = FILES.get(spec.name)
    if spec.name in CHARACTERS and not _same_file(owner, full):  # two robots of one name would share their clips
        by = owner or "a built-in character or a spec registered in Python"
        raise ConfigError(f"{where}: the name {spec.name!r} is taken by {by}; give this robot another name")
    if CHARACTERS.get(spec.name) != spec:
        try:
            register_character(spec, replace=True)
        except ConfigError as e:
            raise ConfigError(f"{where}: {e}") from None
    FILES[spec.name] = full
    return CHARACTERS[spec.name]


def _same_file(owner: str | None, path: str) -> bool:
    """Whether a registered robot's file ``owner`` is the file at ``path`` (the same path, or linked to it)."""
    if owner is None:
        return False
    try:
        return owner == path or os.path.samefile(owner, path)
    except OSError:  # the old file is gone: this one is another
        return False


def register_character(spec: CharacterSpec, replace: bool = False) -> CharacterSpec:
    """Check ``spec`` against its URDF (:func:`check_character`) and make its name known to this process.

    Environments (``CharacterEnvConfig.character``), clip readers and the simulator then take it by name.
    A built-in name cannot be taken; another registered name only with ``replace=True``.

    Raises:
        ConfigError: the spec does not fit its URDF, or the name is taken.
    """
    if any(spec.name == c.name for c in BUILT_IN):
        raise ConfigError(f"character {spec.name!r} is built in; give yours another name")
    if spec.name in CHARACTERS and not replace and CHARACTERS[spec.name] != spec:
        raise ConfigError(f"character {spec.name!r} is already registered; pass replace=True to replace it")
    check_character(spec)
    _check_clip_glob(spec)
    CHARACTERS[spec.name] = spec
    FILES.pop(spec.name, None)  # a spec from Python; _from_file notes its file again after this call
    return spec


def _check_clip_glob(spec: CharacterSpec) -> None:
    """ConfigError where ``spec.clip_glob`` finds shipped clips that another character already reads."""
    if not spec.clip_glob:
        return
    mine = {p.stem for p in pybullet_data_path().glob(spec.clip_glob)}
    for other in CHARACTERS.values():
        if other.name != spec.name and other.clip_glob:
            taken = sorted(mine & {p.stem for p in pybullet_data_path().glob(other.clip_glob)})
            if taken:
                raise ConfigError(
                    f"character {spec.name!r}: clip_glob={spec.clip_glob!r} finds {taken[:3]}, which are "
                    f"{other.name!r}'s clips; give clip_glob a pattern of your own robot's files, or '' (clips "
                    "by path)"
                )


__all__ = [
    "A1",
    "BUILT_IN",
    "CHARACTERS",
    "HUMANOID",
    "LAIKAGO",
    "CharacterSpec",
    "character_ref",
    "check_character",
    "get_character",
    "pybullet_data_path",
    "registered_name",
    "register_character",
]
