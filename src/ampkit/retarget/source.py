"""A source motion as IK targets on another character: body maps, scale calibration, rest-relative rotations.

A :class:`SourceMotion` is any skeleton's motion in ampkit's world (z-up metres): a clip of another
character (:func:`source_from_clip`) or a BVH file (:func:`source_from_bvh`). A :class:`BodyMap` pairs
its bodies (links, or BVH bones) with the target character's. The root's path is scaled by the ratio
of the two skeletons' mapped limb lengths (:func:`calibrate_scale`); the other bodies hang from their
mapped parents with the target's own segment lengths (:func:`clip_targets`). Rotations are carried
relative to the rest pose: with ``D`` a source body's world rotation times the inverse of its rest
rotation, ``F`` the source rest pose's facing (a yaw) and ``Qt`` the target body's rest rotation
(upright, facing +x), the target rotation is ``D F Qt``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit import rotations as R
from ampkit.characters import CharacterSpec
from ampkit.errors import ConfigError
from ampkit.motion.clip import MotionClip, frames_at
from ampkit.motion.skeleton_map import rest_rotations
from ampkit.retarget.ik import IKTargets


@dataclass(frozen=True)
class BodyMap:
    """Which source body drives which target body, and how."""

    pairs: tuple[tuple[str, str], ...]
    """``(source body, target body)``; the first pair is the roots."""
    weights: tuple[float, ...] | None = None
    """IK weight per pair (None: the root 10, every other body 1)."""
    rotations: tuple[str, ...] = ()
    """Source bodies whose orientation is a target too (the root's always is)."""

    def __post_init__(self) -> None:
        if not self.pairs:
            raise ConfigError("BodyMap: give at least the root pair")
        if self.weights is not None and len(self.weights) != len(self.pairs):
            raise ConfigError(f"BodyMap: {len(self.pairs)} pairs but {len(self.weights)} weights")

    @property
    def source(self) -> tuple[str, ...]:
        """Source body names, in pair order."""
        return tuple(s for s, _ in self.pairs)

    @property
    def target(self) -> tuple[str, ...]:
        """Target body names, in pair order."""
        return tuple(t for _, t in self.pairs)

    def weight_array(self) -> np.ndarray:
        """``[K]`` IK weights."""
        if self.weights is not None:
            return np.asarray(self.weights, dtype=np.float64)
        return np.array([10.0] + [1.0] * (len(self.pairs) - 1))


def identity_map(spec: CharacterSpec) -> BodyMap:
    """Every body of ``spec`` onto itself, with orientations (retargeting a character's clip onto itself)."""
    names = spec.skeleton().body_names
    return BodyMap(tuple((n, n) for n in names), rotations=tuple(names))


def rest_positions(spec: CharacterSpec) -> np.ndarray:
    """``[nbody, 3]`` link origins of the upright rest pose facing +x, root at the origin."""
    skel = spec.skeleton()
    zero = torch.zeros(1, skel.num_dof, dtype=torch.float64)
    root_rot = torch.as_tensor(rest_rotations(spec)[:1], dtype=torch.float64)
    pos, _ = skel.forward_kinematics(torch.zeros(1, 3, dtype=torch.float64), root_rot, zero)
    return pos[0].numpy()


@dataclass(frozen=True)
class SourceMotion:
    """A skeleton's motion in ampkit's world: z-up metres, (w, x, y, z) quaternions."""

    name: str
    """Motion name."""
    source: str
    """Where it came from."""
    names: tuple[str, ...]
    """``n`` body (bone) names; ``names[0]`` is the root."""
    parents: tuple[int, ...]
    """Parent of each body, parents first (-1 for the root)."""
    rest: np.ndarray
    """``[n, 3]`` rest positions, root at the origin."""
    positions: np.ndarray
    """``[T, n, 3]`` world positions."""
    rotations: np.ndarray
    """``[T, n, 4]`` world rotation times the inverse of the rest rotation (identity at rest)."""
    frame_dt: np.ndarray
    """``[T - 1]`` seconds between frames."""
    loop: bool
    """Whether the motion wraps."""
    rest_yaw: float | None = 0.0
    """Facing of the rest pose (rad about z from +x); None: found against the target's (:func:`rest_facing`)."""

    def index(self, name: str) -> int:
        """Position of body ``name``; ConfigError listing the names if it is missing."""
        if name not in self.names:
            raise ConfigError(f"{self.source}: the source has no body {name!r}; it has {list(self.names)}")
        return self.names.index(name)


def source_from_clip(clip: MotionClip) -> SourceMotion:
    """A character's clip as a source (rest pose: the character's, facing +x)."""
    spec = clip.character
    skel = spec.skeleton()
    pos, rot = clip_poses(clip)
    rest_rot = rest_rotations(spec)
    d = R.quat_mul(rot, np.broadcast_to(R.quat_conj(rest_rot), rot.shape))
    parents = tuple(int(p) for p in skel.parents)
    return SourceMotion(clip.name, clip.source, skel.body_names, parents, rest_positions(spec), pos,
                        R.quat_normalize(d), np.asarray(clip.frame_dt), clip.loop)  # fmt: skip


def source_from_bvh(m: Any, up: str = "y", scale: float = 0.01) -> SourceMotion:
    """A BVH motion as a source: joints, then end sites named ``<joint>_end``; its rest facing found later.

    Args:
        m: a :class:`ampkit.motion.formats.bvh.BVHMotion`.
        up: the file's up axis (``y`` or ``z``).
        scale: metres per file unit.
    """
    from ampkit.motion.formats import bvh
    from ampkit.motion.skeleton_map import file_axes

    c = file_axes(up)
    ci = R.quat_conj(c)
    joints, ends = m.joints, m.end_sites
    jpos, jrot, epos = bvh.forward_kinematics(m)
    t_len = jpos.shape[0]
    names = tuple(j.name for j in joints) + tuple(f"{joints[e.parent].name}_end" for e in ends)
    parents = tuple(j.parent for j in joints) + tuple(e.parent for e in ends)

    def world(p: np.ndarray) -> np.ndarray:
        return scale * R.quat_rotate(np.broadcast_to(ci, (*p.shape[:-1], 4)), p)

    pos = world(np.concatenate((jpos, epos), axis=1))
    rot_j = R.quat_mul(R.quat_mul(np.broadcast_to(ci, jrot.shape), jrot), np.broadcast_to(c, jrot.shape))
    rot_e = rot_j[:, [e.parent for e in ends]]  # an end site turns with its joint
    rest = world(bvh.rest_positions(m))
    rest = rest - rest[0]
    source = str(getattr(m, "source", "<memory>"))
    name = "bvh" if source.startswith("<") else Path(source).stem  # the file's stem, not its whole path
    return SourceMotion(name, source, names,
                        parents, rest, pos, R.quat_normalize(np.concatenate((rot_j, rot_e), axis=1)),
                        np.full(max(t_len - 1, 0), m.frame_time), False, rest_yaw=None)  # fmt: skip


def resample_source(src: SourceMotion, fps: float) -> SourceMotion:
    """``src`` at ``fps`` frames a second over its duration: positions linear, rotations slerped.

    :func:`ampkit.motion.clip.frames_at` frames, as the rate was checked before retargeting (2 frames of
    0.0332 s at 30 fps make 2, the second at the source's end).
    """
    from dataclasses import replace

    times = np.concatenate(([0.0], np.cumsum(src.frame_dt)))
    n = frames_at(float(times[-1]), fps)
    new = np.minimum(np.arange(n) / fps, times[-1])
    i = np.clip(np.searchsorted(times, new, side="right") - 1, 0, max(len(times) - 2, 0))
    j = np.minimum(i + 1, len(times) - 1)
    span = np.where(j > i, times[j] - times[i], 1.0)
    u = np.clip((new - times[i]) / span, 0.0, 1.0)
    pos = src.positions[i] + u[:, None, None] * (src.positions[j] - src.positions[i])
    uu = np.broadcast_to(u[:, None], src.rotations[i].shape[:2])
    rot = R.quat_slerp(src.rotations[i], src.rotations[j], uu)
    return replace(src, positions=pos, rotations=rot, frame_dt=np.full(len(new) - 1, 1.0 / fps))


def rest_facing(src: SourceMotion, target: CharacterSpec, body_map: BodyMap) -> float:
    """Yaw (rad) that best turns the source's mapped rest offsets onto the target's (2-D Procrustes on x, y)."""
    if src.rest_yaw is not None:
        return src.rest_yaw
    ts = target.skeleton()
    a = np.array([src.rest[src.index(n)] - src.rest[src.index(body_map.source[0])] for n in body_map.source])
    rt = rest_positions(target)
    b = np.array([rt[ts.body_index(n)] - rt[ts.body_index(body_map.target[0])] for n in body_map.target])
    # yaw maximising sum b . (R a) over the horizontal components
    num = float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    den = float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    return -float(np.arctan2(num, den))  # the rest pose faces the opposite way of the turn onto +x


def mapped_length(parents: tuple[int, ...] | list[int], rest: np.ndarray, mapped: list[int]) -> float:
    """Sum over mapped bodies of the rest distance to their nearest mapped ancestor (m).

    Args:
        parents: parent index of each body (-1 for the root).
        rest: ``[nbody, 3]`` rest positions.
        mapped: indices of the mapped bodies.
    """
    inside = set(mapped)
    total = 0.0
    for i in mapped:
        p = mapped_parent(parents, i, inside)
        if p >= 0:
            total += float(np.linalg.norm(rest[i] - rest[p]))
    return total


def calibrate_scale(src: SourceMotion, target: CharacterSpec, body_map: BodyMap) -> float:
    """Target / source mapped limb length of the two rest poses (see :func:`mapped_length`)."""
    ts = target.skeleton()
    ls = mapped_length(src.parents, src.rest, [src.index(n) for n in body_map.source])
    lt = mapped_length(list(ts.parents), rest_positions(target), [ts.body_index(n) for n in body_map.target])
    if ls <= 0 or lt <= 0:
        raise ConfigError("retarget: the body map links no body to a mapped ancestor; map at least a limb")
    return lt / ls


def clip_poses(clip: MotionClip) -> tuple[np.ndarray, np.ndarray]:
    """``(body_pos [T, nbody, 3], body_rot [T, nbody, 4])`` of every key frame, float64."""
    skel = clip.character.skeleton()

    def t(x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(x, dtype=torch.float64)

    pos, rot = skel.forward_kinematics(t(clip.root_pos), t(R.quat_normalize(clip.root_rot)), t(clip.dof_pos))
    return pos.numpy(), rot.numpy()


def mapped_parent(parents: tuple[int, ...] | list[int], i: int, mapped: set[int]) -> int:
    """The nearest ancestor of body ``i`` in ``mapped`` (-1: none)."""
    p = parents[i]
    while p >= 0 and p not in mapped and parents[p] != p:
        p = parents[p]
    return p if p in mapped and p != i else -1


AXIS_SHARE = 0.2
"""A rest offset's axis is scaled by its own ratio only where it is at least this share of the offset's length."""


def _ratio(target: np.ndarray, source: np.ndarray, fallback: float) -> np.ndarray:
    """Per-axis scale ``[3]`` of a source rest offset ``source [3]`` onto the target's ``target [3]``.

    ``target / source`` on an axis where both components are at least :data:`AXIS_SHARE` of their offset's
    length and of one sign (a wider trunk keeps its shape); on the others the ratio of the two offsets'
    lengths, or ``fallback`` where the source offset is ~0. (Until 2026-12-25 every axis but a ~0 one took
    its own ratio: a chest 1e-5 m ahead of the source's root and exactly above the target's scaled the
    chest's forward lean by 0, and a tiny source component by a huge factor.)
    """
    ls, lt = float(np.linalg.norm(source)), float(np.linalg.norm(target))
    length = lt / ls if ls > 1e-6 else fallback
    own = (np.abs(source) >= AXIS_SHARE * ls) & (np.abs(target) >= AXIS_SHARE * lt) & (source * target > 0)
    return np.where(own, target / np.where(own, source, 1.0), length)


def clip_targets(src: SourceMotion, target: CharacterSpec, body_map: BodyMap, scale: float | None = None) -> IKTargets:
    """IK targets on ``target`` from the source motion through ``body_map``.

    The root's position is scaled by ``scale``; every other mapped body is placed from its mapped
    parent (its nearest mapped ancestor in the target's tree), so limbs keep the source's directions
    and take the target's lengths:

    - below the root, the source's offset in its canonical root frame (``D_root F``) is scaled per
      axis by the ratio of the two rest poses' offsets (a wider or longer trunk keeps its shape);
    - below another body, the source's segment is scaled by the ratio of the rest segment lengths.

    Args:
        src: the source motion.
        target: the character to retarget onto.
        body_map: source -> target bodies.
        scale: position scale of the root (None: :func:`calibrate_scale`).
    """
    ts = target.skeleton()
    si = [src.index(n) for n in body_map.source]
    ti = [ts.body_index(n) for n in body_map.target]
    s = calibrate_scale(src, target, body_map) if scale is None else float(scale)
    pos, t_len = src.positions, len(src.positions)
    yaw = rest_facing(src, target, body_map)
    f = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    qt, rest_t = rest_rotations(target), rest_positions(target)
    rest_s = R.quat_rotate(np.broadcast_to(R.quat_conj(f), (len(src.rest), 4)), src.rest)  # facing +x
    canon = R.quat_normalize(R.quat_mul(src.rotations[:, si[0]], np.broadcast_to(f, (t_len, 4))))
    out = np.zeros((t_len, len(si), 3))
    row: dict[int, int] = {}  # target body -> row of out
    for k in sorted(range(len(ti)), key=lambda k: ti[k]):  # parents before children
        a = mapped_parent(list(ts.parents), ti[k], set(ti)) if k else -1
        if a < 0:
            out[:, k] = s * pos[:, si[k]]
        else:
            ka = row[a]
            seg = pos[:, si[k]] - pos[:, si[ka]]
            if ka == 0:  # below the root: per axis, in the canonical root frame
                ratio = _ratio(rest_t[ti[k]] - rest_t[ti[0]], rest_s[si[k]] - rest_s[si[0]], s)
                out[:, k] = out[:, 0] + R.quat_rotate(canon, R.quat_rotate_inverse(canon, seg) * ratio)
            else:
                ls = np.linalg.norm(rest_s[si[k]] - rest_s[si[ka]])
                lt = np.linalg.norm(rest_t[ti[k]] - rest_t[ti[ka]])
                out[:, k] = out[:, ka] + (lt / ls if ls > 1e-6 else s) * seg
        row[ti[k]] = k
    rots = np.full((t_len, len(si), 4), np.nan)
    for k, (sn, _) in enumerate(body_map.pairs):
        if k == 0 or sn in body_map.rotations:
            offset = R.quat_mul(f, qt[ti[k]])
            rots[:, k] = R.quat_normalize(R.quat_mul(src.rotations[:, si[k]], np.broadcast_to(offset, (t_len, 4))))
    return IKTargets(body_map.target, out, rots, body_map.weight_array())


def qpos_to_clip(
    target: CharacterSpec, model: Any, qpos: np.ndarray, frame_dt: np.ndarray, name: str, source: str, loop: bool
) -> MotionClip:
    """A :class:`MotionClip` of ``target`` from ``[T, nq]`` MuJoCo positions (velocities by finite differences)."""
    from ampkit.sim.state_map import StateMap

    sm = StateMap(target.skeleton(), model)
    root_pos, root_rot, dof = sm.root_and_dofs(qpos)
    return MotionClip(name=name, source=source, character=target, loop=loop, frame_dt=np.asarray(frame_dt),
                      root_pos=root_pos.numpy(), root_rot=root_rot.numpy(), dof_pos=dof.numpy())  # fmt: skip
