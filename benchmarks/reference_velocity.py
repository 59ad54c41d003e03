"""How far a clip's sampled frame velocities lie from the velocity of a smooth path through its frames.

The motion library lerps per-frame velocities; by forward differences each frame's velocity is the one half a
frame later. This compares both kinds (``MotionLibrary(velocity=...)``) at 2,000 times inside each clip with
the derivative of a cubic spline through the frames (scipy), for the right knee and the root's x speed.

    .venv/bin/python benchmarks/reference_velocity.py humanoid3d_walk humanoid3d_run humanoid3d_jump
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from scipy.interpolate import CubicSpline

from ampkit.motion.library import MotionLibrary


def mismatch(name: str, velocity: str) -> tuple[float, float, float]:
    """RMS of (sampled - spline derivative) of a knee's angle rate (rad/s) and the root's x speed (m/s).

    The knee is the first joint named ``*knee*`` or ``*lower_leg*``. Returns those two and its RMS rate.
    """
    lib = MotionLibrary([name], dtype=torch.float64, velocity=velocity)
    clip, skel = lib.clips[0], lib.skeleton
    dof = skel.dof_offsets[next(i for i, j in enumerate(skel.joint_names) if "knee" in j or "lower_leg" in j)]
    times = clip.frame_times
    joint_path, root_path = CubicSpline(times, clip.dof_pos[:, dof]), CubicSpline(times, clip.root_pos[:, 0])
    t = np.linspace(times[1], times[-2], 2000)  # inside: the spline's ends are free
    s = lib.sample(torch.zeros(len(t), dtype=torch.long), torch.tensor(t))
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    return rms(s.dof_vel[:, dof].numpy() - joint_path(t, 1)), rms(s.root_lin_vel[:, 0].numpy() - root_path(t, 1)), \
        rms(joint_path(t, 1))  # fmt: skip


def main() -> None:
    print("| clip | knee rate RMS (rad/s) | forward: knee / root x | central: knee / root x |")
    print("|---|---:|---:|---:|")
    for name in sys.argv[1:] or ["humanoid3d_walk"]:
        fk, fr, rate = mismatch(name, "forward")
        ck, cr, _ = mismatch(name, "central")
        print(f"| {name} | {rate:.2f} | {fk:.3f} / {fr:.3f} | {ck:.3f} / {cr:.3f} |")


if __name__ == "__main__":
    main()
