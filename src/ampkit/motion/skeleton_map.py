"""A character's skeleton as a BVH hierarchy and back, matched by bone names (no retargeting).

The BVH rest pose (every channel 0) is the character's zero pose standing upright and facing
+x: the root at ``conj(heading_offset)``, every joint at 0. Body ``i`` then has the rest
rotation ``Q_i`` in ampkit's z-up world, and its bone is named after the body (link). BVH
bone frames are aligned with the file's axes at rest, so with ``C`` the rotation from the
z-up world to the file's axes (``q_x(-90 deg)`` for a y-up file, which maps ``(x, y, z)`` to
``(x, z, -y)``; the identity for a z-up one) and ``s`` metres per file unit::

    offset_i = C Q_parent(i) local_pos_i / s         (the bone's OFFSET)
    L_i      = C Q_i joint_rot_i Q_i^-1 C^-1         (its channel rotation)
    L_root   = C root_rot Q_root^-1 C^-1,  root channels  C root_pos / s

Hinges are written as 3-channel rotations about their axis. A fixed leaf body is an
``End Site``; a leaf bone without one ends at its link's centre of mass (display only).
Import inverts these formulas; a hinge keeps the closest rotation about its axis (the twist
of a swing-twist split) and the rest (the swing) is reported as its residual.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ampkit import rotations as R
from ampkit.characters import CharacterSpec, get_character
from ampkit.errors import ConfigError, MotionDataError
from ampkit.motion.clip import MotionClip, frames_at
from ampkit.motion.formats import bvh
from ampkit.motion.formats.bvh import BVHMotion
from ampkit.motion.skeleton import Skeleton

_S = np.sqrt(0.5)
#: Largest angle (degrees) between a bone's rest OFFSET and the character's before import refuses:
#: beyond it the file's rest pose is not the character's, and copied rotations would be wrong.
REST_ANGLE_TOL_DEG = 10.0


def file_axes(up: str) -> np.ndarray:
    """``[4]`` rotation ``C`` from ampkit's z-up world to a ``y``-up or ``z``-up file's axes."""
    if up == "y":
        return np.array([_S, -_S, 0.0, 0.0])
    if up == "z":
        return np.array([1.0, 0.0, 0.0, 0.0])
    raise ConfigError(f"--up must be 'y' or 'z', got {up!r}")


def rest_rotations(spec: CharacterSpec) -> np.ndarray:
    """``[nbody, 4]`` world rotation ``Q_i`` of every body in the upright rest pose, facing +x."""
    skel = spec.skeleton()
    q = np.zeros((skel.num_bodies, 4))
    q[0] = R.quat_normalize(R.quat_conj(np.asarray(spec.heading_offset, dtype=np.float64)))
    for i in range(1, skel.num_bodies):
        q[i] = R.quat_mul(q[skel.parents[i]], skel.local_rot[i])
    return q


def _children(skel: Skeleton) -> dict[int, list[int]]:
    out: dict[int, list[int]] = {i: [] for i in range(skel.num_bodies)}
    for i in range(1, skel.num_bodies):
        out[skel.parents[i]].append(i)
    return out


def _layout(skel: Skeleton) -> tuple[list[int], list[tuple[int, int]]]:
    """``(bodies written as bones in depth-first order, end sites as (body, fixed leaf body or -1))``."""
    children = _children(skel)
    bones: list[int] = []
    ends: list[tuple[int, int]] = []

    def visit(i: int) -> None:
        bones.append(i)
        site = False
        for c in children[i]:
            if skel.joint_kinds[c] == "fixed" and not children[c] and not site:
                ends.append((i, c))
                site = True
            else:
                visit(c)
        if not children[i]:
            ends.append((i, -1))

    visit(0)
    return bones, ends


def clip_to_bvh(
    spec: CharacterSpec,
    root_pos: np.ndarray,
    root_rot: np.ndarray,
    dof_pos: np.ndarray,
    frame_time: float,
    up: str = "y",
    scale: float = 0.01,
    order: str = "ZXY",
    source: str = "<memory>",
) -> BVHMotion:
    """A character's frames as a BVH motion (see the module docstring for the mapping).

    Args:
        spec: the character.
        root_pos: ``[T, 3]`` root link origin, z-up world, metres.
        root_rot: ``[T, 4]`` root link rotation (w, x, y, z).
        dof_pos: ``[T, ndof]`` joint coordinates.
        frame_time: seconds between frames.
        up: the file's up axis, ``y`` (BVH's usual) or ``z``.
        scale: metres per file unit (0.01: centimetres).
        order: rotation channel order of every bone, a permutation of ``XYZ``.
        source: a name for messages.
    """
    if not scale > 0:
        raise ConfigError(f"--scale must be > 0 metres per file unit, got {scale}")
    skel = spec.skeleton()
    c = file_axes(up)
    q_rest = rest_rotations(spec)
    bones, ends = _layout(skel)
    jq = skel.joint_quats(torch.as_tensor(dof_pos, dtype=torch.float64)).numpy()
    a = R.quat_mul(np.broadcast_to(c, (skel.num_bodies, 4)), q_rest)  # [nbody, 4] C Q_i
    local = R.quat_mul(R.quat_mul(a[None], jq), R.quat_conj(a)[None])  # [T, nbody, 4]
    local[:, 0] = R.quat_mul(R.quat_mul(c, R.quat_mul(root_rot, R.quat_conj(q_rest[0]))), R.quat_conj(c))
    rot_ch = tuple(f"{ax}rotation" for ax in order)
    joints, cols = [], []
    index = {b: n for n, b in enumerate(bones)}
    for b in bones:
        if b == 0:
            offset = np.zeros(3)
            channels: tuple[str, ...] = ("Xposition", "Yposition", "Zposition", *rot_ch)
            cols.append(R.quat_rotate(np.broadcast_to(c, (len(root_pos), 4)), root_pos) / scale)
        else:
            offset = R.quat_rotate(a[skel.parents[b]], skel.local_pos[b]) / scale
            channels = rot_ch
        cols.append(np.rad2deg(R.quat_to_euler(local[:, b], order)))
        joints.append(bvh.BVHJoint(skel.body_names[b], index.get(skel.parents[b], -1) if b else -1, offset, channels))
    sites = []
    for b, leaf in ends:
        tip = skel.local_pos[leaf] if leaf >= 0 else skel.urdf.links[skel.body_names[b]].com.xyz * skel.scale
        sites.append(bvh.BVHEndSite(index[b], R.quat_rotate(a[b], tip) / scale))
    return BVHMotion(tuple(joints), tuple(sites), float(frame_time), np.concatenate(cols, axis=1), source)


def resample(
    frame_time: float, fps: float, translations: np.ndarray, rotations: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Resample frames spaced ``frame_time`` apart at times ``k / fps`` over the same duration.

    The last output frame is the last input frame when the duration is a whole number of
    output frames (within a hundredth of a frame); nothing is extrapolated past it.

    Args:
        frame_time: seconds between input frames.
        fps: output frames per second.
        translations: ``[T, ..., 3]``, linearly interpolated.
        rotations: ``[T, J, 4]`` unit quaternions, slerped.

    Returns:
        ``(translations [T', ..., 3], rotations [T', J, 4])``.
    """
    t_in = rotations.shape[0]
    n = frames_at((t_in - 1) * frame_time, fps)
    u = np.arange(n) / fps / frame_time
    u = np.minimum(np.where(np.abs(u - np.round(u)) < 1e-9, np.round(u), u), t_in - 1)
    f = np.minimum(np.floor(u).astype(np.int64), max(t_in - 2, 0))
    g = np.minimum(f + 1, t_in - 1)
    a = np.clip(u - f, 0.0, 1.0)
    tr = translations[f] + a.reshape((n,) + (1,) * (translations.ndim - 1)) * (translations[g] - translations[f])
    return tr, R.quat_slerp(rotations[f], rotations[g], np.broadcast_to(a[:, None], (n, rotations.shape[1])))


@dataclass(frozen=True)
class BVHImportReport:
    """What an import did and what it could not keep."""

    source_frames: int
    """Frames in the file."""
    source_fps: float
    """The file's frame rate (``1 / Frame Time``)."""
    frames: int
    """Frames of the clip."""
    fps: float
    """Frame rate of the clip."""
    hinge_residual_deg: dict[str, float] = field(default_factory=dict)
    """Per hinge: the largest rotation off its axis over all frames (dropped by the projection), degrees."""
    fixed_residual_deg: dict[str, float] = field(default_factory=dict)
    """Per fixed bone the file rotates: its largest rotation (dropped), degrees."""
    offset_error_m: float = 0.0
    """Largest distance between a bone's rest OFFSET (in metres) and the character's; lengths are the character's."""
    warnings: tuple[str, ...] = ()
    """Warnings also issued through :mod:`warnings` (unit, ignored position channels)."""


def _size(points: np.ndarray) -> float:
    return float((points.max(axis=0) - points.min(axis=0)).max()) if len(points) else 0.0


def _check_names(m: BVHMotion, skel: Skeleton, spec: CharacterSpec) -> list[int]:
    """Body index of every bone; a MotionDataError names the bones that do not match."""
    names = set(skel.body_names)
    need = [n for i, n in enumerate(skel.body_names) if i == 0 or skel.dof_counts[i] > 0]
    extra = [j.name for j in m.joints if j.name not in names]
    missing = [n for n in need if n not in m.joint_names]
    if extra or missing:
        raise MotionDataError(
            f"{m.source}: the BVH skeleton is not {spec.name}'s. Bones in the file that {spec.name} lacks: "
            f"{extra or 'none'}; {spec.name} bones missing from the file: {missing or 'none'}. Only files whose "
            f"bones are {spec.name}'s bodies ({', '.join(need)}), such as `ampkit motion export --format bvh` "
            "writes, import by copying rotations: rename those bones, or retarget the file with "
            '`ampkit motion import FILE --map MAP.toml` (a bone map, [bodies] body = "bone").'
        )
    bodies = [skel.body_names.index(j.name) for j in m.joints]
    for j, b in zip(m.joints, bodies, strict=True):
        want = skel.body_names[skel.parents[b]] if b else None
        got = m.joints[j.parent].name if j.parent >= 0 else None
        if want != got:
            raise MotionDataError(
                f"{m.source}: line {j.line}: bone {j.name!r} hangs from {got or 'nothing (the root)'} in the file but "
                f"from {want or 'nothing (the root)'} in {spec.name}: move it, or retarget the file with "
                "`ampkit motion import FILE --map MAP.toml`"
            )
    return bodies


def _size_note(m: BVHMotion, spec: CharacterSpec, scale: float) -> str | None:
    """A warning when the file's rest skeleton, at ``scale``, is not within 2x of the character's size.

    Raises:
        MotionDataError: beyond 10x (a centimetre file read as metres is 100x): the clip would be garbage.
    """
    skel = spec.skeleton()
    ext_file = _size(bvh.rest_positions(m)) * scale
    zero = torch.zeros(1, skel.num_dof, dtype=torch.float64)
    root = torch.as_tensor(rest_rotations(spec)[:1])
    ext_char = _size(skel.forward_kinematics(torch.zeros(1, 3, dtype=torch.float64), root, zero)[0][0].numpy())
    ratio = ext_file / max(ext_char, 1e-9)
    if 0.5 <= ratio <= 2.0:
        return None
    msg = (
        f"{m.source}: the skeleton is {ext_file:.3g} m across at rest at --scale {scale:g} "
        f"({ext_file / scale:.4g} file units), {spec.name} {ext_char:.3g} m: the unit looks wrong. BVH files are "
        "usually in centimetres (--scale 0.01); pass --scale 1 for metres, 0.0254 for inches"
    )
    if not 0.1 <= ratio <= 10.0:
        raise MotionDataError(msg + "; nothing was written")
    return msg


def _check_rest_offsets(m: BVHMotion, spec: CharacterSpec, bodies: list[int], up: str, scale: float) -> float:
    """Largest distance (m) of a bone's OFFSET from the character's; refuses offsets pointing elsewhere."""
    skel, q_rest, c_in = spec.skeleton(), rest_rotations(spec), R.quat_conj(file_axes(up))
    worst, off_err = (0.0, ""), 0.0
    for j, b in zip(m.joints, bodies, strict=True):
        if not b:
            continue
        e = R.quat_rotate(c_in, j.offset) * scale
        r = R.quat_rotate(q_rest[skel.parents[b]], skel.local_pos[b])
        off_err = max(off_err, float(np.linalg.norm(e - r)))
        if np.linalg.norm(r) > 1e-3 and np.linalg.norm(e) > 1e-9:
            ang = np.degrees(np.arccos(np.clip(e @ r / np.linalg.norm(e) / np.linalg.norm(r), -1.0, 1.0)))
            worst = max(worst, (float(ang), j.name))
    if worst[0] > REST_ANGLE_TOL_DEG:
        raise MotionDataError(
            f"{m.source}: bone {worst[1]!r}'s rest OFFSET points {worst[0]:.1f} degrees away from {spec.name}'s: the "
            f"file's rest pose is not {spec.name}'s zero pose (upright, facing +x, with --up {up}), so copied "
            "rotations would be wrong; check --up, or retarget the file with `ampkit motion import FILE --map MAP.toml`"
        )
    return off_err


def bvh_to_clip(
    m: BVHMotion,
    spec: CharacterSpec,
    up: str = "y",
    scale: float = 0.01,
    fps: float | None = None,
    name: str | None = None,
) -> tuple[MotionClip, BVHImportReport]:
    """Convert a BVH motion of the character's own skeleton into a clip by copying rotations.

    Args:
        m: the parsed file; its bones must be named after ``spec``'s bodies, with the same parents.
        spec: the character.
        up: the file's up axis, ``y`` or ``z``.
        scale: metres per file unit (0.01: centimetres, BVH's usual unit).
        fps: resample to this rate (slerp for rotations); None keeps the file's.
        name: the clip's name (default: the file's stem).

    Raises:
        MotionDataError: other bone names or parents (the message lists the unmatched bones), a
            rest pose unlike the character's, or fewer than 2 frames at ``fps``.
    """
    if not scale > 0:
        raise ConfigError(f"--scale must be > 0 metres per file unit, got {scale}")
    if fps is not None and not fps > 0:
        raise ConfigError(f"--fps must be > 0, got {fps}")
    skel = spec.skeleton()
    c = file_axes(up)
    notes: list[str] = []

    def note(msg: str) -> None:
        notes.append(msg)
        warnings.warn(msg, UserWarning, stacklevel=3)

    size = _size_note(m, spec, scale)
    if size:
        note(size)
    bodies = _check_names(m, skel, spec)
    off_err = _check_rest_offsets(m, spec, bodies, up, scale)
    q_rest = rest_rotations(spec)
    c_in = R.quat_conj(c)
    trans = bvh.local_translations(m)
    for n, (j, b) in enumerate(zip(m.joints, bodies, strict=True)):
        if b and j.position_axes and np.abs(trans[:, n] - j.offset).max() * scale > 1e-3:
            note(f"{m.source}: position channels of bone {j.name!r} are ignored ({spec.name}'s links are rigid)")
    root_t, local = trans[:, 0], bvh.local_rotations(m)
    out_fps = 1.0 / m.frame_time if fps is None else fps
    if fps is not None:
        root_t, local = resample(m.frame_time, fps, root_t, local)
    t = len(local)
    if t < 2:
        raise MotionDataError(f"{m.source}: needs at least 2 frames at {out_fps:g} fps, got {t}")
    root_pos = R.quat_rotate(np.broadcast_to(c_in, (t, 4)), root_t) * scale
    root_rot = R.quat_mul(R.quat_mul(R.quat_mul(c_in, local[:, 0]), c), q_rest[0])
    a = R.quat_mul(np.broadcast_to(c, (len(bodies), 4)), q_rest[bodies])  # [J, 4] C Q_i per bone
    jr = np.zeros((t, skel.num_bodies, 4))
    jr[..., 0] = 1.0
    jr[:, bodies] = R.quat_canonical(R.quat_mul(R.quat_mul(R.quat_conj(a)[None], local), a[None]))
    angles = np.zeros((t, skel.num_bodies))
    hinge_res, fixed_res = {}, {}
    for b in bodies:
        kind, q = skel.joint_kinds[b], jr[:, b]
        if kind == "hinge":
            angles[:, b] = 2.0 * np.arctan2(q[:, 1:] @ skel.hinge_axis[b], q[:, 0])
            twist = R.quat_from_axis_angle(np.broadcast_to(skel.hinge_axis[b], (t, 3)), angles[:, b])
            hinge_res[skel.body_names[b]] = float(
                np.degrees(R.quat_to_axis_angle(R.quat_mul(R.quat_conj(twist), q))[1]).max()
            )
        elif kind == "fixed":
            fixed_res[skel.body_names[b]] = float(np.degrees(R.quat_to_axis_angle(q)[1]).max())
    dof = skel.dof_from_joint_quats(torch.as_tensor(jr), torch.as_tensor(angles)).numpy()
    clip = MotionClip(
        name=name or Path(m.source).stem,
        source=m.source,
        character=spec,
        loop=False,
        frame_dt=np.full(t - 1, 1.0 / out_fps),
        root_pos=root_pos,
        root_rot=R.quat_canonical(R.quat_normalize(root_rot)),
        dof_pos=dof,
    )
    report = BVHImportReport(
        source_frames=m.num_frames,
        source_fps=1.0 / m.frame_time,
        frames=t,
        fps=out_fps,
        hinge_residual_deg=hinge_res,
        fixed_residual_deg={k: v for k, v in fixed_res.items() if v > 1e-6},
        offset_error_m=off_err,
        warnings=tuple(notes),
    )
    return clip, report


def load_bvh_clip(
    path: str | Path,
    character: str | CharacterSpec = "humanoid",
    up: str = "y",
    scale: float = 0.01,
    fps: float | None = None,
) -> tuple[MotionClip, BVHImportReport]:
    """Read a BVH file of ``character``'s own skeleton as a clip (see :func:`bvh_to_clip`)."""
    spec = get_character(character) if isinstance(character, str) else character
    return bvh_to_clip(bvh.read_bvh(path), spec, up=up, scale=scale, fps=fps)
