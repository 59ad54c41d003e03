"""``ampkit motion retarget`` and the retargeting route of ``ampkit motion import`` (a BVH of another skeleton)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import tyro

from ampkit.atomic import atomic_write
from ampkit.characters import CHARACTERS, CharacterSpec, registered_name
from ampkit.errors import ConfigError
from ampkit.motion.clip import check_clip, load_clip
from ampkit.motion.formats.npz import save_npz
from ampkit.retarget.cleanup import CleanupConfig
from ampkit.retarget.names import body_map
from ampkit.retarget.pipeline import DERIVED, Retargeted, retarget_clip
from ampkit.retarget.report import retarget_report
from ampkit.retarget.source import BodyMap, SourceMotion, identity_map, resample_source, source_from_clip


def map_for(
    src: SourceMotion, src_char: str | None, target: CharacterSpec, map_file: Path | None
) -> tuple[BodyMap, str]:
    """The body map: ``--map``'s, else the identity (same character), a derived character's, or a built-in one."""
    if map_file is None and src_char == target.name:
        return identity_map(target), "identity"
    if map_file is None and target.name in DERIVED and DERIVED[target.name][0] == src_char:
        return DERIVED[target.name][1], f"{src_char} -> {target.name}"
    return body_map(tuple(src.names), target, map_file, src.source)


def print_report(rep: dict[str, Any]) -> None:
    """The retargeting report as lines a person reads (mm, mm/s)."""
    print(
        f"retargeted onto {rep['character']}: scale {rep['scale']:.3f}, {rep['frames']} frames; key bodies within "
        f"{1e3 * rep['ik_error_mean']:.1f} mm of their targets after IK (mean), {1e3 * rep['key_error_mean']:.1f} mm "
        f"after clean-up (max {1e3 * rep['key_error_max']:.1f}; measured after its ground shift of "
        f"{1e3 * rep['ground_shift']:+.1f} mm)"
    )
    print(
        f"foot skate {1e3 * rep['foot_skate_before']:.1f} -> {1e3 * rep['foot_skate_after']:.1f} mm/s; penetration "
        f"{1e3 * rep['penetration_before']:.2f} -> {1e3 * rep['penetration_after']:.2f} mm (deepest "
        f"{1e3 * rep['penetration_max_after']:.2f}); joint-limit violations {rep['limit_violations']}"
    )
    if rep["frames_at_limit"]:
        print("frames held at a joint limit: " + ", ".join(f"{k} {v}" for k, v in rep["frames_at_limit"].items()))


def write_retargeted(r: Retargeted, output: Path, fps: float, report: Path | None) -> dict[str, Any]:
    """Check and save the clip (atomically), print and optionally save the report."""
    from ampkit.motion.commands import clip_stance, export_arrays, stance_line

    check_clip(r.clip)
    arrays = export_arrays(r.clip, fps)
    save_npz(output, **arrays)
    rep = retarget_report(r)
    stance = clip_stance(r.clip)  # the clean-up pins slow feet only: a fast gait's stance feet can still slide
    rep["speed"] = stance.pop("root_speed")
    rep["stance"] = stance or None
    print_report(rep)
    print(f"speed {rep['speed']:.3f} m/s; stance: {stance_line(str(output), rep['stance'], fps)}")
    if report is not None:
        report.parent.mkdir(parents=True, exist_ok=True)  # check_output allows folders still to be made
        atomic_write(report, lambda tmp: Path(tmp).write_text(json.dumps(rep, indent=1)), then="write it again")
    print(f"wrote {output}: {len(arrays['root_pos'])} frames at {fps:g} fps, {r.clip.character.name}")
    return rep


def motion_retarget(
    clip: Annotated[str, tyro.conf.Positional],
    output: Annotated[Path, tyro.conf.arg(aliases=["-o"])],
    character: str,
    map_file: Annotated[Path | None, tyro.conf.arg(name="map")] = None,
    fps: float = 30.0,
    cleanup: bool = True,
    report: Path | None = None,
) -> None:
    """Retarget a clip onto another character: IK in MuJoCo, then ground, foot-skate and penetration clean-up.

    Args:
        clip: a shipped clip's name or a path (.txt, .npz).
        output: the .npz to write (written atomically).
        character: the character to retarget onto (humanoid, laikago, a1, or a robot's .toml file).
        map_file: a TOML body map ([bodies] target = "source body"); default: the identity for the same
            character, the built-in map for laikago -> a1.
        fps: frames per second of the output.
        cleanup: run the clean-up (--no-cleanup: the IK solution as it is).
        report: also write the report (errors, skate, penetration, limits) to this JSON file.
    """
    from ampkit.motion.commands import check_output, frame_count

    character = registered_name(character)  # a robot of one's own may come as its TOML file
    if character not in CHARACTERS:
        raise ConfigError(f"--character {character!r} is unknown; known: {sorted(CHARACTERS)}")
    if not fps > 0:
        raise ConfigError(f"--fps must be > 0, got {fps}")
    check_output(output, "-o/--output", suffix=".npz")
    if report is not None:
        check_output(report, "--report")
    c = load_clip(clip)
    frame_count(c.duration, fps, f"clip {clip}")  # a clear error before resampling to a huge rate
    target = CHARACTERS[character]
    src = resample_source(source_from_clip(c), fps)
    bm, label = map_for(src, c.character.name, target, map_file)
    print(f"{clip}: {c.character.name} -> {character} through the {label} map ({len(bm.pairs)} bodies)")
    r = retarget_clip(src, target, bm, cleanup=CleanupConfig() if cleanup else None, name=output.stem, progress=True)
    write_retargeted(r, output, fps, report)


def import_retargeted(m: Any, file: Path, output: Path, character: str, fps: float, up: str, scale: float,
                      map_file: Path | None, loop: bool = False) -> None:  # fmt: skip
    """``ampkit motion import`` of a BVH whose bones are not the character's: retarget it (as ``motion retarget``)."""
    from dataclasses import replace

    from ampkit.retarget.source import source_from_bvh

    target = CHARACTERS[character]
    src = resample_source(replace(source_from_bvh(m, up, scale), loop=loop), fps)
    bm, label = map_for(src, None, target, map_file)
    print(f"{file}: {len(m.joints)} bones onto {character} through the {label} map ({len(bm.pairs)} bodies)")
    r = retarget_clip(src, target, bm, name=output.stem, progress=True)
    write_retargeted(r, output, fps, None)
