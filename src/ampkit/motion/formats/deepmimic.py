"""DeepMimic clip files: JSON with ``Loop`` and ``Frames`` (duration, root position, root rotation, joints).

A frame is ``[dt, root_pos(3), root_rot(4), joint_0, joint_1, ...]`` where each joint is a
quaternion (w, x, y, z) for a ball joint or one angle for a hinge, in the character's clip
joint order. The character's :class:`~ampkit.characters.CharacterSpec` says how the file's
frame maps into ampkit's z-up world; this is the only place that mapping is applied.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from ampkit import rotations as R
from ampkit.characters import CHARACTERS, CharacterSpec
from ampkit.characters.spec import link_from_inertial
from ampkit.errors import MotionDataError
from ampkit.motion.clip import MAX_ABS_VALUE, MIN_FRAME_DT, MotionClip, check_clip, is_file

#: Largest accepted deviation of a quaternion's norm from 1; within it, quaternions are
#: renormalised. The shipped clips need a wide band: measured norms run from 0.58 (kick) to
#: 1.12 (backflip), while a zero or garbage quaternion is far outside it.
QUAT_NORM_TOL = 0.5
_LOOP_MODES = {"wrap": True, "none": False, "clamp": False}


def frame_layout(spec: CharacterSpec) -> list[tuple[str, int, int]]:
    """``(field name, start column, width)`` of every field in a frame of ``spec``'s clips."""
    skel = spec.skeleton()
    fields = [("duration", 0, 1), ("root position", 1, 3), ("root rotation", 4, 4)]
    col = 8
    for jname in spec.clip_joints:
        kind = skel.joint_kinds[skel.joint_names.index(jname)]
        width = 4 if kind == "ball" else 1
        fields.append((f"joint {jname!r}", col, width))
        col += width
    return fields


def _frame_width(spec: CharacterSpec) -> int:
    _, start, width = frame_layout(spec)[-1]
    return start + width


def _field_at(layout: list[tuple[str, int, int]], col: int) -> str:
    return next(name for name, start, width in layout if start <= col < start + width)


def _short(v: object) -> str:
    """A value for an error message: its repr, cut to 40 characters; long integers by their size."""
    if type(v) is int and abs(v) > 10**12:
        return f"an integer of about {int(v.bit_length() * 0.30103) + 1} digits"
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


def _read_json(path: Path) -> object:
    """Parse ``path`` as UTF-8 JSON; every failure becomes a MotionDataError naming the file (and line)."""
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise MotionDataError(f"{path}: cannot read the clip file ({e.strerror})") from e
    if not raw.strip():
        raise MotionDataError(f"{path}: the file is empty; a DeepMimic clip is a JSON object with 'Loop' and 'Frames'")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        raise MotionDataError(
            f"{path}: line {line}: byte {e.start} is not UTF-8 ({e.reason}); a DeepMimic clip is JSON text "
            "(fix the file or export it again)"
        ) from e
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as e:  # JSONDecodeError, ints past 4300 digits, nesting too deep
        raise MotionDataError(
            f"{path}: malformed JSON ({e}); a DeepMimic clip is an object with 'Loop' and 'Frames'"
        ) from e


def load_deepmimic(path: str | Path, character: CharacterSpec | None = None) -> MotionClip:
    """Read a DeepMimic clip file into a :class:`MotionClip`.

    Args:
        path: the ``.txt`` (JSON) file.
        character: the character; default: the registered one whose frame width matches.

    Raises:
        MotionDataError: missing, empty or non-UTF-8 file, malformed JSON, an unknown loop mode,
            fewer than 2 frames, a frame of the wrong width, a value that is not a number, NaN/inf,
            a value beyond :data:`~ampkit.motion.clip.MAX_ABS_VALUE`, a duration under
            :data:`~ampkit.motion.clip.MIN_FRAME_DT`, or a quaternion whose norm is off by more than
            :data:`QUAT_NORM_TOL`. The message names the file, the frame and the field.
    """
    path = Path(path)
    if not is_file(path):
        raise MotionDataError(f"{path}: clip file not found")
    doc = _read_json(path)
    if not isinstance(doc, dict):
        raise MotionDataError(
            f"{path}: field 'Frames' missing: the file holds a JSON {type(doc).__name__}, "
            "not an object with 'Loop' and 'Frames'"
        )
    frames = doc.get("Frames")
    if not isinstance(frames, list) or not frames:
        raise MotionDataError(f"{path}: field 'Frames' must be a non-empty list of frames (got {_short(frames)})")
    loop_mode = doc.get("Loop", "none")
    if not isinstance(loop_mode, str) or loop_mode not in _LOOP_MODES:
        raise MotionDataError(f"{path}: field 'Loop' is {_short(loop_mode)}; expected one of {sorted(_LOOP_MODES)}")
    if character is None:
        if not isinstance(frames[0], list):
            raise MotionDataError(f"{path}: frame 0: expected a list of numbers, got {_short(frames[0])}")
        n0 = len(frames[0])
        matches = [c for c in CHARACTERS.values() if _frame_width(c) == n0]
        if not matches:
            widths = {c.name: _frame_width(c) for c in CHARACTERS.values()}
            raise MotionDataError(f"{path}: frame 0 has {n0} values; no character matches (widths: {widths})")
        character = matches[0]
        if len(matches) > 1:
            warnings.warn(
                f"{path}: {n0} numbers a frame fit {[c.name for c in matches]}; read as {character.name!r} "
                "(load_clip(path, character) reads it as another)",
                stacklevel=2,
            )
    layout = frame_layout(character)
    width = _frame_width(character)
    for i, fr in enumerate(frames):
        if not isinstance(fr, list) or len(fr) != width:
            got = len(fr) if isinstance(fr, list) else _short(fr)
            raise MotionDataError(
                f"{path}: frame {i}: expected {width} values for {character.name} "
                f"(duration, root position, root rotation, {len(character.clip_joints)} joints), got {got}"
            )
        for c, v in enumerate(fr):
            if type(v) is not float and not (type(v) is int and abs(v) <= MAX_ABS_VALUE):
                what = "is out of range" if type(v) is int else "is not a number"
                raise MotionDataError(
                    f"{path}: frame {i}: field {_field_at(layout, c)} {what} ({_short(v)}); "
                    f"write plain numbers within +-{MAX_ABS_VALUE:g}"
                )
    if len(frames) < 2:
        raise MotionDataError(f"{path}: field 'Frames' holds 1 frame; a clip needs at least 2")
    data = np.asarray(frames, dtype=np.float64)
    bad = np.argwhere(~np.isfinite(data))
    if len(bad):
        i, c = bad[0]
        raise MotionDataError(f"{path}: frame {i}: field {_field_at(layout, int(c))} is not finite ({data[i, c]})")
    bad = np.argwhere(np.abs(data) > MAX_ABS_VALUE)
    if len(bad):
        i, c = bad[0]
        raise MotionDataError(
            f"{path}: frame {i}: field {_field_at(layout, int(c))} is {data[i, c]}; "
            f"values beyond +-{MAX_ABS_VALUE:g} are not motion data (fix the file)"
        )
    dt = data[:-1, 0]
    if (dt < MIN_FRAME_DT).any():
        i = int(np.argmax(dt < MIN_FRAME_DT))
        raise MotionDataError(
            f"{path}: frame {i}: field duration is {dt[i]}; every frame but the last needs > 0 "
            f"(at least {MIN_FRAME_DT:g} s)"
        )
    for name, start, w in layout:
        if w != 4:
            continue
        norms = np.linalg.norm(data[:, start : start + 4], axis=1)
        off = np.abs(norms - 1.0) > QUAT_NORM_TOL
        if off.any():
            i = int(np.argmax(off))
            raise MotionDataError(
                f"{path}: frame {i}: field {name} has quaternion norm {norms[i]:.4f}; "
                f"expected 1 within {QUAT_NORM_TOL} (fix the file or renormalise it)"
            )
    return check_clip(_to_clip(path, character, data, _LOOP_MODES[loop_mode], layout))


def _to_clip(
    path: Path, spec: CharacterSpec, data: np.ndarray, loop: bool, layout: list[tuple[str, int, int]]
) -> MotionClip:
    """Map validated frame rows ``[T, width]`` into the z-up world and the skeleton's DoF layout."""
    skel = spec.skeleton()
    up = np.asarray(spec.up_rotation, dtype=np.float64)
    root_q = data[:, 4:8]
    if spec.clip_quat_order == "xyzw":
        root_q = root_q[:, [3, 0, 1, 2]]
    root_rot = R.quat_canonical(R.quat_normalize(R.quat_mul(up, R.quat_normalize(root_q))))
    root_pos = R.quat_rotate(np.broadcast_to(up, (len(data), 4)), data[:, 1:4])
    if spec.clip_root_is_inertial:  # the clip holds the inertial frame's pose (pybullet's base)
        root_pos, root_rot = link_from_inertial(spec, root_pos, root_rot)
    sign, offset = spec.clip_hinge_transform()
    dof = np.zeros((len(data), skel.num_dof))
    filled = np.zeros(skel.num_dof, dtype=bool)
    for k, (_, start, width) in enumerate(layout[3:]):
        b = skel.joint_names.index(spec.clip_joints[k])
        off = skel.dof_offsets[b]
        if width == 4:
            dof[:, off : off + 3] = R.quat_to_exp_map(R.quat_normalize(data[:, start : start + 4]))
            filled[off : off + 3] = True
        else:
            dof[:, off] = sign[k] * data[:, start] + offset[k]
            filled[off] = True
    if not filled.all():
        missing = [
            n
            for n, c, o in zip(skel.joint_names, skel.dof_counts, skel.dof_offsets, strict=True)
            if c and not filled[o]
        ]
        raise MotionDataError(f"{path}: character {spec.name} has joints {missing} that clip frames do not store")
    return MotionClip(
        name=path.stem,
        source=str(path),
        character=spec,
        loop=loop,
        frame_dt=data[:-1, 0].copy(),
        root_pos=root_pos,
        root_rot=root_rot,
        dof_pos=dof,
    )
