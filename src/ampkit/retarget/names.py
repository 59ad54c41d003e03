"""Which source bone drives which character body: built-in name maps for common skeletons, or a TOML file.

Built in, onto the ``humanoid``: CMU (the BVH conversion of the CMU mocap database), Mixamo
(``mixamorig:`` prefixes stripped) and LAFAN1 (Ubisoft's dataset), which name the bones the same
way for the bodies we map, and ``ampkit`` (our own BVH export: bones named as bodies). A map file
overrides them::

    # target body = "source bone"
    [bodies]
    root = "Hips"
    left_wrist = "LeftHand"

    [weights]            # optional IK weights (default: root 10, others 1)
    root = 10.0

Every key body of the character and its root must be mapped; an unmatched bone is an error that
names the map, the bone and the bones the file has. The feet (foot bodies that are key bodies) follow
their bone's orientation as well as its position, relative to the rest pose (a flat foot at rest on
both skeletons, as in a T-pose); positions alone would leave a foot free to pitch into the floor.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

from ampkit.characters import CharacterSpec
from ampkit.errors import ConfigError
from ampkit.retarget.source import BodyMap

_SIDES = (("right", "Right"), ("left", "Left"))
#: humanoid body -> bone, shared by CMU, Mixamo and LAFAN1 (each names these bones alike).
_BIPED = {
    "root": "Hips",
    "chest": "Spine1",
    "neck": "Neck",
    **{
        f"{side}_{body}": f"{Side}{bone}"
        for side, Side in _SIDES
        for body, bone in (
            ("hip", "UpLeg"),
            ("knee", "Leg"),
            ("ankle", "Foot"),
            ("shoulder", "Arm"),
            ("elbow", "ForeArm"),
            ("wrist", "Hand"),
        )  # fmt: skip
    },
}
#: Built-in maps onto the humanoid, by the skeletons they fit: target body -> source bone.
HUMANOID_MAPS: dict[str, dict[str, str]] = {"CMU/Mixamo/LAFAN1": _BIPED}
#: Prefixes that exporters put before bone names (stripped before matching).
PREFIXES = ("mixamorig:", "mixamorig1:", "mixamorig2:")


def strip_prefix(bone: str) -> str:
    """``bone`` without an exporter prefix such as ``mixamorig:``."""
    for p in PREFIXES:
        if bone.startswith(p):
            return bone[len(p) :]
    return bone


def required_bodies(spec: CharacterSpec) -> tuple[str, ...]:
    """The bodies a map must cover: the root and the key bodies (hands, feet, head)."""
    root = spec.skeleton().body_names[0]
    return (root, *(b for b in spec.key_bodies if b != root))


def read_map_file(path: str | Path) -> tuple[dict[str, str], dict[str, float]]:
    """``(bodies, weights)`` of a TOML map file; ConfigError naming the file and the field."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"--map {p}: no such file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"--map {p}: not a readable TOML file ({e})") from None
    unknown = [k for k in data if k not in ("bodies", "weights")]
    if unknown:  # a misspelt [weight] table would otherwise drop its weights without a word
        raise ConfigError(f"--map {p}: unknown table(s) {unknown}; a map has [bodies] and, optionally, [weights]")
    bodies, weights = data.get("bodies"), data.get("weights", {})
    if not isinstance(bodies, dict) or not bodies:
        raise ConfigError(f'--map {p}: needs a [bodies] table of target body = "source bone" lines')
    bad = [k for k, v in bodies.items() if not isinstance(v, str)]
    if bad:
        raise ConfigError(f'--map {p}: [bodies] {bad[0]} must be a bone name in quotes, e.g. {bad[0]} = "Hips"')
    if not isinstance(weights, dict):
        raise ConfigError(f"--map {p}: [weights] must be a table of body = number lines")
    for k, v in weights.items():  # TOML's true is no weight; nan would drop a body from the IK, inf break it
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
            raise ConfigError(f"--map {p}: [weights] {k} = {v!r}: a weight is a finite number >= 0, e.g. {k} = 5")
        if k not in bodies:
            raise ConfigError(f"--map {p}: [weights] {k}: not a body under [bodies] (those are {list(bodies)})")
    return dict(bodies), {k: float(v) for k, v in weights.items()}


def body_map(
    bones: tuple[str, ...], target: CharacterSpec, map_file: str | Path | None = None, source: str = "<bvh>"
) -> tuple[BodyMap, str]:
    """The body map of a skeleton with bones ``bones`` onto ``target``, and which map it is.

    With ``map_file`` that file's; else the built-in map (for the humanoid) that matches the most bones,
    or the identity where the bones are the character's own body names.

    Raises:
        ConfigError: a mapped bone missing from ``bones`` or a required body unmapped; the message
            lists the bones and says how to fix the map.
    """
    # a map may name a bone as the file spells it (mixamorig:Hips) or without its prefix (Hips)
    plain = {**{strip_prefix(b): b for b in bones}, **{b: b for b in bones}}
    names = target.skeleton().body_names
    weights: dict[str, float] = {}
    if map_file is not None:
        table, weights = read_map_file(map_file)
        label = str(map_file)
    elif set(names) <= set(plain):
        table, label = {n: n for n in names}, "ampkit"
    elif target.name == "humanoid":
        label = max(HUMANOID_MAPS, key=lambda k: sum(v in plain for v in HUMANOID_MAPS[k].values()))
        table = HUMANOID_MAPS[label]
    else:
        raise ConfigError(f"{source}: no built-in bone map onto {target.name!r}; write one (--map FILE.toml, "
                          f"see ampkit.retarget.names) for the bones {list(bones)}")  # fmt: skip
    unknown = [b for b in table if b not in names]
    if unknown:
        raise ConfigError(f"{label}: {target.name!r} has no bodies {unknown}; its bodies are {list(names)}")
    missing = [b for b in table.values() if b not in plain]
    if missing:
        raise ConfigError(f"{source}: the {label} map names bones {missing} that the file lacks; the file has "
                          f"{list(bones)}. Map them with --map FILE.toml ([bodies] body = \"bone\")")  # fmt: skip
    need = [b for b in required_bodies(target) if b not in table]
    if need:
        raise ConfigError(f"{label}: {target.name!r} bodies {need} are not mapped; add them under [bodies]")
    order = [n for n in names if n in table]  # target tree order, root first
    pairs = tuple((plain[table[n]], n) for n in order)
    default = BodyMap(pairs).weight_array()
    w = tuple(weights.get(n, float(default[i])) for i, n in enumerate(order))
    # the feet keep their orientation too: positions alone leave a foot free to pitch into the floor
    feet = [b for b in target.foot_bodies if b in target.key_bodies and b in table]
    return BodyMap(pairs, w, rotations=tuple(plain[table[b]] for b in feet)), label
