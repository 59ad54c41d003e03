"""``ampkit motion ...``: list, inspect and export clips."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import torch
import tyro

from ampkit.motion.clip import MotionClip, load_clip, shipped_clips
from ampkit.motion.formats.npz import save_npz
from ampkit.motion.library import MotionLibrary


def motion_list() -> None:
    """List the shipped clips: name, frames, duration, loop mode."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title="shipped clips (pybullet_data)")
    for col in ("name", "character", "frames", "duration s", "loop"):
        table.add_column(col, justify="right" if col in ("frames", "duration s") else "left")
    for name in shipped_clips():
        c = load_clip(name)
        table.add_row(name, c.character.name, str(c.num_frames), f"{c.duration:.3f}", "wrap" if c.loop else "none")
    Console().print(table)


def clip_info(clip: MotionClip) -> dict[str, object]:
    """A JSON-ready summary of a clip."""
    skel = clip.character.skeleton()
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
    }


def motion_info(
    clip: Annotated[str, tyro.conf.Positional], json_out: Annotated[bool, tyro.conf.arg(name="json")] = False
) -> None:
    """Show a clip's frames, fps, duration, loop mode, DoF and joint names.

    Args:
        clip: a shipped clip's name (e.g. humanoid3d_walk) or a path (.txt or .npz).
        json_out: print one JSON object instead of text.
    """
    info = clip_info(load_clip(clip))
    if json_out:
        print(json.dumps(info))
        return
    for k, v in info.items():
        print(f"{k:>12}: {', '.join(map(str, v)) if isinstance(v, list) else v}")


def export_arrays(clip: MotionClip, fps: float) -> dict[str, np.ndarray]:
    """Sample ``clip`` through the library at times ``k / fps`` from 0 to its duration."""
    lib = MotionLibrary([clip], dtype=torch.float64)
    # A hundredth of a frame of slack keeps the end frame of clips whose duration is a whole number of frames.
    n = int(np.floor(clip.duration * fps + 0.01)) + 1
    times = torch.arange(n, dtype=torch.float64) / fps
    s = lib.sample(torch.zeros(n, dtype=torch.long), times)
    skel = lib.skeleton
    arrays: dict[str, np.ndarray] = {k: v.numpy() for k, v in s.as_dict().items()}
    arrays.update(
        fps=np.asarray(fps, dtype=np.float64),
        character=np.asarray(clip.character.name),
        loop=np.asarray(clip.loop),
        body_names=np.array(skel.body_names),
        joint_names=np.array(skel.dof_joint_names),
    )
    return arrays


def motion_export(
    clip: Annotated[str, tyro.conf.Positional],
    output: Annotated[Path, tyro.conf.arg(aliases=["-o"])],
    fps: float = 30.0,
) -> None:
    """Resample a clip at a fixed rate into ampkit's .npz interchange format.

    Args:
        clip: a shipped clip's name or a path.
        output: the .npz file to write (written atomically).
        fps: frames per second of the output.
    """
    if not fps > 0:
        from ampkit.errors import ConfigError

        raise ConfigError(f"--fps must be > 0, got {fps}")
    c = load_clip(clip)
    arrays = export_arrays(c, fps)
    save_npz(output, **arrays)
    print(f"wrote {output}: {len(arrays['root_pos'])} frames at {fps:g} fps, {len(arrays['body_names'])} bodies")
