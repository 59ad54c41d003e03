"""Characters: per-character facts (URDF, clip conventions, key bodies) and, later, MJCF builders."""

from __future__ import annotations

from ampkit.characters.humanoid import HUMANOID
from ampkit.characters.quadruped import A1, LAIKAGO
from ampkit.characters.spec import CharacterSpec, pybullet_data_path

CHARACTERS: dict[str, CharacterSpec] = {c.name: c for c in (HUMANOID, LAIKAGO, A1)}


def get_character(name: str) -> CharacterSpec:
    """Look a character up by name; the error lists the known names."""
    try:
        return CHARACTERS[name]
    except KeyError:
        raise KeyError(f"unknown character {name!r}; known: {sorted(CHARACTERS)}") from None


__all__ = ["A1", "CHARACTERS", "HUMANOID", "LAIKAGO", "CharacterSpec", "get_character", "pybullet_data_path"]
