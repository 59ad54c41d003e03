"""``ampkit motion ...``: list, inspect, export (.npz, BVH) and import (BVH) clips."""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import torch
import tyro

from ampkit.errors import ConfigError, MotionDataError
from ampkit.motion.clip import MotionClip, check_clip, frames_at, load_clip, shipped_clips
from ampkit.motion.formats.npz import save_npz
from ampkit.motion.library import MotionLibrary
from ampkit.motion.planted import sample_arrays

#: Most frames a command samples (export, import, render): 9.3 hours at 30 fps, about 3 GB while exporting.
MAX_FRAMES = 1_000_000


def check_output(path: Path, option: str, kind: Literal["file", "dir"] = "file", suffix: str | None = None) -> None:
    """ConfigError naming ``option`` unless ``path`` can be written as a file (or made a directory) there.

    Checked before the work, so that a bad path fails at once instead of after it (and not as a raw OSError).
    ``suffix`` (e.g. ``.npz``): the file's name must end in it (any case), so that it is read back as what it is.
    """
    try:
        if kind == "file" and path.is_dir():
            raise ConfigError(f"{option} {path}: is a directory; give a file name in it")
        if kind == "dir" and path.exists() and not path.is_dir():
            raise ConfigError(f"{option} {path}: is a file; give a directory (it is created if missing)")
        above = path.parent if kind == "file" else path
        for p in (above, *above.parents):  # the nearest existing folder above must be a folder
            if p.exists():
                if not p.is_dir():
                    raise ConfigError(f"{option} {path}: {p} is a file, not a directory")
                break
    except OSError as e:  # a name the OS cannot even look up (too long, a loop of links)
        raise ConfigError(f"{option} {path}: {e.strerror or e}") from None
    if suffix is not None and path.suffix.lower() != suffix:
        raise ConfigError(f"{option} {path}: this writes a {suffix} file; give a name ending in {suffix}")


def frame_count(seconds: float, fps: float, what: str, least: int = 2) -> int:
    """:func:`ampkit.motion.clip.frames_at` frames from 0 to ``seconds`` at ``fps``, checked for a usable count.

    Raises:
        ConfigError: fewer than ``least`` or more than :data:`MAX_FRAMES` frames, naming ``what`` and ``--fps``.
    """
    n = seconds * fps
    if not n < MAX_FRAMES:  # inf and NaN too
        raise ConfigError(
            f"--fps {fps:g}: {what} lasts {seconds:.6g} s, {n:.3g} frames at that rate; at most {MAX_FRAMES:,} "
            "(lower --fps)"
        )
    count = frames_at(seconds, fps)
    if count < least:
        fix = f"raise --fps to at least {(least - 1) / seconds:.3g}" if seconds > 0 else "it has a single frame"
        raise ConfigError(
            f"--fps {fps:g}: {what} lasts {seconds:.6g} s, {count} frame(s) at that rate; it needs at least "
            f"{least} ({fix})"
        )
    return count


def motion_list() -> None:
    """List the shipped clips (pybullet's and motion_imitation's): name, frames, duration, loop mode."""
    from rich.console import Console
    from rich.table import Table

    from ampkit.motion.formats import dog_json

    dogs, why_not = dog_json.available_clips()
    table = Table(title="shipped clips (pybullet_data" + (", motion_imitation)" if dogs else ")"))
    for col in ("name", "character", "frames", "duration s", "loop"):
        table.add_column(col, justify="right" if col in ("frames", "duration s") else "left")
    character: dict[str, str] = {}  # each clip loaded once
    for name in [*shipped_clips(), *dogs]:
        c = load_clip(name)
        character[name] = c.character.name
        table.add_row(name, c.character.name, str(c.num_frames), f"{c.duration:.3f}", "wrap" if c.loop else "none")
    Console().print(table)
    from ampkit.retarget.pipeline import DERIVED

    for prefix, (src_char, _) in DERIVED.items():
        names = [f"{prefix}_{n}" for n, ch in character.items() if ch == src_char]
        print(f"{prefix} (retargeted from {src_char} when first loaded; `ampkit motion info NAME`): {', '.join(names)}")
    eg = [f"{n}_planted" for n in ("dog_pace", "dog_trot") if n in dogs] or ["humanoid3d_walk_planted"]
    print("planted (any name above + `_planted`: its planted feet's drift taken out of the root path when first "
          f"loaded, as `motion export NAME --plant 0.25`), e.g. {', '.join(eg)}")  # fmt: skip
    if why_not:
        print(f"not listed: {', '.join(dog_json.CLIP_NAMES)}: {why_not}")


#: Below this horizontal speed (m/s) a clip counts as not travelling: it has no stance drift to measure.
MIN_TRAVEL = 0.2
#: A clip whose planted feet would keep less than this share of its speed counts as skating.
SKATE_RATIO = 0.9


def clip_stance(clip: MotionClip, low: float = 0.1, cycles: int = 4) -> dict[str, float]:
    """``clip``'s root speed and its feet's stance drift (:func:`ampkit.eval.stance.stance_drift`), sampled at 60 Hz.

    A looping clip is sampled over ``cycles`` loops, another over its length. The feet are the character's foot
    bodies that are key bodies. Returns ``root_speed`` (m/s, net horizontal travel over time) and, for a clip that
    travels at least :data:`MIN_TRAVEL`, ``planted_share``, ``foot_speed`` and ``implied_ratio`` at ``low``.
    """
    from ampkit.eval.stance import stance_drift
    from ampkit.retarget.pipeline import feet_of

    dt = 1.0 / 60.0
    n = max(2, int((cycles if clip.loop else 1) * clip.duration / dt) + 1)
    lib = MotionLibrary([clip], dtype=torch.float64)
    s = lib.sample(torch.zeros(n, dtype=torch.long), torch.arange(n, dtype=torch.float64) * dt)
    root = s.root_pos.numpy()
    speed = float(np.linalg.norm(root[-1, :2] - root[0, :2]) / ((n - 1) * dt))
    if speed < MIN_TRAVEL:
        return {"root_speed": speed}
    skel = lib.skeleton
    feet = [skel.body_index(b) for b in feet_of(clip.character)]
    return stance_drift(s.body_pos.numpy()[:, feet], root, dt, low)


def clip_support(clip: MotionClip, gap: float | None = None) -> dict[str, object]:
    """:func:`ampkit.sim.support.support_report` of ``clip``'s own frames, JSON-ready.

    The clip's frames, not a resampling: linear interpolation between frames puts the acceleration at the
    frames and none between. The character's MuJoCo model gives the masses and the floor; velocities are
    the motion library's (what a reference-state start is given). ``gap``: default
    :data:`ampkit.sim.support.GAP` (2 cm).
    """
    from ampkit.characters.mjcf import load_model
    from ampkit.sim.ground import body_floor_distance
    from ampkit.sim.state_map import StateMap
    from ampkit.sim.support import GAP, body_momentum, support_report

    gap = GAP if gap is None else gap

    dt = 1.0 / clip.fps
    lib = MotionLibrary([clip], dtype=torch.float64)
    n = clip.num_frames
    s = lib.sample(torch.zeros(n, dtype=torch.long), torch.arange(n, dtype=torch.float64) * dt)
    model = load_model(clip.character)
    smap = StateMap(lib.skeleton, model)
    rot = s.root_rot.numpy()
    qpos = smap.qpos(s.root_pos.numpy(), rot, s.dof_pos.numpy())
    qvel = smap.qvel(rot, s.root_lin_vel.numpy(), s.root_ang_vel.numpy(), s.dof_vel.numpy())
    lowest = body_floor_distance(model, qpos, smap.body_ids).min(axis=1)
    com, ang = body_momentum(model, qpos, qvel)
    rep = support_report(lowest, com, ang, dt, gap)
    return {
        "gap": gap,
        "airborne_share": round(rep.airborne_share, 6),
        "pushed_share": round(rep.pushed_share, 6),
        "pushed_spans": [[round(a, 4), round(b, 4)] for a, b in rep.pushed_spans],
        "worst_flight_momentum": round(rep.worst_flight_momentum, 6),
        "worst_flight_span": None if rep.worst_flight_span is None else [round(t, 4) for t in rep.worst_flight_span],
    }


def support_line(support: dict[str, Any]) -> str:
    """What ``motion info`` says of :func:`clip_support`: the frames in the air that free fall cannot explain."""
    gap_cm = 100 * float(support["gap"])
    if support["airborne_share"] == 0:
        return f"some body is within {gap_cm:g} cm of the floor in every frame"
    line = f"in the air (no body within {gap_cm:g} cm of the floor) {support['airborne_share']:.0%} of the time"
    if support["worst_flight_span"] is not None:
        a, b = support["worst_flight_span"]
        line += (
            f"; its angular momentum changes by up to {support['worst_flight_momentum']:.2f} kg m^2/s in one stretch "
            f"in the air ({a:.2f}-{b:.2f} s), where free fall keeps it"
        )
    if support["pushed_share"] > 0:
        spans = ", ".join(f"{a:.2f}-{b:.2f}" for a, b in support["pushed_spans"])
        line += (
            f"; {support['pushed_share']:.0%} of frames ({spans} s) rise faster than free fall allows with nothing "
            "to push on: a physics character cannot follow them, and a start there may be one it cannot recover"
        )
    return line


def clip_info(clip: MotionClip) -> dict[str, object]:
    """A JSON-ready summary of a clip: its layout, speed, stance drift (for a clip that travels) and support."""
    skel = clip.character.skeleton()
    stance = clip_stance(clip)
    return {
        "name": clip.name,
        "source": clip.source,
        "character": clip.character.name,
        "frames": clip.num_frames,
        "fps": round(clip.fps, 6),
        "duration": round(clip.duration, 6),
        "loop": "wrap" if clip.loop else "none",
        "dof": clip.num_dof,
        "joint_names": list(skel.dof_joint_names),
        "body_names": list(skel.body_names),
        "speed": round(stance.pop("root_speed"), 6),
        "stance": {k: round(v, 6) for k, v in stance.items()} or None,
        "support": clip_support(clip),
    }


def stance_line(name: str, stance: dict[str, float] | None, fps: float) -> str:
    """What ``motion info`` says of a clip's stance drift, with the fix (at the clip's ``fps``) when its feet skate."""
    if stance is None:
        return f"does not travel (under {MIN_TRAVEL:g} m/s): no stance drift to measure"
    line = (
        f"planted feet move {stance['foot_speed']:+.3f} m/s along the travel ({stance['planted_share']:.0%} of frames "
        f"with a planted foot): feet that grip keep {stance['implied_ratio']:.2f} of the clip's speed"
    )
    if stance["implied_ratio"] < SKATE_RATIO:
        from ampkit.motion.formats.bvh import CAPTURE_RATES

        near = min(CAPTURE_RATES, key=lambda r: abs(r - fps))  # 59.988 fps files (FrameDuration 0.01667) read 60
        rate = near if abs(near - fps) <= 1e-3 * fps else round(fps, 3)
        line += (
            f"; the clip skates, so its speed is more than its stride gives. `ampkit motion export {name} "
            f"--fps {rate:g} --plant 0.25 -o planted.npz` takes the drift out of its root path"
        )
    return line


def motion_info(
    clip: Annotated[str, tyro.conf.Positional], json_out: Annotated[bool, tyro.conf.arg(name="json")] = False
) -> None:
    """Show a clip's frames, fps, duration, loop mode, DoF, joint names, speed, stance drift and support.

    The stance drift is how fast the clip's planted feet slide along its travel (feet below 0.1 of their height
    range in two frames running). A retargeted clip can skate; a body whose feet grip the floor then covers less
    than the clip's speed, and ``ampkit motion export --plant`` takes the drift out. The support is what free fall
    says of the frames in which no body is within 2 cm of the floor: the centre of mass should fall at g and the
    angular momentum stay; frames that rise faster are pushed with nothing to push on.

    Args:
        clip: a shipped clip's name (e.g. humanoid3d_walk, dog_trot) or a path (.txt or .npz).
        json_out: print one JSON object instead of text (``speed`` in m/s; ``stance``: ``planted_share``,
            ``foot_speed`` and ``implied_ratio``, or null for a clip that does not travel; ``support``:
            ``airborne_share``, ``pushed_share``, ``pushed_spans`` (s), ``worst_flight_momentum`` (kg m^2/s) and
            ``worst_flight_span``).
    """
    info = clip_info(load_clip(clip))
    if json_out:
        print(json.dumps(info))
        return
    for k, v in info.items():
        if k == "speed":
            v = f"{v:.3f} m/s (the root's net horizontal travel)"
        elif k == "stance":
            v = stance_line(clip, v, info["fps"])  # type: ignore[arg-type]
        elif k == "support":
            v = support_line(v)  # type: ignore[arg-type]
        print(f"{k:>12}: {', '.join(map(str, v)) if isinstance(v, list) else v}")


def export_arrays(clip: MotionClip, fps: float, plant: float | None = None) -> dict[str, np.ndarray]:
    """:func:`ampkit.motion.planted.sample_arrays` at times ``k / fps`` from 0 to the clip's duration.

    Raises:
        ConfigError: ``fps`` gives fewer than 2 or more than :data:`MAX_FRAMES` frames (naming ``--fps``).
    """
    return sample_arrays(clip, frame_count(clip.duration, fps, f"clip {clip.name}"), fps, plant)


def motion_export(
    clip: Annotated[str, tyro.conf.Positional],
    output: Annotated[Path, tyro.conf.arg(aliases=["-o"])],
    fps: float = 30.0,
    fmt: Annotated[Literal["npz", "bvh"] | None, tyro.conf.arg(name="format")] = None,
    scale: float | None = None,
    up: Literal["y", "z"] | None = None,
    plant: float | None = None,
) -> None:
    """Resample a clip at a fixed rate into ampkit's .npz interchange format, or into BVH (for Blender).

    Args:
        clip: a shipped clip's name or a path.
        output: the file to write (written atomically).
        fps: frames per second of the output.
        fmt: npz or bvh; default: from the output's suffix (.bvh is BVH, else .npz; the name must end in it).
        scale: BVH only: metres per file unit (default 0.01, centimetres; Blender's BVH import
            then wants Scale 0.01, or pass --scale 1 to write metres).
        up: BVH only: the file's up axis (default y, BVH's usual, which Blender expects).
        plant: take the planted feet's drift out of the root's path, a foot counting as planted below this
            fraction of its own height range (0.25 is the evaluation's landing height): for a clip that skates,
            whose root travels further than its stance feet carry it (the dog clips: about 20% further; see
            ``benchmarks/pd_playback.py``). The legs are unchanged; the clip travels what its stride gives.
    """
    if not fps > 0:
        raise ConfigError(f"--fps must be > 0, got {fps}")
    kind = fmt or ("bvh" if output.suffix.lower() == ".bvh" else "npz")
    if kind == "npz" and (scale is not None or up is not None):
        raise ConfigError("--scale and --up apply to --format bvh only; an .npz is always z-up metres")
    if scale is not None and not (scale > 0 and math.isfinite(scale)):
        raise ConfigError(f"--scale must be a finite number > 0 of metres per file unit, got {scale}")
    if plant is not None and not 0.0 < plant < 0.5:
        raise ConfigError(f"--plant {plant}: give the landing fraction of a foot's height range, in (0, 0.5)")
    check_output(output, "-o/--output", suffix=f".{kind}")
    c = load_clip(clip)
    arrays = export_arrays(c, fps, plant)
    if kind == "bvh":
        from ampkit.motion.formats.bvh import write_bvh
        from ampkit.motion.skeleton_map import clip_to_bvh

        m = clip_to_bvh(
            c.character,
            arrays["root_pos"],
            arrays["root_rot"],
            arrays["dof_pos"],
            1.0 / fps,
            up=up or "y",
            scale=0.01 if scale is None else scale,
            source=str(output),
        )
        from ampkit.motion.formats.bvh import MAX_ABS_VALUE

        lengths = [m.frames, *(j.offset for j in m.joints), *(e.offset for e in m.end_sites)]
        big = float(max(np.abs(a).max() for a in lengths))
        if not big <= MAX_ABS_VALUE:
            raise ConfigError(
                f"--scale {0.01 if scale is None else scale:g}: the file would hold lengths of {big:.3g} file units, "
                f"beyond the BVH reader's +-{MAX_ABS_VALUE:g}; pass a larger --scale (metres per file unit)"
            )
        write_bvh(output, m)
        print(
            f"wrote {output}: {m.num_frames} frames at {fps:g} fps, {len(m.joints)} bones, {up or 'y'}-up, "
            f"{0.01 if scale is None else scale:g} m per unit"
        )
        return
    save_npz(output, **arrays)
    print(f"wrote {output}: {len(arrays['root_pos'])} frames at {fps:g} fps, {len(arrays['body_names'])} bodies")
    if plant is not None:
        travel = (
            np.linalg.norm(arrays["root_pos"][-1, :2] - arrays["root_pos"][0, :2]) * fps / (len(arrays["root_pos"]) - 1)
        )
        print(f"planted (--plant {plant:g}): the root now travels {travel:.3f} m/s")


def motion_import(
    file: Annotated[Path, tyro.conf.Positional],
    output: Annotated[Path, tyro.conf.arg(aliases=["-o"])],
    character: str | None = None,
    fps: float = 30.0,
    up: Literal["y", "z"] = "y",
    scale: float = 0.01,
    map_file: Annotated[Path | None, tyro.conf.arg(name="map")] = None,
    loop: bool = False,
) -> None:
    """Convert a BVH file into an ampkit .npz of a character.

    A file of the character's own skeleton (bones named as its bodies) has its rotations copied bone by
    bone (hinges projected onto their axis, the residual reported). Another skeleton (fewer than half of
    its bones named as the character's bodies: CMU, Mixamo, LAFAN1 names, or any with --map) is
    retargeted: IK on the mapped bones' positions, then clean-up.

    Args:
        file: the .bvh file.
        output: the .npz file to write (written atomically).
        character: the character whose skeleton the file animates (a name, or a robot's .toml file); default:
            the one whose body names the file's bones are (humanoid if none).
        fps: frames per second of the output (the file's frames are resampled; slerp for rotations).
        up: the file's up axis: y (BVH's usual) or z.
        scale: metres per file unit: 0.01 for centimetres (BVH's usual), 1 for metres, 0.0254 for inches.
        map_file: a TOML bone map ([bodies] body = "bone") for a skeleton without a built-in map; it
            also forces retargeting.
        loop: the motion is a cycle (``loop: wrap``, its last frame the next cycle's first): it repeats, carrying
            the root on, and its velocities run on across the wrap. BVH has no loop flag, so it is never guessed.
    """
    from dataclasses import replace

    from ampkit.characters import CHARACTERS, registered_name
    from ampkit.motion.formats.bvh import read_bvh
    from ampkit.motion.skeleton_map import bvh_to_clip

    if character is not None:  # a robot of one's own may come as its TOML file
        character = registered_name(character)
    if character is not None and character not in CHARACTERS:
        raise ConfigError(f"--character {character!r} is unknown; known: {sorted(CHARACTERS)}")
    if not fps > 0:
        raise ConfigError(f"--fps must be > 0, got {fps}")
    if not (scale > 0 and math.isfinite(scale)):
        raise ConfigError(f"--scale must be a finite number > 0 of metres per file unit, got {scale}")
    check_output(output, "-o/--output", suffix=".npz")
    m = read_bvh(file)
    frame_count((m.num_frames - 1) * m.frame_time, fps, f"{file} ({m.num_frames} frames of {m.frame_time:g} s)")
    bones = set(m.joint_names)
    overlap = {c.name: len(bones & set(c.skeleton().body_names)) for c in CHARACTERS.values()}  # bones it names
    fits = [name for name, k in overlap.items() if k == len(bones)]
    if character is None:  # one whose bodies name every bone, else the one that names most of them
        character = fits[0] if fits else max(overlap, key=lambda c: (overlap[c], c == "humanoid"))
    mostly_own = overlap[character] >= len(m.joint_names) / 2  # a renamed bone: say which, below
    if map_file is not None or (character not in fits and not mostly_own):  # another skeleton: retarget it
        from ampkit.retarget.commands import import_retargeted

        import_retargeted(m, file, output, character, fps, up, scale, map_file, loop)
        return
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            clip, report = bvh_to_clip(m, CHARACTERS[character], up=up, scale=scale, fps=fps)
        finally:
            for w in caught:
                print(f"warning: {w.message}", file=sys.stderr)
    try:
        check_clip(clip)
    except MotionDataError as e:
        raise MotionDataError(f"{e}; or check --scale {scale:g} and --up {up}") from None
    arrays = export_arrays(replace(clip, loop=loop), fps)
    save_npz(output, **arrays)
    print(
        f"read {file}: {report.source_frames} frames at {report.source_fps:.6g} fps; "
        f"rest offsets within {report.offset_error_m * 1000:.3g} mm of {character}'s"
    )
    if report.hinge_residual_deg:
        top = sorted(report.hinge_residual_deg.items(), key=lambda kv: -kv[1])[:4]
        res = ", ".join(f"{k} {v:.3g}" for k, v in top)
        print(f"hinge residual (largest rotation off the axis, dropped), degrees: {res}")
    for k, v in report.fixed_residual_deg.items():
        print(f"fixed bone {k} is rotated by up to {v:.3g} degrees in the file (dropped)")
    print(f"wrote {output}: {len(arrays['root_pos'])} frames at {fps:g} fps, {len(arrays['body_names'])} bodies")
