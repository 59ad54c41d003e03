"""Many clips behind one vectorised ``sample(clip_ids, times)``.

All key frames of all clips are concatenated into flat tensors. A sample is a handful of
tensor operations whatever the batch size: find the frame pair with ``searchsorted``, blend
with a factor clamped to ``[0, 1]`` (linear for positions and hinge angles, slerp for
rotations), lerp the finite-difference velocities, and run forward kinematics. Looping
clips carry the root's horizontal displacement across cycles, as DeepMimic does.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from ampkit import rotations as R
from ampkit.characters import CharacterSpec
from ampkit.errors import MotionDataError
from ampkit.motion.clip import MotionClip, load_clip
from ampkit.state import BodyState


def _frame_velocities(clip: MotionClip, central: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame ``(root_lin_vel [T,3], root_ang_vel [T,3], dof_vel [T,ndof])`` by forward differences.

    The last frame repeats the last segment's velocity; a looping clip's last frame, the next cycle's first,
    takes the first segment's, so that velocities blend continuously across the wrap (until 2026-12-25 they
    stayed at the last segment's to the wrap and jumped there: 0.9 m/s of root speed on ``humanoid3d_run``).
    A forward difference is the velocity half a frame later than its frame. ``central``: each frame takes the
    mean of the segments before and after it instead (the first and last frames of a clip that does not loop
    keep their one segment's; a looping clip's ends take the wrap's two), which is centred on the frame.
    Stored velocities win where present.
    """
    skel = clip.character.skeleton()
    dt = torch.as_tensor(clip.frame_dt)
    pos = torch.as_tensor(clip.root_pos)
    rot = torch.as_tensor(clip.root_rot)
    dof = torch.as_tensor(clip.dof_pos)
    lin = (pos[1:] - pos[:-1]) / dt[:, None]
    ang = R.quat_angular_velocity(rot[:-1], rot[1:], dt)
    dvel = skel.dof_velocity(dof[:-1], dof[1:], dt)

    def _pad(x: torch.Tensor) -> np.ndarray:  # [T-1] segments -> [T] frames
        if central and len(x) > 1:
            before = torch.cat((x[-1:] if clip.loop else x[:1], x), dim=0)  # segment into each frame
            after = torch.cat((x, x[:1] if clip.loop else x[-1:]), dim=0)  # segment out of each frame
            return (0.5 * (before + after)).numpy()
        return torch.cat((x, x[:1] if clip.loop else x[-1:]), dim=0).numpy()

    return (
        clip.root_lin_vel if clip.root_lin_vel is not None else _pad(lin),
        clip.root_ang_vel if clip.root_ang_vel is not None else _pad(ang),
        clip.dof_vel if clip.dof_vel is not None else _pad(dvel),
    )


class MotionLibrary:
    """A weighted set of clips of one character, sampled in batches."""

    def __init__(
        self,
        clips: Sequence[MotionClip | str | Path],
        weights: Sequence[float] | None = None,
        device: str | torch.device = "cpu",
        dtype: torch.dtype = torch.float32,
        velocity: str = "forward",
        character: str | None = None,
    ) -> None:
        """Load clips and stack their frames.

        Args:
            clips: clips, shipped clip names or file paths (one character for all).
            weights: sampling weight per clip (default: proportional to duration).
            device: where the tensors live.
            dtype: floating point type of everything returned.
            velocity: frame velocities by forward or central differences (:func:`_frame_velocities`).
            character: the character the clips named by name or path animate (a file's frame width can fit two:
                the Laikago's and the A1's); None: inferred from each file.
        """
        if velocity not in ("forward", "central"):
            raise MotionDataError(f"MotionLibrary velocity={velocity!r}: 'forward' or 'central'")
        if isinstance(clips, (str, Path, MotionClip)):
            one = "clip" if isinstance(clips, MotionClip) else repr(str(clips)[:80])
            raise MotionDataError(f"MotionLibrary clips={one}: give a list of clips, e.g. MotionLibrary([{one}])")
        loaded = [c if isinstance(c, MotionClip) else load_clip(c, character) for c in clips]
        if not loaded:
            raise MotionDataError("MotionLibrary needs at least one clip")
        chars = {c.character.name for c in loaded}
        if len(chars) != 1:
            raise MotionDataError(
                f"MotionLibrary clips animate different characters {sorted(chars)}; use one library each"
            )
        self.clips = loaded
        self.character: CharacterSpec = loaded[0].character
        self.skeleton = self.character.skeleton()
        self.device = torch.device(device)
        self.dtype = dtype
        durations = np.array([c.duration for c in loaded])
        w = durations if weights is None else np.asarray(weights, dtype=np.float64)
        if w.shape != durations.shape or (w < 0).any() or w.sum() <= 0:
            raise MotionDataError(
                f"weights must be {len(loaded)} non-negative numbers with a positive sum, got {weights}"
            )

        def t(x: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(np.asarray(x), dtype=dtype, device=self.device)

        vels = [_frame_velocities(c, velocity == "central") for c in loaded]
        self.root_pos = t(np.concatenate([c.root_pos for c in loaded]))
        self.root_rot = t(np.concatenate([c.root_rot for c in loaded]))
        self.dof_pos = t(np.concatenate([c.dof_pos for c in loaded]))
        self.root_lin_vel = t(np.concatenate([v[0] for v in vels]))
        self.root_ang_vel = t(np.concatenate([v[1] for v in vels]))
        self.dof_vel = t(np.concatenate([v[2] for v in vels]))
        self.joint_rot = self.skeleton.joint_quats(self.dof_pos)
        counts = np.array([c.num_frames for c in loaded])
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        # Clip c's frames sit on one global time line at [base_c, base_c + duration_c]; gaps of 1 s
        # between clips keep searchsorted from ever crossing into a neighbour.
        base = np.concatenate(([0.0], np.cumsum(durations + 1.0)[:-1]))
        self.frame_time = torch.as_tensor(
            np.concatenate([b + c.frame_times for b, c in zip(base, loaded, strict=True)]),
            dtype=torch.float64,
            device=self.device,
        )
        offsets = np.stack([c.root_pos[-1] - c.root_pos[0] if c.loop else np.zeros(3) for c in loaded])
        offsets[:, 2] = 0.0
        self.clip_start = torch.as_tensor(starts, device=self.device)
        self.clip_frames = torch.as_tensor(counts, device=self.device)
        self.clip_base = torch.as_tensor(base, dtype=torch.float64, device=self.device)
        self.clip_duration = torch.as_tensor(durations, dtype=torch.float64, device=self.device)
        self.clip_loop = torch.as_tensor([c.loop for c in loaded], device=self.device)
        self.clip_offset = t(offsets)
        self.clip_weights = torch.as_tensor(w / w.sum(), dtype=torch.float64, device=self.device)
        self._ball = [i for i, k in enumerate(self.skeleton.joint_kinds) if k == "ball"]
        self._ball_dofs = torch.as_tensor(
            [self.skeleton.dof_offsets[i] + k for i in self._ball for k in range(3)],
            dtype=torch.long,
            device=self.device,
        )

    @property
    def num_clips(self) -> int:
        """Number of clips."""
        return len(self.clips)

    @property
    def clip_names(self) -> list[str]:
        """Clip names in library order."""
        return [c.name for c in self.clips]

    def sample_clips(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``[n]`` clip ids drawn by weight."""
        return torch.multinomial(self.clip_weights, n, replacement=True, generator=generator).to(self.device)

    def sample_times(self, clip_ids: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """``[n]`` uniform times in ``[0, duration)`` of each clip, seconds."""
        u = torch.rand(clip_ids.shape, dtype=torch.float64, generator=generator).to(self.device)
        return u * self.clip_duration[clip_ids]

    def check_query(self, clip_ids: torch.Tensor, times: torch.Tensor) -> None:
        """Raise MotionDataError unless ``clip_ids [N]`` index this library's clips and ``times [N]`` are finite."""
        if clip_ids.shape != times.shape:
            raise MotionDataError(f"MotionLibrary: {tuple(clip_ids.shape)} clip ids for {tuple(times.shape)} times")
        if clip_ids.numel() and (int(clip_ids.min()) < 0 or int(clip_ids.max()) >= self.num_clips):
            bad = clip_ids[(clip_ids < 0) | (clip_ids >= self.num_clips)][:5].tolist()
            raise MotionDataError(
                f"MotionLibrary: clip ids {bad} are out of range; this library holds {self.num_clips} clips "
                f"(ids 0-{self.num_clips - 1}: {', '.join(self.clip_names)})"
            )
        if not bool(torch.isfinite(times).all()):
            raise MotionDataError(
                f"MotionLibrary: {int((~torch.isfinite(times)).sum())} of {times.numel()} query times are not finite "
                "(NaN or inf); times are seconds from each clip's start"
            )

    def frame_blend(
        self, clip_ids: torch.Tensor, times: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Where each time falls.

        Args:
            clip_ids: ``[N]`` clip indices.
            times: ``[N]`` times in seconds (any value: looping clips wrap, others clamp).

        Returns:
            ``(frame [N] global index of the earlier frame, blend [N] in [0, 1], cycle [N]
            number of whole cycles elapsed)``.
        """
        times = times.to(torch.float64)
        dur = self.clip_duration[clip_ids]
        loop = self.clip_loop[clip_ids]
        cycle = torch.where(loop, torch.floor(times / dur), torch.zeros_like(times))
        tau = torch.where(loop, times - cycle * dur, times.clamp(min=0.0)).clamp(max=dur)
        gt = self.clip_base[clip_ids] + tau
        f = torch.searchsorted(self.frame_time, gt, right=True) - 1
        first = self.clip_start[clip_ids]
        f = torch.minimum(torch.maximum(f, first), first + self.clip_frames[clip_ids] - 2)
        seg = self.frame_time[f + 1] - self.frame_time[f]
        blend = ((gt - self.frame_time[f]) / seg).clamp(0.0, 1.0)
        return f, blend, cycle

    def sample(self, clip_ids: torch.Tensor, times: torch.Tensor) -> BodyState:
        """Body states of clips at arbitrary times.

        Args:
            clip_ids: ``[N]`` long clip indices.
            times: ``[N]`` seconds from each clip's start.

        Returns:
            A :class:`BodyState` of batch ``N`` in the library's dtype.
        """
        clip_ids = torch.as_tensor(clip_ids, dtype=torch.long, device=self.device)
        times = torch.as_tensor(times, device=self.device)
        self.check_query(clip_ids, times)
        f, blend64, cycle = self.frame_blend(clip_ids, times)
        g = f + 1
        a = blend64.to(self.dtype)[:, None]

        def lerp(x: torch.Tensor) -> torch.Tensor:
            return x[f] + a * (x[g] - x[f])

        root_pos = lerp(self.root_pos) + cycle.to(self.dtype)[:, None] * self.clip_offset[clip_ids]
        root_rot = R.quat_slerp(self.root_rot[f], self.root_rot[g], a[:, 0])
        dof_pos = lerp(self.dof_pos)
        joint_rot = self.skeleton.joint_quats(dof_pos, include_ball=False)
        if self._ball:
            ball = R.quat_slerp(
                self.joint_rot[f][:, self._ball], self.joint_rot[g][:, self._ball], a.expand(-1, len(self._ball))
            )
            joint_rot[:, self._ball] = ball
            dof_pos[:, self._ball_dofs] = R.quat_to_exp_map(ball).reshape(len(f), -1)
        body_pos, body_rot = self.skeleton.forward_kinematics_quats(root_pos, root_rot, joint_rot)
        return BodyState(
            root_pos=root_pos,
            root_rot=root_rot,
            root_lin_vel=lerp(self.root_lin_vel),
            root_ang_vel=lerp(self.root_ang_vel),
            dof_pos=dof_pos,
            dof_vel=lerp(self.dof_vel),
            body_pos=body_pos,
            body_rot=body_rot,
        )
